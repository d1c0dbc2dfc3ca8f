// Plain description of a VL Whole Slide Microscopy series: its pyramid levels, the instances (files) that
// hold each level, and where each tile of a level is stored. Produced by scan_paths (wsi_series_reader.hpp),
// consumed by FrameSource (frame_source.hpp) and by the derived-series writer. No DICOM toolkit types here:
// everything is copyable plain data.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "dicom/core/tile_grid.hpp"

namespace scalestain {

inline constexpr const char* kVlWholeSlideMicroscopySopClass = "1.2.840.10008.5.1.4.1.1.77.1.6";

// How frames are laid out over the total pixel matrix (Dimension Organization Type).
enum class TileOrganization {
    TiledFull,    // implicit order: columns fastest, then rows, then focal planes, then optical paths
    TiledSparse,  // every frame names its position in Plane Position (Slide) Sequence
};

// Image Type value 3. Only Volume levels are processed; the others are listed for the record.
enum class ImageFlavor { Volume, Label, Overview, Thumbnail };

// One file contributing frames to a level.
struct WsiInstance {
    std::string path;
    std::string sop_instance_uid;
    std::string sop_class_uid;
    std::string transfer_syntax_uid;
    std::string photometric_interpretation;  // as labelled in the file; the codestream may say otherwise
    int planar_configuration = 0;            // 0 interleaved, 1 colour-by-plane (uncompressed only)
    int number_of_frames = 0;
    std::uint64_t file_bytes = 0;
};

// Where a tile is stored: frame `frame` (0-based, local to the instance) of `instances[instance]`.
struct FrameRef {
    int instance = -1;
    int frame = -1;
    bool present() const { return instance >= 0; }
};

// A label, overview or thumbnail image: recognised, not processed.
struct WsiAssociatedImage {
    ImageFlavor flavor = ImageFlavor::Label;
    std::string path;
    std::string sop_instance_uid;
    int columns = 0;
    int rows = 0;
};

struct WsiLevel {
    std::string series_instance_uid;
    std::string frame_of_reference_uid;  // may differ between levels of one series (reported, not fatal)

    TileGrid grid;  // shared by every instance of the level

    // Pixel Spacing in mm: spacing between rows (vertical), then between columns (horizontal).
    // Absent when neither the functional groups nor the Imaged Volume Width give it.
    std::optional<double> pixel_spacing_row_mm;
    std::optional<double> pixel_spacing_column_mm;
    // Total Pixel Matrix Origin Sequence: X/Y offset in the slide coordinate system, mm.
    std::optional<double> origin_x_mm;
    std::optional<double> origin_y_mm;
    // Imaged Volume Width / Height in mm, as the file states them (FL, so exact as float); absent when not
    // stated or not positive.
    std::optional<double> imaged_volume_width_mm;
    std::optional<double> imaged_volume_height_mm;

    int focal_planes = 1;                    // focal planes present in the level
    std::vector<std::string> optical_paths;  // Optical Path Identifiers present, in first-seen order
    int chosen_focal_plane = 0;              // the plane whose tiles are in `tiles` (0-based)
    std::string chosen_optical_path;         // the path whose tiles are in `tiles` ("" if unnamed)

    std::string photometric_interpretation;  // of the first instance
    int samples_per_pixel = 3;
    int bits_allocated = 8;
    int bits_stored = 8;
    std::string transfer_syntax_uid;  // of the first instance; each instance keeps its own
    int number_of_frames = 0;         // sum over instances
    TileOrganization organization = TileOrganization::TiledFull;
    // True when the file gave neither a Dimension Organization Type nor frame positions, so that the
    // TILED_FULL order in `tiles` is an assumption (resolve_assumed_frame_order can check it on pixels).
    bool frame_order_assumed = false;

    std::vector<WsiInstance> instances;
    // grid.tiles_across() * grid.tiles_down() entries, row-major: tiles[row * grid.tiles_across() + col].
    // An absent entry (sparse level with holes) is read as background.
    std::vector<FrameRef> tiles;

    std::vector<std::string> notes;  // lenient-reading decisions worth logging ("assumed TILED_FULL ...")

    // The frame holding tile (col, row); an absent FrameRef when outside the grid or missing.
    FrameRef tile(int col, int row) const {
        if (col < 0 || row < 0 || col >= grid.tiles_across() || row >= grid.tiles_down()) return {};
        return tiles[std::size_t(row) * std::size_t(grid.tiles_across()) + std::size_t(col)];
    }
};

struct WsiSeries {
    std::string study_instance_uid;
    std::string series_instance_uid;
    std::string container_identifier;
    bool has_specimen_description = false;  // Specimen Description Sequence present in some instance
    std::string series_description;
    std::string study_description;
    std::string patient_id;    // for logging only
    std::string patient_name;  // for logging only
    // A file of the series the writer re-reads to copy the Patient, Study and Specimen modules from:
    // the first instance of the largest level.
    std::string representative_path;
    std::uint64_t total_source_bytes = 0;  // sum of the sizes of every file of the series

    std::vector<WsiLevel> levels;  // largest first (levels[0] is the base)
    std::vector<WsiAssociatedImage> associated_images;
    // Distinct Frame of Reference UIDs over the levels, first-seen order; more than one is reported.
    std::vector<std::string> frame_of_reference_uids;
    std::vector<std::string> notes;
};

}  // namespace scalestain
