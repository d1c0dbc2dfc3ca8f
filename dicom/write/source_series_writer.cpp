#include "dicom/write/source_series_writer.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "dicom/write/detail/instance_file.hpp"
#include "dicom/write/detail/output_file.hpp"
#include "dicom/write/detail/pixel_data_stream.hpp"
#include "dicom/write/detail/plane_position_items.hpp"
#include "dicom/write/detail/series_spec_checks.hpp"
#include "dicom/write/detail/source_dataset.hpp"
#include "dicom/core/uid_generator.hpp"
#include "pipeline/codecs/codec_htj2k.hpp"
#include "pipeline/codecs/codec_j2k.hpp"
#include "pipeline/codecs/codec_jpeg.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

constexpr std::string_view kSeries = "source series";

[[noreturn]] void invalid(const std::string& what) {
    throw Error(ErrorCode::InvalidArgument, std::string(kSeries) + ": " + what);
}

bool supported_codec(FrameCodec codec) {
    return codec == FrameCodec::Uncompressed || codec == FrameCodec::JpegBaseline ||
           codec == FrameCodec::Jpeg2000Lossless || codec == FrameCodec::Htj2kLossless;
}

std::uint64_t raw_tile_bytes(const SourceSeriesSpec& spec) {
    return std::uint64_t(spec.tile_columns) * std::uint64_t(spec.tile_rows) * 3;
}

int tiles_across(const SourceSeriesSpec& spec, const SourceSeriesLevel& level) {
    return (level.columns + spec.tile_columns - 1) / spec.tile_columns;
}
int tiles_in(const SourceSeriesSpec& spec, const SourceSeriesLevel& level) {
    return tiles_across(spec, level) * ((level.rows + spec.tile_rows - 1) / spec.tile_rows);
}

void validate(const SourceSeriesSpec& spec) {
    if (spec.identity.empty()) invalid("the identity text is empty");
    if (spec.icc_profile.empty()) invalid("an RGB series needs an ICC profile");
    if (!supported_codec(spec.codec))
        invalid("codec " + std::string(to_string(spec.codec)) + " is not offered for RGB (jpeg, j2k, uncompressed)");
    if (spec.codec == FrameCodec::JpegBaseline && (spec.jpeg_quality < 1 || spec.jpeg_quality > 100))
        invalid("JPEG quality must lie in 1..100, got " + std::to_string(spec.jpeg_quality));
    check_tile_size(kSeries, spec.tile_columns, spec.tile_rows);
    if (!(spec.pixel_spacing_mm > 0) || !std::isfinite(spec.pixel_spacing_mm))
        invalid("pixel spacing must be positive");
    if (!(spec.section_thickness_um > 0) || !std::isfinite(spec.section_thickness_um))
        invalid("section thickness must be positive");
    if (!std::isfinite(spec.origin_x_mm) || !std::isfinite(spec.origin_y_mm)) invalid("origin is not finite");
    if (const auto& from = spec.derived_from) {
        if (from->representative_source_path.empty()) invalid("a derived series needs a representative source");
        if (from->source_instances.empty()) invalid("a derived series needs at least one source instance");
        if (from->study_instance_uid.empty() || from->frame_of_reference_uid.empty())
            invalid("a derived series needs the source's Study and Frame of Reference UIDs");
        if (from->derivation_descriptions.size() != spec.levels.size())
            invalid("a derived series needs one derivation description per level");
    }
    check_content_datetime(kSeries, spec.content_datetime);
    check_level_sizes(kSeries, "base", level_sizes(spec.levels));
    for (const SourceSeriesLevel& level : spec.levels)
        if (level.geometry) check_level_geometry(kSeries, *level.geometry);
    for (std::size_t i = 0; i < spec.levels.size(); ++i)
        if (spec.codec == FrameCodec::Uncompressed &&
            std::uint64_t(tiles_in(spec, spec.levels[i])) * raw_tile_bytes(spec) >= 0xFFFFFFFEull)
            invalid("level " + std::to_string(i) + " needs over 4 GiB of native pixel data; use jpeg or j2k");
}

struct SpooledFrame {
    std::int32_t column = 0;
    std::int32_t row = 0;
    std::uint32_t bytes = 0;
};

}  // namespace

SourceSeriesUids source_series_uids(const SourceSeriesSpec& spec) {
    SourceSeriesUids uids;
    uids.study_instance_uid =
        spec.derived_from ? spec.derived_from->study_instance_uid : derive_uid({"study", spec.identity});
    uids.series_instance_uid = derive_uid({"series", spec.identity});
    uids.frame_of_reference_uid = spec.derived_from ? spec.derived_from->frame_of_reference_uid
                                                    : derive_uid({"frame-of-reference", spec.identity});
    uids.pyramid_uid = derive_uid({"pyramid", spec.identity});
    for (std::size_t level = 0; level < spec.levels.size(); ++level)
        uids.instance_uids.push_back(derive_uid({"instance", spec.identity, std::to_string(level)}));
    return uids;
}

LevelGeometry source_level_geometry(const SourceSeriesSpec& spec, int level) {
    const SourceSeriesLevel& l = spec.levels.at(std::size_t(level));
    if (l.geometry) return *l.geometry;
    const SourceSeriesLevel& base = spec.levels.front();
    LevelGeometry g;
    g.imaged_volume_width_mm = double(base.columns) * spec.pixel_spacing_mm;
    g.imaged_volume_height_mm = double(base.rows) * spec.pixel_spacing_mm;
    // The base level keeps the stated spacing; every level below spreads the same extent over its pixels.
    g.spacing_column_mm = level == 0 ? spec.pixel_spacing_mm : g.imaged_volume_width_mm / l.columns;
    g.spacing_row_mm = level == 0 ? spec.pixel_spacing_mm : g.imaged_volume_height_mm / l.rows;
    g.origin_x_mm = spec.origin_x_mm;
    g.origin_y_mm = spec.origin_y_mm;
    return g;
}

void encode_source_frame(ConstRgbView tile, FrameCodec codec, int jpeg_quality, std::vector<std::uint8_t>& out) {
    switch (codec) {
        case FrameCodec::Uncompressed: {
            out.resize(tile.pixel_count() * 3);
            for (int y = 0; y < tile.height(); ++y)
                std::memcpy(out.data() + std::size_t(y) * std::size_t(tile.width()) * 3, tile.row(y),
                            std::size_t(tile.width()) * 3);
            return;
        }
        case FrameCodec::JpegBaseline: {
            JpegEncodeOptions options;
            options.quality = jpeg_quality;
            options.chroma = JpegChroma::S420;
            out = encode_jpeg(tile, options);
            return;
        }
        case FrameCodec::Jpeg2000Lossless: {
            J2kEncodeOptions options;
            options.lossless = true;
            out = encode_j2k(tile, options);
            return;
        }
        case FrameCodec::Htj2kLossless:
            out = encode_htj2k(tile);
            return;
        default:
            throw Error(ErrorCode::Unsupported,
                        "RGB frames cannot be encoded with codec " + std::string(to_string(codec)));
    }
}

namespace {

// Internal linkage: each series writer keeps its own, different LevelState (one definition per unit, not per
// program, so the two never merge).
struct LevelState {
    int tiles_across = 0;
    int tiles = 0;
    int next_tile = 0;
    int stored = 0;
    std::uint64_t stored_bytes = 0;
    std::string part_path;  // the instance being written ("" once complete)
    std::size_t header_bytes = 0;
    std::unique_ptr<PixelDataStream> stream;  // TILED_FULL
    std::string spool_path;                   // TILED_SPARSE
    File spool;
    std::vector<SpooledFrame> spooled;
    bool complete = false;
};

}  // namespace

struct SourceSeriesWriter::Impl {
    SourceSeriesSpec spec;
    SourceSeriesUids uids;
    std::vector<LevelState> levels;
    std::vector<SourceInstance> written;

    std::string final_path(int level) const {
        return (std::filesystem::path(spec.output_directory) / (uids.instance_uids[std::size_t(level)] + ".dcm"))
            .string();
    }

    // Writes the header of `level` with `frames` frames to its ".part" file.
    void write_header(int level, int frames) {
        LevelState& state = levels[std::size_t(level)];
        state.part_path = final_path(level) + ".part";
        state.header_bytes =
            write_instance_header(source_instance_dataset(spec, uids, level, frames), state.part_path, spec.codec);
    }

    void open_full(int level) {
        LevelState& state = levels[std::size_t(level)];
        write_header(level, state.tiles);
        state.stream = std::make_unique<PixelDataStream>(state.part_path, is_encapsulated(spec.codec), state.tiles,
                                                         std::size_t(raw_tile_bytes(spec)));
    }

    void open_spool(int level) {
        LevelState& state = levels[std::size_t(level)];
        state.spool_path = final_path(level) + ".frames.part";
        state.spool = open_file(state.spool_path, "w+b");
    }

    // Header, plane positions and the spooled frames of a complete TILED_SPARSE level.
    void write_sparse(int level) {
        LevelState& state = levels[std::size_t(level)];
        write_header(level, state.stored);
        const LevelGeometry geometry = source_level_geometry(spec, level);
        {
            File header = open_file(state.part_path, "ab");
            std::vector<std::uint8_t> bytes;
            append_per_frame_sequence_start(bytes);
            for (const SpooledFrame& f : state.spooled) {
                const int row0 = f.row * spec.tile_rows, column0 = f.column * spec.tile_columns;
                // Image Orientation (Slide) 0\-1\0\-1\0\0: rows run towards -X, columns towards -Y.
                append_plane_position_item(bytes, geometry.origin_x_mm - row0 * geometry.spacing_row_mm,
                                           geometry.origin_y_mm - column0 * geometry.spacing_column_mm, column0 + 1,
                                           row0 + 1);
                if (bytes.size() > (1u << 16)) {
                    write_bytes(header.get(), bytes.data(), bytes.size(), state.part_path);
                    bytes.clear();
                }
            }
            append_per_frame_sequence_end(bytes);
            write_bytes(header.get(), bytes.data(), bytes.size(), state.part_path);
            close_file(header, state.part_path);
        }
        PixelDataStream stream(state.part_path, is_encapsulated(spec.codec), state.stored,
                               std::size_t(raw_tile_bytes(spec)));
        seek_to(state.spool.get(), 0, state.spool_path);
        std::vector<std::uint8_t> frame;
        for (const SpooledFrame& f : state.spooled) {
            frame.resize(f.bytes);
            if (std::fread(frame.data(), 1, frame.size(), state.spool.get()) != frame.size())
                throw Error(ErrorCode::Io, "cannot read back " + state.spool_path);
            stream.write_frame(frame);
        }
        stream.close();
        state.spool.reset();
        std::filesystem::remove(state.spool_path);
        state.spool_path.clear();
        state.spooled = {};
    }

    void complete_level(int level) {
        LevelState& state = levels[std::size_t(level)];
        if (spec.sparse) {
            write_sparse(level);
        } else {
            state.stream->close();
            state.stream.reset();
        }
        const std::string path = final_path(level);
        publish_instance(state.part_path, path, state.header_bytes, spec.codec,
                         double(raw_tile_bytes(spec)) * state.stored, state.stored_bytes);
        state.part_path.clear();
        state.complete = true;
        written.push_back({path, uids.instance_uids[std::size_t(level)], level, state.stored});
    }

    LevelState& next_tile_of(int level) {
        if (level < 0 || std::size_t(level) >= levels.size()) invalid("there is no level " + std::to_string(level));
        LevelState& state = levels[std::size_t(level)];
        if (state.next_tile == state.tiles) invalid("level " + std::to_string(level) + " already has all its tiles");
        return state;
    }
};

SourceSeriesWriter::SourceSeriesWriter(SourceSeriesSpec spec) : impl_(std::make_unique<Impl>()) {
    validate(spec);
    std::error_code ec;
    if (!std::filesystem::is_directory(spec.output_directory, ec))
        throw Error(ErrorCode::NotFound, "output directory does not exist: " + spec.output_directory);
    if (spec.content_datetime.empty()) spec.content_datetime = local_datetime_now();
    Impl& m = *impl_;
    m.spec = std::move(spec);
    m.uids = source_series_uids(m.spec);
    for (const SourceSeriesLevel& level : m.spec.levels) {
        LevelState state;
        state.tiles_across = tiles_across(m.spec, level);
        state.tiles = tiles_in(m.spec, level);
        m.levels.push_back(std::move(state));
    }
}

SourceSeriesWriter::~SourceSeriesWriter() {
    for (LevelState& state : impl_->levels) {
        state.stream.reset();
        state.spool.reset();
        std::error_code ec;
        if (!state.part_path.empty()) std::filesystem::remove(state.part_path, ec);
        if (!state.spool_path.empty()) std::filesystem::remove(state.spool_path, ec);
    }
}

const SourceSeriesUids& SourceSeriesWriter::uids() const noexcept { return impl_->uids; }

int SourceSeriesWriter::remaining_tiles(int level) const {
    if (level < 0 || std::size_t(level) >= impl_->levels.size()) invalid("there is no level " + std::to_string(level));
    const LevelState& state = impl_->levels[std::size_t(level)];
    return state.tiles - state.next_tile;
}

int SourceSeriesWriter::frames_stored(int level) const {
    if (level < 0 || std::size_t(level) >= impl_->levels.size()) invalid("there is no level " + std::to_string(level));
    return impl_->levels[std::size_t(level)].stored;
}

void SourceSeriesWriter::add_frame(int level, std::span<const std::uint8_t> frame) {
    Impl& m = *impl_;
    LevelState& state = m.next_tile_of(level);
    if (m.spec.sparse) {
        if (!state.spool) m.open_spool(level);
        if (frame.size() > 0xFFFFFFF0u) invalid("a frame of " + std::to_string(frame.size()) + " bytes");
        write_bytes(state.spool.get(), frame.data(), frame.size(), state.spool_path);
        state.spooled.push_back(
            {state.next_tile % state.tiles_across, state.next_tile / state.tiles_across, std::uint32_t(frame.size())});
    } else {
        if (!state.stream) m.open_full(level);
        state.stream->write_frame(frame);
    }
    state.stored_bytes += frame.size();
    ++state.stored;
    if (++state.next_tile == state.tiles) m.complete_level(level);
}

void SourceSeriesWriter::skip_frame(int level) {
    Impl& m = *impl_;
    LevelState& state = m.next_tile_of(level);
    if (!m.spec.sparse)
        invalid("a TILED_FULL level stores every tile; cannot skip one of level " + std::to_string(level));
    if (state.next_tile + 1 == state.tiles && state.stored == 0)
        invalid("level " + std::to_string(level) + " would have no frame; an instance needs one");
    if (++state.next_tile == state.tiles) m.complete_level(level);
}

std::vector<SourceInstance> SourceSeriesWriter::finish() {
    for (std::size_t level = 0; level < impl_->levels.size(); ++level)
        if (int missing = remaining_tiles(int(level)))
            invalid("level " + std::to_string(level) + " lacks " + std::to_string(missing) + " tiles");
    std::vector<SourceInstance> result = impl_->written;
    std::sort(result.begin(), result.end(),
              [](const SourceInstance& a, const SourceInstance& b) { return a.level < b.level; });
    return result;
}

}  // namespace scalestain
