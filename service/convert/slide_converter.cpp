#include "service/convert/slide_converter.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <memory>
#include <mutex>
#include <thread>
#include <tuple>
#include <utility>

#include "service/convert/detail/writer_sink.hpp"
#include "service/convert/stain_sample.hpp"
#include "dicom/read/frame_source.hpp"
#include "dicom/core/uid_generator.hpp"
#include "pipeline/base/error.hpp"
#include "pipeline/importance_gate.hpp"
#include "pipeline/pyramid_builder.hpp"
#include "pipeline/sensitivity_plan.hpp"
#include "pipeline/stain_presets.hpp"
#include "pipeline/base/thread_pool.hpp"
#include "pipeline/base/file_io.hpp"

namespace scalestain {
namespace {

// Derived tiles take the start level's tile size when it is even (so each source tile row is one builder
// strip and every source tile is decoded exactly once); the builder needs an even tile height.
constexpr int kFallbackTile = 256;
int derived_tile(int source_tile) { return source_tile > 0 && source_tile % 2 == 0 ? source_tile : kFallbackTile; }

std::vector<SourceLevel> source_levels(const WsiSeries& series) {
    std::vector<SourceLevel> out;
    for (const WsiLevel& level : series.levels) {
        SourceLevel s{level.grid.total_columns, level.grid.total_rows, std::nullopt};
        if (level.pixel_spacing_column_mm && *level.pixel_spacing_column_mm > 0)
            s.spacing_um = *level.pixel_spacing_column_mm * 1000.0;
        out.push_back(s);
    }
    return out;
}

// The instances of the start level: their pixels are the ones deconvolved (Source Image Sequence), while the
// other levels of the source play no part in this pyramid.
std::vector<SourceInstanceRef> source_refs(const WsiSeries& series, const WsiLevel& start) {
    std::vector<SourceInstanceRef> refs;
    for (const WsiInstance& inst : start.instances)
        refs.push_back(
            {inst.sop_class_uid, inst.sop_instance_uid, series.series_instance_uid, series.study_instance_uid});
    return refs;
}

std::string preset_name(const std::string& spec) {
    if (spec.find(':') != std::string::npos) return "custom";
    return std::string(find_stain_preset(spec).name);
}

// Serialises notes from worker threads into the caller's handler.
class NoteSink {
public:
    explicit NoteSink(std::function<void(const std::string&)> fn) : fn_(std::move(fn)) {}
    void operator()(const std::string& message) {
        if (!fn_) return;
        const std::lock_guard lock(mutex_);
        fn_(message);
    }

private:
    std::function<void(const std::string&)> fn_;
    std::mutex mutex_;
};

// One FrameSource per pool thread, lent to whichever thread runs a column chunk: a source caches open files
// and decoders, so two chunks must not share one at a time, but any thread may use any idle one. Each comes
// with a scratch image for the chunk's RGB when no preview needs the strip's: a tile that stays in cache
// between decoding and deconvolution, instead of a strip of the slide's width.
class FrameSourcePool {
    struct Entry {
        explicit Entry(NoteSink& note) : source([&note](const std::string& m) { note(m); }) {}
        FrameSource source;
        RgbImage scratch;
    };

public:
    FrameSourcePool(std::size_t count, NoteSink& note) {
        entries_.reserve(count);
        for (std::size_t i = 0; i < count; ++i) entries_.emplace_back(note);
        for (Entry& e : entries_) idle_.push_back(&e);
    }

    class Lease {
    public:
        explicit Lease(FrameSourcePool& pool) : pool_(pool), entry_(pool.take()) {}
        ~Lease() { pool_.give_back(entry_); }
        Lease(const Lease&) = delete;
        Lease& operator=(const Lease&) = delete;
        FrameSource& operator*() const { return entry_->source; }
        FrameSource* operator->() const { return &entry_->source; }
        // width x height pixels of this lease's scratch image, grown when needed.
        RgbView scratch(int width, int height) const {
            RgbImage& image = entry_->scratch;
            if (image.width() < width || image.height() < height) image = RgbImage(width, height);
            return image.view().sub(0, 0, width, height);
        }

    private:
        FrameSourcePool& pool_;
        Entry* entry_;
    };

    // Closes the files of every source; call between levels, while no lease is out.
    void close_all() {
        for (Entry& e : entries_) e.source.close_all();
    }

private:
    // The pool's threads never hold more leases than there are sources, so one is always idle.
    Entry* take() {
        const std::lock_guard lock(mutex_);
        if (idle_.empty()) throw Error(ErrorCode::Internal, "more concurrent column chunks than frame sources");
        Entry* e = idle_.back();
        idle_.pop_back();
        return e;
    }
    void give_back(Entry* e) {
        const std::lock_guard lock(mutex_);
        idle_.push_back(e);
    }

    std::vector<Entry> entries_;  // never resized after construction: idle_ points into it
    std::vector<Entry*> idle_;
    std::mutex mutex_;
};

// Spacing of a start level in mm (row, column): the file's, else the plan's inferred value, else 0.25 um
// (40x), which keeps the derived instance valid; the note says so.
std::pair<double, double> start_spacing_mm(const WsiLevel& level, const StartLevelPlan& plan, NoteSink& note) {
    if (level.pixel_spacing_row_mm && level.pixel_spacing_column_mm && *level.pixel_spacing_row_mm > 0 &&
        *level.pixel_spacing_column_mm > 0)
        return {*level.pixel_spacing_row_mm, *level.pixel_spacing_column_mm};
    if (plan.levels.front().spacing_um) {
        const double mm = *plan.levels.front().spacing_um / 1000.0;
        return {mm, mm};
    }
    note("level " + std::to_string(plan.source_level) +
         " states no pixel spacing: 0.00025 mm (40x) is written in the derived series");
    return {0.00025, 0.00025};
}

// The Frame of Reference the derived series share with the source: the start level's (the pixels mapped are
// its own), else the base level's, else the first level's that has one. A source without any (converters
// that omit this Type 1 attribute) cannot be overlaid by Frame of Reference: the derived series then get one
// derived from the source's Series Instance UID, the same on every run and for every pyramid and preview of
// the slide, so that they at least line up among themselves; the note says so.
std::string frame_of_reference_uid(const WsiSeries& series, const WsiLevel& start) {
    if (!start.frame_of_reference_uid.empty()) return start.frame_of_reference_uid;
    if (!series.levels.front().frame_of_reference_uid.empty()) return series.levels.front().frame_of_reference_uid;
    for (const std::string& uid : series.frame_of_reference_uids)
        if (!uid.empty()) return uid;
    return derive_uid({"frame-of-reference", series.series_instance_uid});
}

bool has_frame_of_reference(const WsiSeries& series) {
    for (const WsiLevel& level : series.levels)
        if (!level.frame_of_reference_uid.empty()) return true;
    return false;
}

// The slide area the start level covers: its Imaged Volume Width/Height as stated, else its pixels times
// its spacing. Every derived level covers the same area.
std::pair<double, double> start_extent_mm(const WsiLevel& level, double spacing_row, double spacing_col) {
    return {level.imaged_volume_width_mm.value_or(level.grid.total_columns * spacing_col),
            level.imaged_volume_height_mm.value_or(level.grid.total_rows * spacing_row)};
}

// The geometry of a source level, for a derived level of its size: its spacing, origin and imaged volume
// exactly as the source states them (the origin and extent of `start` where it states none). Absent when
// the level states no spacing.
std::optional<LevelGeometry> source_geometry(const WsiLevel& level, const LevelGeometry& start_geometry) {
    if (!level.pixel_spacing_row_mm || !level.pixel_spacing_column_mm || !(*level.pixel_spacing_row_mm > 0) ||
        !(*level.pixel_spacing_column_mm > 0))
        return std::nullopt;
    LevelGeometry g;
    g.spacing_row_mm = *level.pixel_spacing_row_mm;
    g.spacing_column_mm = *level.pixel_spacing_column_mm;
    g.origin_x_mm = level.origin_x_mm.value_or(start_geometry.origin_x_mm);
    g.origin_y_mm = level.origin_y_mm.value_or(start_geometry.origin_y_mm);
    g.imaged_volume_width_mm = level.imaged_volume_width_mm.value_or(level.grid.total_columns * g.spacing_column_mm);
    g.imaged_volume_height_mm = level.imaged_volume_height_mm.value_or(level.grid.total_rows * g.spacing_row_mm);
    return g;
}

std::string pyramid_label(const StartLevelPlan& start) {
    return start.nominal_magnification ? sensitivity_label(*start.nominal_magnification)
                                       : "level " + std::to_string(start.source_level);
}

// The Series Number of a pyramid, fixed by its sensitivity rather than by the index of its start level:
// a level that arrives late shifts the indices of the levels below it, and a rerun would then give a 5x
// pyramid the number the 10x one had. Magnifications are 40x * 2^k: 40x is 9010, 20x 9011, 10x 9012,
// 5x 9013 ... (80x 9009); a start level of unknown magnification ("level N") takes 9100 + N. Each stays
// below the previews' offset of 500.
int derived_series_number(const StartLevelPlan& start) {
    if (!start.nominal_magnification || !(*start.nominal_magnification > 0)) return 9100 + start.source_level;
    const long steps = std::lround(std::log2(40.0 / *start.nominal_magnification));
    return 9010 + int(std::clamp(steps, -10L, 89L));
}

// The sensitivity plan of a series, as convert_series makes it.
struct SeriesPlan {
    int tile_w = 0, tile_h = 0;
    SensitivityPlan plan;
};

SeriesPlan plan_of(const WsiSeries& series) {
    if (series.levels.empty())
        throw Error(ErrorCode::Unsupported, "series " + series.series_instance_uid + " has no VOLUME level");
    const WsiLevel& base = series.levels.front();
    SeriesPlan p;
    p.tile_w = derived_tile(base.grid.tile_columns);
    p.tile_h = derived_tile(base.grid.tile_rows);
    const std::vector<SourceLevel> levels = source_levels(series);
    p.plan = plan_sensitivities(levels, p.tile_w, p.tile_h);
    if (p.plan.start_levels.empty())
        throw Error(ErrorCode::Unsupported, "series " + series.series_instance_uid +
                                                " has no level larger than one tile: nothing to subsample");
    return p;
}

// The preview options with the label the pyramid it names is written under ("level 0" names the pyramid of
// source level 0 whatever its magnification label). Throws Error(InvalidArgument) listing the labels when
// no pyramid has the label, or when blend or quality are out of range.
PreviewOptions resolve_preview(const WsiSeries& series, const SensitivityPlan& plan, PreviewOptions preview) {
    std::vector<std::string> labels;
    for (const StartLevelPlan& p : plan.start_levels) {
        labels.push_back(pyramid_label(p));
        if (preview.sensitivity_label == "level " + std::to_string(p.source_level))
            preview.sensitivity_label = labels.back();
    }
    try {
        check_preview_options(preview, labels);
    } catch (const Error& e) {
        std::string levels;
        for (const StartLevelPlan& p : plan.start_levels)
            levels += (levels.empty() ? "" : ", ") + std::string("level ") + std::to_string(p.source_level);
        // The labels stay last, after "available:", for scripts that read them.
        throw Error(ErrorCode::InvalidArgument,
                    "series " + series.series_instance_uid +
                        (e.code() == ErrorCode::InvalidArgument ? "" : " (start levels: " + levels + ")") + ": " +
                        e.what());
    }
    return preview;
}

std::string folder_safe(std::string s) {
    for (char& c : s)
        if (c == ' ' || c == '/') c = '-';
    return s;
}

// Part 1 of a conversion, its plan: what it decides from the series and the parameters before the start
// levels are read (the stain, the gate, the start levels and their tile size, the preview's pyramid; with
// estimates asked for, a low-level sample gives the vectors and the floor), apart from the
// pixel work so that a bad stain, a series without a level to start from or a preview label it lacks is
// refused before any file is written. The series' lenient-reading notes are passed on here, after the stain
// is parsed and before the start levels are planned.
struct ConversionPlan {
    ConversionPlan(const WsiSeries& series, const ConversionParams& params, const ConversionOptions& options,
                   NoteSink& note)
        : slide(slide_stain(series, params, [&note](const std::string& n) { note(n); })),
          matrix(slide.matrix),
          gate(gate_levels(slide.gate, params.range)),
          deconvolver(matrix, params.channel, gated_range(slide.gate, params.range)),
          preset(preset_name(params.stain)) {
        for (const std::string& n : series.notes) note(n);
        for (const WsiLevel& level : series.levels)
            for (const std::string& n : level.notes) note(n);
        levels = plan_of(series);
        if (options.preview) preview = resolve_preview(series, levels.plan, *options.preview);
    }

    // The vectors and the gate's floor: the slide's own estimates where params ask for them (read from a
    // sample of a low level before anything else).
    SlideStain slide;
    StainMatrix matrix;
    GateLevels gate;
    Deconvolver deconvolver;
    std::string preset;
    SeriesPlan levels;
    std::optional<PreviewOptions> preview;  // with the label of the pyramid it blends
};

// The plan of one pyramid: its label, its folder and the spec of its derived series with every level, the
// start level included (the preview blends them all; DerivedOutputs leaves it out of the files unless asked).
struct PyramidPlan {
    std::string label;
    std::filesystem::path folder;
    DerivedSeriesSpec spec;
};

PyramidPlan plan_pyramid(const WsiSeries& series, const StartLevelPlan& start, const ConversionPlan& plan,
                         const ConversionParams& params, const ConversionOptions& options, NoteSink& note) {
    const WsiLevel& base = series.levels.front();
    const WsiLevel& level = series.levels[std::size_t(start.source_level)];
    const auto [spacing_row, spacing_col] = start_spacing_mm(level, start, note);

    PyramidPlan out;
    out.label = pyramid_label(start);
    // One folder per pyramid keeps the series apart for people browsing the output.
    out.folder = std::filesystem::path(options.output_directory) / ("sensitivity-" + folder_safe(out.label));

    DerivedSeriesSpec& spec = out.spec;
    spec.representative_source_path = series.representative_path;
    spec.source_instances = source_refs(series, level);
    spec.study_instance_uid = series.study_instance_uid;
    spec.frame_of_reference_uid = frame_of_reference_uid(series, level);
    spec.pixel_spacing_row_mm = spacing_row;
    spec.pixel_spacing_column_mm = spacing_col;
    spec.origin_x_mm = level.origin_x_mm.value_or(base.origin_x_mm.value_or(0.0));
    spec.origin_y_mm = level.origin_y_mm.value_or(base.origin_y_mm.value_or(0.0));
    std::tie(spec.imaged_volume_width_mm, spec.imaged_volume_height_mm) =
        start_extent_mm(level, spacing_row, spacing_col);
    // Each derived level covers the start level's extent; one of the size of a source level takes that
    // level's geometry exactly, so that viewers match the two.
    const LevelGeometry start_geometry{spacing_row,
                                       spacing_col,
                                       spec.origin_x_mm,
                                       spec.origin_y_mm,
                                       spec.imaged_volume_width_mm,
                                       spec.imaged_volume_height_mm};
    for (const PlannedLevel& pl : start.levels) {
        DerivedLevel derived{pl.width, pl.height, int(pl.downsample)};
        for (const WsiLevel& source : series.levels)
            if (source.grid.total_columns == pl.width && source.grid.total_rows == pl.height) {
                derived.geometry = source_geometry(source, start_geometry);
                break;
            }
        if (pl.downsample == 1 && !derived.geometry) derived.geometry = start_geometry;
        spec.levels.push_back(derived);
    }
    spec.display_colour = plan.deconvolver.colour();
    spec.palette = params.palette;
    spec.source_optical_path = level.chosen_optical_path;
    spec.tile_columns = plan.levels.tile_w;
    spec.tile_rows = plan.levels.tile_h;
    spec.stain.preset = plan.preset;
    spec.stain.channel_names = plan.matrix.channel_names();
    spec.stain.od_vectors = plan.matrix.rows();
    spec.stain.target_channel = int(plan.deconvolver.channel());
    spec.stain.od_background = plan.deconvolver.range().od_background;
    spec.stain.od_full = params.range.od_full;
    spec.stain.gate_kind = params.gate.kind;
    record_estimates(spec.stain, plan.slide, params);
    if (params.gate.kind != GateKind::None) {
        spec.stain.gate_size = params.gate.size;
        spec.stain.od_strong = params.range.od_background;
    }
    spec.stain.start_level = start.source_level;
    spec.stain.start_pixel_spacing_row_mm = spacing_row;
    spec.stain.start_pixel_spacing_column_mm = spacing_col;
    spec.stain.nominal_magnification = start.nominal_magnification;
    spec.stain.software_version = SCALESTAIN_VERSION;
    spec.stain.sensitivity_label = out.label;
    spec.series_number = derived_series_number(start);
    spec.codec = params.codec;
    spec.jpeg_quality = params.jpeg_quality;
    spec.max_instance_bytes = params.max_instance_bytes;
    spec.output_directory = out.folder.string();
    spec.content_datetime = options.content_datetime;
    return out;
}

std::filesystem::path created_folder(std::filesystem::path folder) {
    std::error_code ec;
    std::filesystem::create_directories(folder, ec);
    if (ec) throw Error(errno_code(ec.value()), "cannot create " + folder.string() + ": " + ec.message());
    return folder;
}

DerivedSeriesSpec without_start_level(DerivedSeriesSpec spec, int first_level) {
    spec.levels.erase(spec.levels.begin(), spec.levels.begin() + first_level);
    return spec;
}

// Part 3 of a conversion, its output: the files of one pyramid (the derived series, its Parametric Map, its
// preview), opened before the pyramid is streamed and finished after it. Apart from the streaming because
// it owns the files (folders, writers, flushing, sizes) while the streaming owns the pixels: the tiles reach
// it through one sink and the source strips through feed_preview(). Members are destroyed preview first,
// then the Parametric Map's sink and writer, then the series' sink and writer: no sink outlives its writer.
class DerivedOutputs {
public:
    DerivedOutputs(const PyramidPlan& pyramid, const ConversionPlan& plan, const ConversionParams& params,
                   ThreadPool& pool)
        : folder_(created_folder(pyramid.folder)),
          first_level_(params.omit_start_level ? 1 : 0),
          written_(without_start_level(pyramid.spec, first_level_)),
          writer_(written_),
          sink_(writer_, written_, first_level_, pool.size()) {
        // The Parametric Map carries the same levels, geometry and sources; only its folder, Series Number
        // (300 above the pyramid's) and frames differ. The maps' codec when it stores 16 bits, else JPEG 2000.
        if (params.parametric_map) {
            DerivedSeriesSpec map = written_;
            map.carrier = DerivedCarrier::ParametricMap;
            map.codec = encodes_16_bits(params.codec) ? params.codec : FrameCodec::Jpeg2000Lossless;
            map.series_number = pyramid.spec.series_number + 300;
            map.output_directory =
                created_folder(folder_.parent_path() / ("parametric-map-" + folder_safe(pyramid.label))).string();
            map_writer_.emplace(map);
            map_sink_.emplace(*map_writer_, map, first_level_, pool.size());
        }
        both_.emplace(map_sink_ ? std::vector<TileSink*>{&sink_, &*map_sink_} : std::vector<TileSink*>{&sink_});
        // The preview blends every level, the start level included, so it takes the whole spec.
        if (plan.preview && plan.preview->sensitivity_label == pyramid.label)
            preview_.emplace(pyramid.spec, *plan.preview, plan.deconvolver.colour(),
                             (folder_.parent_path() / ("preview-" + folder_safe(pyramid.label))).string(), pool);
    }

    const std::string& series_instance_uid() const noexcept { return writer_.uids().series_instance_uid; }
    // Where the pyramid's tiles go: both writers, through the preview when there is one.
    TileSink& sink() { return preview_ ? preview_->tee(*both_) : *both_; }
    bool has_preview() const noexcept { return preview_.has_value(); }
    void feed_preview(ConstRgbView strip) { preview_->feed(strip); }

    // Waits for every tile to be written, finishes the files and flushes them: out gets the instances, the
    // Parametric Map and the preview; result their sizes and the tile count.
    void finish(ConvertedPyramid& out, ConversionResult& result) {
        sink_.drain();
        out.instances = writer_.finish();
        if (map_writer_) {
            map_sink_->drain();
            out.parametric_map = ConvertedCarrier{map_writer_->uids().series_instance_uid, map_writer_->finish()};
            for (const WrittenInstance& inst : out.parametric_map->instances) {
                sync_file_and_folder(inst.path);
                result.bytes_written += std::filesystem::file_size(inst.path);
            }
        }
        if (preview_) {
            out.preview = preview_->finish();
            result.bytes_written += out.preview->bytes;
        }
        for (const WrittenInstance& inst : out.instances) {
            sync_file_and_folder(inst.path);
            result.bytes_written += std::filesystem::file_size(inst.path);
        }
        result.tiles_written += sink_.tiles;
    }

private:
    std::filesystem::path folder_;
    int first_level_;
    DerivedSeriesSpec written_;  // the spec of the files: without the start level unless it is kept
    DerivedSeriesWriter writer_;
    WriterSink sink_;
    std::optional<DerivedSeriesWriter> map_writer_;
    std::optional<WriterSink> map_sink_;
    std::optional<FanOutSink> both_;
    std::optional<PreviewSeries> preview_;
};

// Part 2 of a conversion, the pixels: streams the start level of one pyramid through the PyramidBuilder
// into `outputs`, strip by strip, honouring cancel and reporting progress. Apart from planning and output
// because it is where the threads, the memory bounds and the broken frames are dealt with, and nothing else.
// Throws ConversionCancelled, and Error(CorruptData) when every frame of the start level is broken.
void stream_pyramid(const WsiLevel& level, const StartLevelPlan& start, const ConversionPlan& plan, ThreadPool& pool,
                    FrameSourcePool& sources, DerivedOutputs& outputs, const ConversionOptions& options,
                    ConversionProgress& progress, ConversionResult& result) {
    const int tile_w = plan.levels.tile_w;
    const int tile_h = plan.levels.tile_h;
    PyramidBuilderOptions bo;
    bo.width = level.grid.total_columns;
    bo.height = level.grid.total_rows;
    bo.tile_width = tile_w;
    bo.tile_height = tile_h;
    bo.level_count = int(start.levels.size());
    PyramidBuilder builder(bo, outputs.sink(), pool);

    // Each strip is decoded and deconvolved in column chunks, each by one thread while its pixels are in
    // cache; the chunks start on the source level's tile boundaries (the derived tiles take the base
    // level's width, or 256 when it is odd), so no source tile is decoded by two chunks. The gate of a
    // strip needs the top rows of the next one, so the feeder reads ahead, the strip after that in the
    // background (declared after everything `produce` refers to: its destructor waits for that strip).
    // Only the preview needs a strip's RGB after its map is made: strip k's is then in
    // rgb[k % rgb.size()] when strip k is fed, since strips start on multiples of tile_h.
    std::vector<RgbImage> rgb;
    std::atomic<int> broken{0};
    const auto produce = [&](int x, int y, GrayView map) {
        const FrameSourcePool::Lease source(sources);
        const RgbView part =
            rgb.empty() ? source.scratch(map.width(), map.height())
                        : rgb[std::size_t(y / tile_h) % rgb.size()].view().sub(x, 0, map.width(), map.height());
        broken += source->read_region(level, x, y, part);
        plan.deconvolver.run(part, map);
    };
    GatedMapFeeder feeder(builder, pool, plan.gate, level.grid.total_columns, level.grid.total_rows,
                          level.grid.tile_columns);
    if (outputs.has_preview())
        rgb.assign(std::size_t(feeder.strips_ahead() + 1), RgbImage(level.grid.total_columns, tile_h));
    while (!builder.complete()) {
        if (options.cancel && options.cancel->load(std::memory_order_relaxed)) throw ConversionCancelled();
        const int h = builder.next_strip_height();
        const int y = feeder.feed_next(produce);
        if (outputs.has_preview())
            outputs.feed_preview(
                rgb[std::size_t(y / tile_h) % rgb.size()].view().sub(0, 0, level.grid.total_columns, h));
        result.pixels_deconvolved += std::uint64_t(level.grid.total_columns) * std::uint64_t(h);
        ++progress.strips_done;
        if (options.on_progress) options.on_progress(progress);
    }
    result.broken_frames += broken.load();
    // A map of nothing but background is no result: a level whose every frame is broken (a truncated
    // file, pixel data that is not what its header says) fails the conversion with that reason.
    const auto present =
        std::count_if(level.tiles.begin(), level.tiles.end(), [](const FrameRef& tile) { return tile.present(); });
    if (present == 0 || broken.load() >= present) {
        throw Error(
            ErrorCode::CorruptData,
            "level " + std::to_string(start.source_level) + " (" + std::to_string(level.grid.total_columns) + " x " +
                std::to_string(level.grid.total_rows) + "): " +
                (present == 0 ? std::string("no frames") : "all " + std::to_string(present) + " frames are broken") +
                ", nothing to convert");
    }
}

}  // namespace

std::string sensitivity_label(double nominal_magnification) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%gx", nominal_magnification);
    return buf;
}

std::vector<std::string> sensitivity_labels(const WsiSeries& series) {
    std::vector<std::string> labels;
    for (const StartLevelPlan& p : plan_of(series).plan.start_levels) labels.push_back(pyramid_label(p));
    return labels;
}

std::vector<int> start_source_levels(const WsiSeries& series) {
    std::vector<int> levels;
    for (const StartLevelPlan& p : plan_of(series).plan.start_levels) levels.push_back(p.source_level);
    return levels;
}

std::vector<std::string> pyramid_gaps(const WsiSeries& series) {
    // A step more than 1.5 times the smallest is at least one level missing in between (a missing level
    // doubles the step); odd sizes round, which this margin leaves room for.
    constexpr double kGapFactor = 1.5;
    std::vector<const WsiLevel*> levels;
    for (const WsiLevel& level : series.levels)
        if (level.grid.total_columns > 0 && level.grid.total_rows > 0) levels.push_back(&level);
    std::sort(levels.begin(), levels.end(), [](const WsiLevel* a, const WsiLevel* b) {
        return std::int64_t(a->grid.total_columns) * a->grid.total_rows >
               std::int64_t(b->grid.total_columns) * b->grid.total_rows;
    });
    std::vector<double> steps;
    for (std::size_t i = 0; i + 1 < levels.size(); ++i)
        steps.push_back(std::max(double(levels[i]->grid.total_columns) / levels[i + 1]->grid.total_columns,
                                 double(levels[i]->grid.total_rows) / levels[i + 1]->grid.total_rows));
    std::vector<std::string> gaps;
    if (steps.empty()) return gaps;
    const double smallest = *std::min_element(steps.begin(), steps.end());
    for (std::size_t i = 0; i < steps.size(); ++i)
        if (steps[i] > kGapFactor * smallest)
            gaps.push_back(std::to_string(levels[i]->grid.total_columns) + "x" +
                           std::to_string(levels[i]->grid.total_rows) + " -> " +
                           std::to_string(levels[i + 1]->grid.total_columns) + "x" +
                           std::to_string(levels[i + 1]->grid.total_rows));
    return gaps;
}

void check_preview(const WsiSeries& series, const PreviewOptions& preview) {
    resolve_preview(series, plan_of(series).plan, preview);
}

ConversionResult convert_series(const WsiSeries& series, const ConversionParams& params,
                                const ConversionOptions& options) {
    const auto t0 = std::chrono::steady_clock::now();
    NoteSink note(options.on_note);
    const ConversionPlan plan(series, params, options, note);
    const WsiLevel& base = series.levels.front();

    ConversionResult result;
    result.source_bytes = series.total_source_bytes;
    result.base_pixels = std::uint64_t(base.grid.total_columns) * std::uint64_t(base.grid.total_rows);

    ThreadPool pool(options.threads);
    FrameSourcePool sources(pool.size(), note);

    const SensitivityPlan& starts = plan.levels.plan;
    ConversionProgress progress;
    progress.pyramids = int(starts.start_levels.size());
    for (const StartLevelPlan& p : starts.start_levels)
        progress.strips_total += std::uint64_t(p.levels.front().tiles_down);

    if (!has_frame_of_reference(series))
        note("series " + series.series_instance_uid +
             " states no Frame of Reference UID: its derived series cannot be overlaid on it by Frame of Reference; "
             "they share one derived from the series UID");

    for (std::size_t pi = 0; pi < starts.start_levels.size(); ++pi) {
        const StartLevelPlan& start = starts.start_levels[pi];
        const WsiLevel& level = series.levels[std::size_t(start.source_level)];
        progress.pyramid = int(pi);
        const PyramidPlan pyramid = plan_pyramid(series, start, plan, params, options, note);
        DerivedOutputs outputs(pyramid, plan, params, pool);
        ConvertedPyramid out;
        out.start_level = start.source_level;
        out.sensitivity_label = pyramid.label;
        out.series_instance_uid = outputs.series_instance_uid();
        stream_pyramid(level, start, plan, pool, sources, outputs, options, progress, result);
        outputs.finish(out, result);
        result.pyramids.push_back(std::move(out));
        sources.close_all();
    }
    result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return result;
}

}  // namespace scalestain
