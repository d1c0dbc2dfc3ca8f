#include "service/synth/synthetic_series.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <optional>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "dicom/write/srgb_profile.hpp"
#include "pipeline/codecs/codec_jpeg.hpp"
#include "pipeline/base/error.hpp"
#include "pipeline/codecs/image_codec.hpp"
#include "pipeline/pyramid_builder.hpp"
#include "pipeline/base/file_io.hpp"
#include "pipeline/base/sha256.hpp"
#include "service/synth/detail/tiff_writer.hpp"

namespace scalestain {
namespace {

namespace fs = std::filesystem;

constexpr const char* kGroundTruthName = "ground_truth.json";
constexpr const char* kTiffName = "slide.tif";

std::string g17(double v) {
    char buffer[40];
    std::snprintf(buffer, sizeof buffer, "%.17g", v);
    return buffer;
}

// A float as a JSON number with the 9 significant digits that tell every float apart (FLT_DECIMAL_DIG):
// 0.1f is 0.100000001, not the 17 digits of its double.
double float_digits(float v) {
    char buffer[40];
    std::snprintf(buffer, sizeof buffer, "%.9g", double(v));
    return std::strtod(buffer, nullptr);
}

nlohmann::ordered_json od_json(const OdVector& v) {
    return {float_digits(v[0]), float_digits(v[1]), float_digits(v[2])};
}

struct FileCloser {
    void operator()(std::FILE* f) const noexcept { std::fclose(f); }
};

// Streams DIR/ground_truth.json: the slide, its parameters and stains, then every DAB object one at a time.
std::uint64_t write_ground_truth(const SyntheticSlide& slide, const SyntheticSeriesOptions& options,
                                 const std::vector<LevelSize>& levels, const std::string& path) {
    const std::string part = path + ".part";
    std::unique_ptr<std::FILE, FileCloser> file(std::fopen(part.c_str(), "wb"));
    if (!file) throw Error(ErrorCode::Io, "cannot create " + part + ": " + std::strerror(errno));
    std::FILE* f = file.get();
    const SyntheticSlideParams& p = slide.params();
    nlohmann::ordered_json levels_json = nlohmann::ordered_json::array();
    for (const LevelSize& level : levels) levels_json.push_back({level.width, level.height});
    const nlohmann::ordered_json head = {
        {"format", "scalestain synthetic slide ground truth 1"},
        {"width", p.width},
        {"height", p.height},
        {"seed", p.seed},
        {"tile", options.tile},
        {"pixel_spacing_mm", options.pixel_spacing_mm},
        {"levels", std::move(levels_json)},
        {"parameters",
         {{"dab_objects_per_megapixel", p.dab_objects_per_megapixel},
          {"dab_min_radius", float_digits(p.dab_min_radius)},
          {"dab_max_radius", float_digits(p.dab_max_radius)},
          {"dab_min_strength", float_digits(p.dab_min_strength)},
          {"dab_max_strength", float_digits(p.dab_max_strength)},
          {"tissue_fraction", p.tissue_fraction},
          {"tissue_scale", p.tissue_scale},
          {"counterstain", float_digits(p.counterstain)},
          {"noise_amplitude", float_digits(p.noise_amplitude)}}},
        {"stains", {{"hematoxylin", od_json(p.hematoxylin_od)}, {"dab", od_json(p.dab_od)}}}};
    // The objects are too many to hold: the head goes out without its closing brace, then each object as it
    // comes, then the count and the brace. Numbers and fixed ASCII names only, so no text needs replacing.
    std::string text = head.dump(2);
    text.resize(text.rfind('}'));
    while (!text.empty() && text.back() == '\n') text.pop_back();
    text += ",\n  \"dab_objects\": [";
    std::uint64_t count = 0;
    bool ok = std::fputs(text.c_str(), f) >= 0;
    slide.for_each_object([&](const DabObject& o) {
        const nlohmann::ordered_json object = {{"id", o.id},
                                               {"x", o.x},
                                               {"y", o.y},
                                               {"radius", float_digits(o.radius)},
                                               {"minor_radius", float_digits(o.minor_radius)},
                                               {"angle", float_digits(o.angle)},
                                               {"peak_concentration", float_digits(o.peak_concentration)}};
        ok = ok && std::fprintf(f, "%s\n    %s", count ? "," : "", object.dump().c_str()) > 0;
        ++count;
    });
    ok = ok && std::fprintf(f, "\n  ],\n  \"dab_object_count\": %llu\n}\n", static_cast<unsigned long long>(count)) > 0;
    if (!ok || std::fclose(file.release()) != 0) {
        const int err = errno;
        throw Error(err == ENOSPC ? ErrorCode::ResourceExhausted : ErrorCode::Io,
                    "cannot write " + part + ": " + std::strerror(err));
    }
    std::error_code ec;
    fs::rename(part, path, ec);
    if (ec) throw Error(ErrorCode::Io, "cannot rename " + part + ": " + ec.message());
    return count;
}

// Decides which base tiles are glass: identical, pixel for pixel, to the same slide rendered without
// tissue (glass is white plus the slide's noise, which depends only on the seed and the position).
class GlassDetector {
public:
    explicit GlassDetector(const SyntheticSlideParams& params)
        : glass_(without_tissue(params)),
          // Glass pixels lie within the noise amplitude of white; anything darker is stained.
          lowest_glass_value_(int(std::floor(255.0f - params.noise_amplitude - 1.0f))) {}

    // `tile` holds the rendered pixels of [x, x + w) x [y, y + h). Thread-safe.
    bool is_glass(ConstRgbView tile, int x, int y) const {
        for (int j = 0; j < tile.height(); ++j) {
            const Rgb8* row = tile.row(j);
            for (int i = 0; i < tile.width(); ++i)
                if (std::min({row[i].r, row[i].g, row[i].b}) < lowest_glass_value_) return false;
        }
        thread_local RgbImage reference;
        if (reference.width() != tile.width() || reference.height() != tile.height())
            reference = RgbImage(tile.width(), tile.height());
        glass_.render(x, y, reference.view());
        for (int j = 0; j < tile.height(); ++j)
            if (!std::equal(tile.row(j), tile.row(j) + tile.width(), reference.view().row(j))) return false;
        return true;
    }

private:
    static SyntheticSlideParams without_tissue(SyntheticSlideParams params) {
        params.tissue_fraction = 0.0;
        return params;
    }
    SyntheticSlide glass_;
    int lowest_glass_value_;
};

// Receives the finished tiles of every level, collects them a tile row at a time, encodes the row in
// parallel and hands the frames to the DICOM writer (and the TIFF writer) in TILED_FULL order.
class SeriesSink final : public RgbTileSink {
public:
    SeriesSink(const SyntheticSeriesOptions& options, const std::vector<LevelSize>& levels,
               const std::vector<std::uint8_t>& base_glass, SourceSeriesWriter& writer, TiffWriter* tiff,
               ThreadPool& pool)
        : options_(options), levels_(levels), base_glass_(base_glass), writer_(writer), tiff_(tiff), pool_(pool) {
        for (const LevelSize& level : levels) rows_.emplace_back(across(level) * options.tile, options.tile);
    }

    void write_tile(const RgbPyramidTile& tile) override {
        RgbImage& row = rows_[std::size_t(tile.level)];
        copy_pixels(tile.pixels, row.view().sub(tile.column * options_.tile, 0, options_.tile, options_.tile));
        if (tile.column + 1 == across(levels_[std::size_t(tile.level)])) write_row(tile.level, tile.row);
    }

    std::uint64_t written = 0;
    std::uint64_t omitted = 0;

private:
    int across(const LevelSize& level) const { return (level.width + options_.tile - 1) / options_.tile; }
    int down(const LevelSize& level) const { return (level.height + options_.tile - 1) / options_.tile; }

    // A level tile is glass when every base tile under it is.
    bool glass(int level, int column, int row) const {
        const LevelSize& base = levels_.front();
        const int a0 = across(base), d0 = down(base);
        const int c0 = column << level, r0 = row << level;
        for (int r = r0; r < std::min(d0, r0 + (1 << level)); ++r)
            for (int c = c0; c < std::min(a0, c0 + (1 << level)); ++c)
                if (!base_glass_[std::size_t(r) * std::size_t(a0) + std::size_t(c)]) return false;
        return true;
    }

    void write_row(int level, int row) {
        const int n = across(levels_[std::size_t(level)]);
        std::vector<char> omit(std::size_t(n), 0);
        if (options_.sparse) {
            // An instance needs a frame: the level's last tile stays when nothing else did.
            const bool last_row = row + 1 == down(levels_[std::size_t(level)]);
            bool kept = writer_.frames_stored(level) > 0;
            for (int c = 0; c < n; ++c) {
                omit[std::size_t(c)] = glass(level, c, row) && (kept || !last_row || c + 1 < n);
                kept = kept || !omit[std::size_t(c)];
            }
        }
        frames_.resize(std::max(frames_.size(), std::size_t(n)));
        tiff_frames_.resize(std::max(tiff_frames_.size(), std::size_t(n)));
        const bool separate_tiff = tiff_ && options_.codec != FrameCodec::JpegBaseline;
        const RgbImage& pixels = rows_[std::size_t(level)];
        pool_.parallel_for(std::size_t(n), [&](std::size_t c) {
            const ConstRgbView tile = pixels.view().sub(int(c) * options_.tile, 0, options_.tile, options_.tile);
            if (!omit[c] || (tiff_ && !separate_tiff))
                encode_source_frame(tile, options_.codec, options_.jpeg_quality, frames_[c]);
            if (separate_tiff) {
                JpegEncodeOptions jpeg;
                jpeg.quality = options_.jpeg_quality;
                tiff_frames_[c] = encode_jpeg(tile, jpeg);
            }
        });
        for (int c = 0; c < n; ++c) {
            if (omit[std::size_t(c)]) {
                writer_.skip_frame(level);
                ++omitted;
            } else {
                writer_.add_frame(level, frames_[std::size_t(c)]);
                ++written;
            }
            if (tiff_)
                tiff_->add_tile(level, c, row, separate_tiff ? tiff_frames_[std::size_t(c)] : frames_[std::size_t(c)]);
        }
    }

    const SyntheticSeriesOptions& options_;
    const std::vector<LevelSize>& levels_;
    const std::vector<std::uint8_t>& base_glass_;
    SourceSeriesWriter& writer_;
    TiffWriter* tiff_;
    ThreadPool& pool_;
    std::vector<RgbImage> rows_;  // per level: the tile row being collected
    std::vector<std::vector<std::uint8_t>> frames_, tiff_frames_;
};

void validate(const SyntheticSeriesOptions& o) {
    if (o.output_directory.empty()) throw Error(ErrorCode::InvalidArgument, "no output directory");
    if (o.tile < 16 || o.tile > 4096 || o.tile % 2 != 0)
        throw Error(ErrorCode::InvalidArgument,
                    "tile size must be even and within 16..4096, got " + std::to_string(o.tile));
    if (o.levels < 0 || o.levels > 32)
        throw Error(ErrorCode::InvalidArgument, "level count must be within 0..32, got " + std::to_string(o.levels));
    if (o.tiff && o.tile % 16 != 0)
        throw Error(ErrorCode::InvalidArgument,
                    "a TIFF needs a tile size that is a multiple of 16, got " + std::to_string(o.tile));
    if (!(o.pixel_spacing_mm > 0)) throw Error(ErrorCode::InvalidArgument, "pixel spacing must be positive");
    if (!o.texture_path.empty() && (o.slide.dab_objects_per_megapixel != 0 || o.sparse))
        throw Error(ErrorCode::InvalidArgument,
                    "a texture slide has no synthetic DAB objects and no glass tiles: density 0, not sparse");
}

// Pixel (x, y) of a plane tiled with `texture` mirrored at every edge (period twice its size).
int mirrored(int coordinate, int size) {
    const int m = coordinate % (2 * size);
    return m < size ? m : 2 * size - 1 - m;
}

void render_texture(const RgbImage& texture, int x0, int y0, RgbView out) {
    for (int y = 0; y < out.height(); ++y) {
        const int ty = mirrored(y0 + y, texture.height());
        for (int x = 0; x < out.width(); ++x) out.at(x, y) = texture.at(mirrored(x0 + x, texture.width()), ty);
    }
}

RgbImage read_texture(const std::string& path) {
    RgbImage image = decode_rgb(read_file(path));
    if (image.width() < 1 || image.height() < 1) throw Error(ErrorCode::InvalidArgument, "empty texture " + path);
    return image;
}

}  // namespace

std::string synthetic_series_identity(const SyntheticSeriesOptions& o) {
    const SyntheticSlideParams& p = o.slide;
    std::string text = "synthetic-slide-1;size=" + std::to_string(p.width) + "x" + std::to_string(p.height) +
                       ";seed=" + std::to_string(p.seed) + ";density=" + g17(p.dab_objects_per_megapixel) +
                       ";radius=" + g17(p.dab_min_radius) + "," + g17(p.dab_max_radius) +
                       ";strength=" + g17(p.dab_min_strength) + "," + g17(p.dab_max_strength) +
                       ";tissue=" + g17(p.tissue_fraction) + "," + std::to_string(p.tissue_scale) +
                       ";counterstain=" + g17(p.counterstain) + ";noise=" + g17(p.noise_amplitude) + ";od=";
    for (const OdVector* v : {&p.hematoxylin_od, &p.dab_od})
        for (float c : *v) text += g17(c) + ",";
    text += ";tile=" + std::to_string(o.tile) + ";codec=" + std::string(to_string(o.codec));
    if (is_lossy(o.codec)) text += ";quality=" + std::to_string(o.jpeg_quality);
    text += std::string(";sparse=") + (o.sparse ? "1" : "0") + ";levels=" + std::to_string(o.levels) +
            ";spacing=" + g17(o.pixel_spacing_mm);
    if (!o.texture_path.empty()) {
        const std::vector<std::uint8_t> bytes = read_file(o.texture_path);
        text +=
            ";texture=" + to_hex(sha256(std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size())));
    }
    return text;
}

SyntheticSeriesResult write_synthetic_series(const SyntheticSeriesOptions& options, ThreadPool& pool) {
    validate(options);
    const SyntheticSlide slide(options.slide);
    const std::optional<RgbImage> texture =
        options.texture_path.empty() ? std::nullopt : std::optional<RgbImage>(read_texture(options.texture_path));
    const std::optional<GlassDetector> glass =
        options.sparse ? std::optional<GlassDetector>(std::in_place, options.slide) : std::nullopt;
    std::error_code ec;
    fs::create_directories(options.output_directory, ec);
    if (ec) throw Error(ErrorCode::Io, "cannot create " + options.output_directory + ": " + ec.message());

    PyramidBuilderOptions pyramid;
    pyramid.width = slide.width();
    pyramid.height = slide.height();
    pyramid.tile_width = pyramid.tile_height = options.tile;
    pyramid.level_count = options.levels;
    const std::vector<LevelSize> levels = pyramid_builder_level_sizes(pyramid);

    SourceSeriesSpec spec;
    spec.output_directory = options.output_directory;
    spec.identity = synthetic_series_identity(options);
    int downsample = 1;
    for (const LevelSize& level : levels) {
        spec.levels.push_back({level.width, level.height, downsample});
        downsample *= 2;
    }
    spec.tile_columns = spec.tile_rows = options.tile;
    spec.pixel_spacing_mm = options.pixel_spacing_mm;
    // Slide coordinates with the image 1 mm in from the slide corner (rows run towards -X, columns to -Y).
    spec.origin_x_mm = 1.0 + slide.height() * options.pixel_spacing_mm;
    spec.origin_y_mm = 1.0 + slide.width() * options.pixel_spacing_mm;
    spec.codec = options.codec;
    spec.jpeg_quality = options.jpeg_quality;
    spec.sparse = options.sparse;
    spec.container_identifier = "SYNTH-" + std::to_string(options.slide.seed);
    spec.patient_id = "SYNTH-" + std::to_string(options.slide.seed);
    spec.series_description = std::string(texture ? "Tissue texture slide " : "Synthetic H-DAB slide ") +
                              std::to_string(slide.width()) + "x" + std::to_string(slide.height()) + ", seed " +
                              std::to_string(options.slide.seed);
    spec.icc_profile = srgb_icc_profile();
    spec.software_version = options.software_version;
    spec.content_datetime = options.content_datetime;
    SourceSeriesWriter writer(spec);

    SyntheticSeriesResult result;
    std::unique_ptr<TiffWriter> tiff;
    if (options.tiff) {
        TiffSpec t;
        t.path = (fs::path(options.output_directory) / kTiffName).string();
        for (const LevelSize& level : levels) t.levels.push_back({level.width, level.height});
        t.tile_width = t.tile_height = options.tile;
        t.pixel_spacing_mm = options.pixel_spacing_mm;
        t.icc_profile = spec.icc_profile;
        t.bigtiff = tiff_needs_bigtiff(t);
        tiff = std::make_unique<TiffWriter>(t);
        result.tiff_path = t.path;
    }

    const int across = (slide.width() + options.tile - 1) / options.tile;
    const int down = (slide.height() + options.tile - 1) / options.tile;
    std::vector<std::uint8_t> base_glass(std::size_t(across) * std::size_t(down), 0);
    SeriesSink sink(options, levels, base_glass, writer, tiff.get(), pool);
    RgbPyramidBuilder builder(pyramid, sink, pool);

    RgbImage strip(across * options.tile, options.tile);
    for (int row = 0; !builder.complete(); ++row) {
        const int y = row * options.tile;
        const int h = builder.next_strip_height();
        pool.parallel_for(std::size_t(across), [&](std::size_t c) {
            const int x = int(c) * options.tile;
            const RgbView tile = strip.view().sub(x, 0, options.tile, h);
            if (texture) render_texture(*texture, x, y, tile);
            else slide.render(x, y, tile);
            if (glass) {
                const int w = std::min(options.tile, slide.width() - x);
                base_glass[std::size_t(row) * std::size_t(across) + c] = glass->is_glass(tile.sub(0, 0, w, h), x, y);
            }
        });
        builder.feed(strip.view().sub(0, 0, slide.width(), h));
    }

    result.instances = writer.finish();
    if (tiff) tiff->finish();
    result.ground_truth_path = (fs::path(options.output_directory) / kGroundTruthName).string();
    result.dab_objects = write_ground_truth(slide, options, levels, result.ground_truth_path);
    result.tiles_written = sink.written;
    result.tiles_omitted = sink.omitted;
    return result;
}

}  // namespace scalestain
