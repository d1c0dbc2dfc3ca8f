#include "service/convert/preview_series.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <filesystem>

#include "dicom/write/srgb_profile.hpp"
#include "pipeline/blend.hpp"
#include "pipeline/base/error.hpp"
#include "pipeline/stain_presets.hpp"
#include "pipeline/base/file_io.hpp"

namespace scalestain {
namespace {

// Series numbers of the derived pyramids lie in 9000..9199 (slide_converter.cpp); their previews sit 500 above.
constexpr int kPreviewSeriesNumberOffset = 500;

std::string g(double v) {
    char buffer[32];
    std::snprintf(buffer, sizeof buffer, "%g", v);
    return buffer;
}

template <typename Pixel>
ImageBuffer<Pixel> copy_of(ImageView<const Pixel> view) {
    ImageBuffer<Pixel> out(view.width(), view.height());
    for (int y = 0; y < view.height(); ++y) std::copy(view.row(y), view.row(y) + view.width(), out.view().row(y));
    return out;
}

PyramidBuilderOptions cascade_options(const DerivedSeriesSpec& pyramid) {
    PyramidBuilderOptions o;
    o.width = pyramid.levels.front().columns;
    o.height = pyramid.levels.front().rows;
    o.tile_width = pyramid.tile_columns;
    o.tile_height = pyramid.tile_rows;
    o.level_count = int(pyramid.levels.size());
    return o;
}

// How level `level` of the preview was made, for its Derivation Description.
std::string level_description(const DerivedSeriesSpec& pyramid, const std::string& stain, Rgb8 colour, double blend,
                              double fade, int level) {
    const int downsample = pyramid.levels[std::size_t(level)].downsample;
    std::string text = "Source level " + std::to_string(pyramid.stain.start_level);
    if (downsample > 1) text += " (mean of 2x2 blocks down to 1/" + std::to_string(downsample) + ")";
    text += " with the Scale Stain importance map of " + stain + ", sensitivity " + pyramid.stain.sensitivity_label;
    if (downsample > 1) text += " (maximum of 2x2 blocks)";
    text += ", in colour " + std::to_string(colour.r) + "," + std::to_string(colour.g) + "," +
            std::to_string(colour.b) + ", alpha-blended over it with blending factor " + g(blend * fade) + " (blend " +
            g(blend) + " times zoom fade " + g(fade) + ")";
    return text;
}

}  // namespace

void check_preview_options(const PreviewOptions& options, const std::vector<std::string>& labels) {
    if (!(options.blend >= 0.0 && options.blend <= 1.0))
        throw Error(ErrorCode::InvalidArgument, "preview blending factor " + g(options.blend) + " is not in [0, 1]");
    if (options.jpeg_quality < 1 || options.jpeg_quality > 100)
        throw Error(ErrorCode::InvalidArgument,
                    "preview JPEG quality " + std::to_string(options.jpeg_quality) + " is not in 1..100");
    if (std::find(labels.begin(), labels.end(), options.sensitivity_label) != labels.end()) return;
    std::string available;
    for (const std::string& label : labels) available += (available.empty() ? "" : ", ") + label;
    throw Error(ErrorCode::NotFound,
                "no sensitivity '" + options.sensitivity_label + "' to preview; available: " + available);
}

struct PreviewSeries::Impl final : TileSink, RgbTileSink {
    struct Pending {
        int level, column, row;
        GrayImage importance;
    };
    struct Ready {
        int level;
        RgbImage pixels;
    };

    Impl(const DerivedSeriesSpec& pyramid, const PreviewOptions& opts, Rgb8 stain_colour, SourceSeriesSpec spec,
         ThreadPool& thread_pool)
        : options(opts),
          colour(stain_colour),
          pool(thread_pool),
          writer(std::move(spec)),
          rgb(cascade_options(pyramid), static_cast<RgbTileSink&>(*this), thread_pool) {}

    // Importance tile from the Scale Stain cascade.
    void write_tile(const PyramidTile& tile) override {
        next->write_tile(tile);
        pending.push_back({tile.level, tile.column, tile.row, copy_of(tile.pixels)});
    }

    // Original tile from the RGB cascade: the same place as the oldest pending importance tile.
    void write_tile(const RgbPyramidTile& tile) override {
        if (pending.empty() || pending.front().level != tile.level || pending.front().column != tile.column ||
            pending.front().row != tile.row)
            throw Error(ErrorCode::Internal, "preview: the RGB tile of level " + std::to_string(tile.level) +
                                                 " at column " + std::to_string(tile.column) + ", row " +
                                                 std::to_string(tile.row) + " has no importance tile to match");
        RgbImage out(tile.pixels.width(), tile.pixels.height());
        blend(tile.pixels, pending.front().importance.view(), colour, factors[std::size_t(tile.level)], out.view());
        pending.pop_front();
        ready.push_back({tile.level, std::move(out)});
    }

    PreviewOptions options;
    Rgb8 colour;
    ThreadPool& pool;
    SourceSeriesWriter writer;
    RgbPyramidBuilder rgb;
    std::vector<double> factors;  // per level: blend * zoom fade
    TileSink* next = nullptr;
    std::deque<Pending> pending;
    std::vector<Ready> ready;
    std::vector<std::vector<std::uint8_t>> frames;
    std::uint64_t tiles = 0;
};

PreviewSeries::PreviewSeries(const DerivedSeriesSpec& pyramid, const PreviewOptions& options, Rgb8 colour,
                             const std::string& output_directory, ThreadPool& pool) {
    check_preview_options(options, {options.sensitivity_label});
    if (pyramid.levels.empty() || pyramid.source_instances.empty())
        throw Error(ErrorCode::InvalidArgument, "preview: the pyramid spec has no levels or no source instances");
    std::error_code ec;
    std::filesystem::create_directories(output_directory, ec);
    if (ec) throw Error(errno_code(ec.value()), "cannot create " + output_directory + ": " + ec.message());

    const std::string stain =
        stain_display_name(pyramid.stain.channel_names[std::size_t(pyramid.stain.target_channel)]);
    const double overview = double(pyramid.levels.back().downsample);
    std::vector<double> factors;
    SourceSeriesDerivation from;
    from.representative_source_path = pyramid.representative_source_path;
    from.source_instances = pyramid.source_instances;
    from.study_instance_uid = pyramid.study_instance_uid;
    from.frame_of_reference_uid = pyramid.frame_of_reference_uid;
    from.series_number = pyramid.series_number + kPreviewSeriesNumberOffset;
    from.pyramid_label = "Scale Stain " + stain + " preview, sensitivity " + pyramid.stain.sensitivity_label;
    from.source_optical_path = pyramid.source_optical_path;

    SourceSeriesSpec spec;
    for (std::size_t i = 0; i < pyramid.levels.size(); ++i) {
        const DerivedLevel& level = pyramid.levels[i];
        const double fade = zoom_fade(double(level.downsample), 1.0, overview);
        factors.push_back(options.blend * fade);
        from.derivation_descriptions.push_back(level_description(pyramid, stain, colour, options.blend, fade, int(i)));
        // The preview's levels lie where the Scale Stain levels of the same size lie (the source's, where
        // the source has a level of that size).
        spec.levels.push_back({level.columns, level.rows, level.downsample, derived_level_geometry(pyramid, int(i))});
    }
    spec.output_directory = output_directory;
    spec.identity = "scalestain blended preview|" + derived_series_uids(pyramid).series_instance_uid + "|blend " +
                    g(options.blend) + "|quality " + std::to_string(options.jpeg_quality);
    spec.tile_columns = pyramid.tile_columns;
    spec.tile_rows = pyramid.tile_rows;
    spec.pixel_spacing_mm = pyramid.pixel_spacing_column_mm;  // every level's geometry is given above
    spec.origin_x_mm = pyramid.origin_x_mm;
    spec.origin_y_mm = pyramid.origin_y_mm;
    spec.codec = FrameCodec::JpegBaseline;
    spec.jpeg_quality = options.jpeg_quality;
    spec.series_description = "Scale Stain " + stain + " preview, sensitivity " + pyramid.stain.sensitivity_label +
                              ", blend " + g(options.blend);
    spec.stains.assign(pyramid.stain.channel_names.begin(), pyramid.stain.channel_names.end());
    spec.icc_profile = srgb_icc_profile();
    spec.section_thickness_um = pyramid.assumed_section_thickness_um;  // where the source states no section
    spec.software_version = pyramid.stain.software_version;
    spec.content_datetime = pyramid.content_datetime;
    spec.derived_from = std::move(from);

    impl_ = std::make_unique<Impl>(pyramid, options, colour, std::move(spec), pool);
    impl_->factors = std::move(factors);
}

PreviewSeries::~PreviewSeries() = default;

TileSink& PreviewSeries::tee(TileSink& next) {
    impl_->next = &next;
    return *impl_;
}

void PreviewSeries::feed(ConstRgbView strip) {
    Impl& m = *impl_;
    m.rgb.feed(strip);
    if (!m.pending.empty())
        throw Error(ErrorCode::Internal, "preview: " + std::to_string(m.pending.size()) +
                                             " importance tiles have no RGB tile (a strip was not fed to both)");
    m.frames.resize(m.ready.size());
    m.pool.parallel_for(m.ready.size(), [&m](std::size_t i) {
        encode_source_frame(m.ready[i].pixels.view(), FrameCodec::JpegBaseline, m.options.jpeg_quality, m.frames[i]);
    });
    for (std::size_t i = 0; i < m.ready.size(); ++i) m.writer.add_frame(m.ready[i].level, m.frames[i]);
    m.tiles += m.ready.size();
    m.ready.clear();
}

ConvertedPreview PreviewSeries::finish() {
    Impl& m = *impl_;
    ConvertedPreview out;
    out.series_instance_uid = m.writer.uids().series_instance_uid;
    out.instances = m.writer.finish();
    for (const SourceInstance& inst : out.instances) {
        sync_file_and_folder(inst.path);
        out.bytes += std::filesystem::file_size(inst.path);
    }
    out.tiles = m.tiles;
    return out;
}

}  // namespace scalestain
