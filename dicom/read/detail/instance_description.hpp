// Private to the dicom/ module: the description of one VL WSI file (an instance), read from the
// attributes before its Pixel Data, with every frame placed on its level's tile grid. The series reader
// groups these into series and levels.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "dicom/core/tile_grid.hpp"
#include "dicom/core/wsi_level.hpp"

namespace scalestain {

// One frame of an instance, placed on the tile grid of its level.
struct FramePlacement {
    int frame = 0;         // local to the instance, 0-based
    int tile_index = 0;    // row * tiles_across + col
    double plane_key = 0;  // focal plane index (TILED_FULL) or Z offset (TILED_SPARSE)
    std::string optical_path;
};

struct InstanceDescription {
    WsiInstance instance;
    ImageFlavor flavor = ImageFlavor::Volume;
    std::string study_uid, series_uid, frame_of_reference_uid;
    std::string container_identifier, series_description, study_description, patient_id, patient_name;
    bool has_specimen_description = false;
    TileGrid grid;  // handed on whole to the level or layout built from this instance
    int bits_allocated = 8, bits_stored = 8, samples_per_pixel = 3;
    std::optional<double> spacing_row, spacing_column, origin_x, origin_y;
    std::optional<double> imaged_volume_width, imaged_volume_height;  // mm, as stated (FL)
    int focal_planes = 1;
    std::vector<std::string> optical_paths;
    TileOrganization organization = TileOrganization::TiledFull;
    bool order_assumed = false;
    std::vector<FramePlacement> frames;
    std::vector<std::string> notes;
};

// Which pixel formats describe_instance accepts: the converter's input (8-bit RGB slides), or any (for
// displaying an instance, derived monochrome maps included).
enum class PixelFormats { ColourSlides, Any };

// Reads the description of the file at `path` without loading its pixel data. Throws Error(CorruptData)
// for a file that is not DICOM or whose geometry makes no sense, Error(Unsupported) for another SOP
// class, a grayscale or high bit-depth slide (with PixelFormats::ColourSlides), an unsupported transfer
// syntax or tiles off the tile grid, and Error(Io) when its size cannot be read. Thread-safe.
InstanceDescription describe_instance(const std::string& path, PixelFormats formats = PixelFormats::ColourSlides);

}  // namespace scalestain
