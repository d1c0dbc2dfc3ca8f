#include "service/convert/stain_sample.hpp"

#include <algorithm>

#include "dicom/read/frame_source.hpp"
#include "pipeline/stain_presets.hpp"

namespace scalestain {
namespace {

std::size_t pixels_of(const WsiLevel& level) {
    return std::size_t(level.grid.total_columns) * std::size_t(level.grid.total_rows);
}

constexpr int kGridTiles = 8;

}  // namespace

int stain_sample_level(const WsiSeries& series) {
    int chosen = 0;  // the levels come largest first
    for (std::size_t i = 0; i < series.levels.size(); ++i)
        if (pixels_of(series.levels[i]) >= kStainSamplePixels &&
            pixels_of(series.levels[i]) <= pixels_of(series.levels[std::size_t(chosen)]))
            chosen = int(i);
    return chosen;
}

RgbImage read_stain_sample(const WsiSeries& series) {
    const WsiLevel& level = series.levels[std::size_t(stain_sample_level(series))];
    FrameSource source;
    const int width = level.grid.total_columns, height = level.grid.total_rows;
    if (pixels_of(level) <= 4 * kStainSamplePixels) {
        RgbImage whole(width, height);
        source.read_region(level, 0, 0, whole.view());
        return whole;
    }
    const int tile_w = level.grid.tile_columns, tile_h = level.grid.tile_rows;
    const int across = std::min(level.grid.tiles_across(), kGridTiles);
    const int down = std::min(level.grid.tiles_down(), kGridTiles);
    int step = 1;  // every step-th pixel of a tile
    while (std::size_t(across * down) * std::size_t((tile_w + step - 1) / step) *
               std::size_t((tile_h + step - 1) / step) >
           4 * kStainSamplePixels)
        ++step;
    const int cell_w = (tile_w + step - 1) / step, cell_h = (tile_h + step - 1) / step;
    RgbImage mosaic(across * cell_w, down * cell_h, FrameSource::kBackground);
    RgbImage tile(tile_w, tile_h);
    for (int j = 0; j < down; ++j)
        for (int i = 0; i < across; ++i) {
            // Tiles spread over the whole grid, the first and the last row and column of tiles included.
            const int col = across == 1 ? 0 : int(std::int64_t(i) * (level.grid.tiles_across() - 1) / (across - 1));
            const int row = down == 1 ? 0 : int(std::int64_t(j) * (level.grid.tiles_down() - 1) / (down - 1));
            source.read_region(level, col * tile_w, row * tile_h, tile.view());
            for (int y = 0; y < cell_h; ++y)
                for (int x = 0; x < cell_w; ++x)
                    mosaic.view().at(i * cell_w + x, j * cell_h + y) = tile.view().at(x * step, y * step);
        }
    return mosaic;
}

SlideStain slide_stain(const WsiSeries& series, const ConversionParams& params,
                       const std::function<void(const std::string&)>& note) {
    const StainMatrix preset = stain_matrix_from_spec(params.stain);
    const bool floor = params.estimate_floor && params.gate.kind == GateKind::Median;
    if (!params.estimate_vectors && !floor)
        return SlideStain{preset, params.gate, VectorSource::Preset, {}, false, {}, {}};
    const RgbImage sample = read_stain_sample(series);
    SlideStain s = estimate_slide_stain(sample.view(), preset, preset.channel_index(params.channel), params.gate,
                                        params.range, params.estimate_vectors, floor);
    if (note) {
        if (!s.vector_note.empty()) note(s.vector_note);
        if (!s.floor_note.empty()) note(s.floor_note);
    }
    return s;
}

void record_estimates(StainMetadata& metadata, const SlideStain& slide, const ConversionParams& params) {
    if (!params.estimate_vectors && !params.estimate_floor) return;
    metadata.vector_source = std::string(vector_source_name(slide.vector_source));
    metadata.angles_to_preset = slide.angles_degrees;
    metadata.floor_source = slide.floor_estimated ? "estimated" : "fixed";
}

}  // namespace scalestain
