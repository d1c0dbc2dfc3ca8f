#include "dicom/write/derived_series_writer.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>

#include "dicom/write/detail/derived_dataset.hpp"
#include "dicom/write/detail/instance_file.hpp"
#include "dicom/write/detail/pixel_data_stream.hpp"
#include "dicom/write/detail/series_spec_checks.hpp"
#include "dicom/core/uid_generator.hpp"
#include "pipeline/codecs/codec_rle.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

constexpr std::uint64_t kMaxInstanceBytes = std::uint64_t(3) << 30;

constexpr std::string_view kSeries = "derived series";

[[noreturn]] void invalid(const std::string& what) {
    throw Error(ErrorCode::InvalidArgument, std::string(kSeries) + ": " + what);
}

bool parametric_map(const DerivedSeriesSpec& spec) { return spec.carrier == DerivedCarrier::ParametricMap; }

std::size_t tile_bytes(const DerivedSeriesSpec& spec) { return raw_frame_bytes(spec); }

// Largest stored size of one frame: raw for native pixel data; for RLE its exact bound and the item header
// and padding; for the other codecs, raw plus room for a codestream that does not compress (noise at JPEG
// quality 100), its markers and the item header.
std::uint64_t worst_frame_bytes(const DerivedSeriesSpec& spec) {
    const std::uint64_t raw = tile_bytes(spec);
    if (spec.codec == FrameCodec::RleLossless) return rle_max_encoded_bytes(spec.tile_columns, spec.tile_rows, 1) + 9;
    // JPEG 2000 of 16-bit words holding 8-bit values: as large as the 8-bit codestream, within the bound.
    return is_encapsulated(spec.codec) ? raw + raw / 2 + 4096 : raw;
}

void validate(const DerivedSeriesSpec& spec) {
    if (spec.source_instances.empty()) invalid("no source instances");
    for (const SourceInstanceRef& ref : spec.source_instances)
        if (ref.sop_class_uid.empty() || ref.sop_instance_uid.empty() || ref.series_instance_uid.empty() ||
            ref.study_instance_uid.empty())
            invalid("a source instance reference lacks a UID");
    if (spec.study_instance_uid.empty() || spec.frame_of_reference_uid.empty())
        invalid("Study Instance UID and Frame of Reference UID are required");
    check_tile_size(kSeries, spec.tile_columns, spec.tile_rows);
    if (!(spec.pixel_spacing_row_mm > 0) || !(spec.pixel_spacing_column_mm > 0) ||
        !std::isfinite(spec.pixel_spacing_row_mm) || !std::isfinite(spec.pixel_spacing_column_mm))
        invalid("pixel spacing must be positive");
    if (!(spec.assumed_section_thickness_um > 0) || !std::isfinite(spec.assumed_section_thickness_um))
        invalid("assumed section thickness must be positive");
    if (!std::isfinite(spec.origin_x_mm) || !std::isfinite(spec.origin_y_mm)) invalid("origin is not finite");
    if (!(spec.imaged_volume_width_mm >= 0) || !(spec.imaged_volume_height_mm >= 0) ||
        !std::isfinite(spec.imaged_volume_width_mm) || !std::isfinite(spec.imaged_volume_height_mm))
        invalid("imaged volume size must be 0 (unknown) or positive");
    for (const DerivedLevel& level : spec.levels)
        if (level.geometry) check_level_geometry(kSeries, *level.geometry);
    check_level_sizes(kSeries, "start", level_sizes(spec.levels));
    if (spec.max_instance_bytes < worst_frame_bytes(spec) || spec.max_instance_bytes > kMaxInstanceBytes)
        invalid("instance size limit must lie between one frame (" + std::to_string(worst_frame_bytes(spec)) +
                " bytes) and 3 GiB");
    check_content_datetime(kSeries, spec.content_datetime);
    if (spec.codec == FrameCodec::JpegBaseline && (spec.jpeg_quality < 1 || spec.jpeg_quality > 100))
        invalid("JPEG quality must lie in 1..100");
    if (parametric_map(spec) && !encodes_16_bits(spec.codec))
        invalid("a Parametric Map is written uncompressed or in JPEG 2000, not " + std::string(to_string(spec.codec)));
    validate_stain_metadata(spec.stain);
}

int tiles_in(const DerivedSeriesSpec& spec, const DerivedLevel& level) {
    const int across = (level.columns + spec.tile_columns - 1) / spec.tile_columns;
    const int down = (level.rows + spec.tile_rows - 1) / spec.tile_rows;
    return across * down;
}

int frames_per_instance(const DerivedSeriesSpec& spec) {
    const std::uint64_t n = spec.max_instance_bytes / worst_frame_bytes(spec);
    return int(std::min<std::uint64_t>(n, 0x7FFFFFFF));
}

std::string g17(double v) {
    char buffer[40];
    std::snprintf(buffer, sizeof buffer, "%.17g", v);
    return buffer;
}

// Everything that changes the pixels or how they are split into instances, in a fixed textual form.
std::string canonical_parameters(const DerivedSeriesSpec& spec) {
    const StainMetadata& s = spec.stain;
    std::string text = "study=" + spec.study_instance_uid + ";for=" + spec.frame_of_reference_uid + ";sources=";
    for (const SourceInstanceRef& ref : spec.source_instances) text += ref.sop_instance_uid + ",";
    text += ";preset=" + s.preset + ";channels=" + s.channel_names[0] + "," + s.channel_names[1] + "," +
            s.channel_names[2] + ";od=";
    for (const Vec3& row : s.od_vectors)
        for (double v : row) text += g17(v) + ",";
    text += ";target=" + std::to_string(s.target_channel) + ";map=" + g17(s.od_background) + "," + g17(s.od_full) +
            ";start=" + std::to_string(s.start_level) + ";version=" + s.software_version +
            ";sensitivity=" + s.sensitivity_label + ";spacing=" + g17(spec.pixel_spacing_row_mm) + "," +
            g17(spec.pixel_spacing_column_mm) + ";origin=" + g17(spec.origin_x_mm) + "," + g17(spec.origin_y_mm) +
            ";tile=" + std::to_string(spec.tile_columns) + "x" + std::to_string(spec.tile_rows);
    // Ungated series keep the UIDs they had before the gate existed.
    if (s.gate_kind != GateKind::None)
        text += ";gate=" + std::string(gate_kind_name(s.gate_kind)) + "," + std::to_string(s.gate_size) + "," +
                g17(s.od_strong);
    text += ";levels=";
    for (const DerivedLevel& level : spec.levels)
        text += std::to_string(level.columns) + "x" + std::to_string(level.rows) + "/" +
                std::to_string(level.downsample) + ",";
    text += ";codec=" + std::string(to_string(spec.codec));
    if (is_lossy(spec.codec)) text += ";quality=" + std::to_string(spec.jpeg_quality);
    text += ";limit=" + std::to_string(spec.max_instance_bytes);
    if (spec.palette) text += ";palette";  // other bytes, other UIDs; without it, the UIDs they always had
    if (parametric_map(spec)) text += ";carrier=parametric-map";
    return text;
}

}  // namespace

std::size_t raw_frame_bytes(const DerivedSeriesSpec& spec) {
    return std::size_t(spec.tile_columns) * std::size_t(spec.tile_rows) * (parametric_map(spec) ? 2 : 1);
}

LevelGeometry derived_level_geometry(const DerivedSeriesSpec& spec, int level) {
    const DerivedLevel& l = spec.levels.at(std::size_t(level));
    if (l.geometry) return *l.geometry;
    // levels[0] is the start level unless the spec leaves it out (downsample > 1); then the extent is the
    // caller's to give, and this default only an approximation.
    const DerivedLevel& first = spec.levels.front();
    LevelGeometry g;
    g.imaged_volume_width_mm = spec.imaged_volume_width_mm > 0
                                   ? spec.imaged_volume_width_mm
                                   : double(first.columns) * first.downsample * spec.pixel_spacing_column_mm;
    g.imaged_volume_height_mm = spec.imaged_volume_height_mm > 0
                                    ? spec.imaged_volume_height_mm
                                    : double(first.rows) * first.downsample * spec.pixel_spacing_row_mm;
    // The start level keeps its stated spacing; every other level spreads the same extent over its pixels.
    g.spacing_column_mm = l.downsample == 1 ? spec.pixel_spacing_column_mm : g.imaged_volume_width_mm / l.columns;
    g.spacing_row_mm = l.downsample == 1 ? spec.pixel_spacing_row_mm : g.imaged_volume_height_mm / l.rows;
    g.origin_x_mm = spec.origin_x_mm;
    g.origin_y_mm = spec.origin_y_mm;
    return g;
}

std::vector<int> instances_per_level(const DerivedSeriesSpec& spec) {
    validate(spec);
    const int per_instance = frames_per_instance(spec);
    std::vector<int> counts;
    for (const DerivedLevel& level : spec.levels)
        counts.push_back((tiles_in(spec, level) + per_instance - 1) / per_instance);
    return counts;
}

DerivedSeriesUids derived_series_uids(const DerivedSeriesSpec& spec) {
    const std::vector<int> parts = instances_per_level(spec);
    const std::string params = canonical_parameters(spec);
    DerivedSeriesUids uids;
    uids.series_instance_uid = derive_uid({"series", params});
    uids.pyramid_uid = derive_uid({"pyramid", params});
    for (std::size_t level = 0; level < parts.size(); ++level) {
        uids.instance_uids.emplace_back();
        for (int part = 0; part < parts[level]; ++part)
            uids.instance_uids.back().push_back(
                derive_uid({"instance", params, std::to_string(level), std::to_string(part)}));
    }
    return uids;
}

namespace {

// Internal linkage: each series writer keeps its own, different LevelState (one definition per unit, not per
// program, so the two never merge).
struct LevelState {
    int tiles_across = 0;
    int tiles = 0;
    int next_tile = 0;
    int part = 0;
    std::unique_ptr<PixelDataStream> stream;
    std::string part_path;
    std::size_t header_bytes = 0;    // of the open part, before Pixel Data
    std::uint64_t stored_bytes = 0;  // encoded frame bytes of the open part
};

}  // namespace

struct DerivedSeriesWriter::Impl {
    DerivedSeriesSpec spec;
    DerivedSeriesUids uids;
    std::unique_ptr<DerivedDatasetBuilder> builder;
    std::optional<DerivedTileEncoder> encoder;  // add_tile's
    EncodedTile encoded;
    std::vector<LevelState> levels;
    std::vector<int> first_instance_number;  // per level
    int frames_per_instance = 0;
    std::vector<WrittenInstance> written;

    int frames_in_part(int level, int part) const {
        return std::min(frames_per_instance, levels[std::size_t(level)].tiles - part * frames_per_instance);
    }

    std::string final_path(int level, int part) const {
        return (std::filesystem::path(spec.output_directory) /
                (uids.instance_uids[std::size_t(level)][std::size_t(part)] + ".dcm"))
            .string();
    }

    void open_part(int level) {
        LevelState& state = levels[std::size_t(level)];
        InstancePlacement placement;
        placement.level = level;
        placement.part = state.part;
        placement.parts = int(uids.instance_uids[std::size_t(level)].size());
        placement.frames = frames_in_part(level, state.part);
        placement.first_frame = state.part * frames_per_instance;
        placement.instance_number = first_instance_number[std::size_t(level)] + state.part;
        state.part_path = final_path(level, state.part) + ".part";
        state.header_bytes = write_instance_header(builder->instance(placement), state.part_path, spec.codec);
        builder->append_per_frame_groups(placement, state.part_path);
        state.stored_bytes = 0;
        state.stream = std::make_unique<PixelDataStream>(state.part_path, is_encapsulated(spec.codec), placement.frames,
                                                         tile_bytes(spec), parametric_map(spec) ? 16 : 8);
    }

    void close_part(int level) {
        LevelState& state = levels[std::size_t(level)];
        state.stream->close();
        state.stream.reset();
        const std::string path = final_path(level, state.part);
        publish_instance(state.part_path, path, state.header_bytes, spec.codec,
                         double(tile_bytes(spec)) * frames_in_part(level, state.part), state.stored_bytes);
        state.part_path.clear();
        written.push_back({path, uids.instance_uids[std::size_t(level)][std::size_t(state.part)], level, state.part,
                           frames_in_part(level, state.part)});
        ++state.part;
    }
};

DerivedSeriesWriter::DerivedSeriesWriter(DerivedSeriesSpec spec) : impl_(std::make_unique<Impl>()) {
    Impl& m = *impl_;
    m.uids = derived_series_uids(spec);  // validates
    std::error_code ec;
    if (!std::filesystem::is_directory(spec.output_directory, ec))
        throw Error(ErrorCode::NotFound, "output directory does not exist: " + spec.output_directory);
    if (spec.content_datetime.empty()) spec.content_datetime = local_datetime_now();
    m.spec = std::move(spec);
    m.encoder.emplace(m.spec);
    m.builder = std::make_unique<DerivedDatasetBuilder>(m.spec, m.uids);
    m.frames_per_instance = frames_per_instance(m.spec);
    int instance_number = 1;
    for (std::size_t i = 0; i < m.spec.levels.size(); ++i) {
        LevelState state;
        state.tiles_across = (m.spec.levels[i].columns + m.spec.tile_columns - 1) / m.spec.tile_columns;
        state.tiles = tiles_in(m.spec, m.spec.levels[i]);
        m.levels.push_back(std::move(state));
        m.first_instance_number.push_back(instance_number);
        instance_number += int(m.uids.instance_uids[i].size());
    }
}

DerivedSeriesWriter::~DerivedSeriesWriter() {
    if (!impl_) return;
    for (LevelState& state : impl_->levels) {
        if (state.part_path.empty()) continue;
        state.stream.reset();
        std::error_code ec;
        std::filesystem::remove(state.part_path, ec);
    }
}

const DerivedSeriesUids& DerivedSeriesWriter::uids() const noexcept { return impl_->uids; }

int DerivedSeriesWriter::remaining_tiles(int level) const {
    if (level < 0 || std::size_t(level) >= impl_->levels.size())
        throw Error(ErrorCode::InvalidArgument, "derived series has no level " + std::to_string(level));
    const LevelState& state = impl_->levels[std::size_t(level)];
    return state.tiles - state.next_tile;
}

DerivedTileEncoder::DerivedTileEncoder(const DerivedSeriesSpec& spec)
    : tile_columns_(spec.tile_columns),
      tile_rows_(spec.tile_rows),
      encoder_(make_frame_encoder(spec.codec, spec.jpeg_quality, parametric_map(spec) ? 16 : 8)),
      padded_(spec.tile_columns, spec.tile_rows) {}

void DerivedTileEncoder::encode(ConstGrayView tile, EncodedTile& out) {
    if (tile.width() < 1 || tile.height() < 1 || tile.width() > tile_columns_ || tile.height() > tile_rows_)
        throw Error(ErrorCode::InvalidArgument, "tile of " + std::to_string(tile.width()) + "x" +
                                                    std::to_string(tile.height()) + " for frames of " +
                                                    std::to_string(tile_columns_) + "x" + std::to_string(tile_rows_));
    ConstGrayView frame = tile;
    if (tile.width() != tile_columns_ || tile.height() != tile_rows_) {
        // TILED_FULL frames are whole tiles: the part outside the matrix is background (no stain).
        std::fill(padded_.data(), padded_.data() + padded_.size_bytes(), std::uint8_t(0));
        copy_pixels(tile, padded_.view().sub(0, 0, tile.width(), tile.height()));
        frame = padded_.view();
    }
    out.width = tile.width();
    out.height = tile.height();
    encoder_->encode(frame, out.frame);
}

void DerivedSeriesWriter::add_tile(int level, ConstGrayView tile) {
    impl_->encoder->encode(tile, impl_->encoded);
    add_encoded_tile(level, impl_->encoded);
}

void DerivedSeriesWriter::add_encoded_tile(int level, const EncodedTile& tile) {
    Impl& m = *impl_;
    if (remaining_tiles(level) == 0)
        throw Error(ErrorCode::InvalidArgument, "level " + std::to_string(level) + " already has all its tiles");
    LevelState& state = m.levels[std::size_t(level)];
    const DerivedLevel& size = m.spec.levels[std::size_t(level)];
    const int col = state.next_tile % state.tiles_across;
    const int row = state.next_tile / state.tiles_across;
    const int inside_w = std::min(m.spec.tile_columns, size.columns - col * m.spec.tile_columns);
    const int inside_h = std::min(m.spec.tile_rows, size.rows - row * m.spec.tile_rows);
    const bool full = tile.width == m.spec.tile_columns && tile.height == m.spec.tile_rows;
    if (!full && (tile.width != inside_w || tile.height != inside_h))
        throw Error(ErrorCode::InvalidArgument, "tile (" + std::to_string(col) + ", " + std::to_string(row) +
                                                    ") of level " + std::to_string(level) + " is " +
                                                    std::to_string(tile.width) + "x" + std::to_string(tile.height) +
                                                    ", expected " + std::to_string(m.spec.tile_columns) + "x" +
                                                    std::to_string(m.spec.tile_rows) + " or " +
                                                    std::to_string(inside_w) + "x" + std::to_string(inside_h));
    if (!state.stream) m.open_part(level);
    state.stream->write_frame(tile.frame);
    state.stored_bytes += tile.frame.size();
    ++state.next_tile;
    if (state.next_tile == state.tiles || state.next_tile % m.frames_per_instance == 0) m.close_part(level);
}

std::vector<WrittenInstance> DerivedSeriesWriter::finish() {
    for (std::size_t level = 0; level < impl_->levels.size(); ++level)
        if (int missing = remaining_tiles(int(level)))
            throw Error(ErrorCode::InvalidArgument,
                        "level " + std::to_string(level) + " lacks " + std::to_string(missing) + " tiles");
    std::vector<WrittenInstance> result = impl_->written;
    std::stable_sort(result.begin(), result.end(), [](const WrittenInstance& a, const WrittenInstance& b) {
        return a.level != b.level ? a.level < b.level : a.concatenation_part < b.concatenation_part;
    });
    return result;
}

}  // namespace scalestain
