// Internal to dicom/ (includes DCMTK): the attributes every VL Whole Slide Microscopy instance this module
// writes fills the same way, whether scanner-side RGB (source_dataset.hpp) or a Scale Stain map
// (derived_dataset.hpp): series identity and equipment, the Whole Slide Microscopy Image attributes of a
// level, the TILED_FULL / TILED_SPARSE Dimension Index, the single optical path, 8-bit Image Pixel and the
// Lossy Image Compression history. Every function throws Error(Internal) naming the attribute when DCMTK
// refuses a value, and is as thread-safe as the item it writes.
#pragma once

#include <string>
#include <string_view>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdatset.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcitem.h>
#include <dcmtk/dcmdata/dcuid.h>

#include "dicom/core/dcmtk_util.hpp"
#include "dicom/write/derived_series_writer.hpp"
#include "dicom/write/frame_encoder.hpp"
#include "dicom/core/lossy_history.hpp"
#include "pipeline/image.hpp"

namespace scalestain {

inline constexpr dcmtk::Code kBrightfieldIllumination{"111744", "DCM", "Brightfield illumination"};

// With a lossy codec, the last value of Lossy Image Compression Ratio is written as this 16-character
// placeholder, to be overwritten in place (patch_compression_ratio, instance_file.hpp) once the frames are
// written.
inline constexpr const char* kRatioPlaceholder = "0000000000000000";

// What sets one series apart from another.
struct WsiSeriesIdentity {
    std::string_view study_instance_uid;
    std::string_view series_instance_uid;
    std::string_view frame_of_reference_uid;
    int series_number = 1;
    std::string_view series_description;
    std::string_view content_datetime;  // "YYYYMMDDHHMMSS"
    std::string_view model_name;        // Manufacturer's Model Name
    std::string_view software_version;
    std::string_view sop_class_uid = UID_VLWholeSlideMicroscopyImageStorage;
};

// SOP Class, Study Instance UID, General Series (Modality SM), Frame of Reference UID, General and Enhanced
// General Equipment (this software) and Content Date and Time: what every series written here states.
void put_series_identity(DcmItem& dataset, const WsiSeriesIdentity& series);

// put_series_identity, then the Whole Slide Microscopy Series and General Acquisition
// where `dataset` lacks it (a source that states no acquisition time: the pixels were made now, which is all
// that is known). Burned In Annotation, Specimen Label in Image: NO; Volumetric Properties: VOLUME.
void put_wsi_series(DcmItem& dataset, const WsiSeriesIdentity& series);

// What a pyramid shares on every level.
struct WsiPyramidPlacement {
    std::string_view pyramid_uid;
    double imaged_volume_depth_um = 0;
};

// The Whole Slide Microscopy Image attributes shared by every level of a pyramid: Image Orientation (Slide),
// Focus Method and Extended Depth of Field where `dataset` lacks them (copied from a source otherwise),
// Imaged Volume Depth, one focal plane and Pyramid UID.
void put_wsi_pyramid(DcmItem& dataset, const WsiPyramidPlacement& pyramid);

// The section a series shows: Slice Thickness (mm, Pixel Measures) and Imaged Volume Depth (um).
struct SectionDepth {
    double slice_thickness_mm = 0;
    double imaged_volume_depth_um = 0;
};

// The section of `source` (a representative source instance): its Slice Thickness (shared Pixel Measures)
// and Imaged Volume Depth, each taken from the other when only one is stated, both `assumed_um` when
// neither is (both are Type 1 in a WSI instance and must be > 0). Never throws.
SectionDepth source_section(DcmItem& source, double assumed_um);

// One level's instance.
struct WsiLevelInstance {
    std::string_view sop_instance_uid;
    int instance_number = 1;
    const char* image_type = "";  // all four values, e.g. "DERIVED\\PRIMARY\\VOLUME\\RESAMPLED"
    int frames = 0;
    int columns = 0;  // Total Pixel Matrix
    int rows = 0;
    int downsample = 1;      // from the base level
    LevelGeometry geometry;  // spacing, Total Pixel Matrix Origin (slide coordinates), Imaged Volume size
    double slice_thickness_mm = 0;
    // The functional group that carries Frame Type: a Parametric Map's is its own.
    DcmTagKey frame_type_sequence = DCM_WholeSlideMicroscopyImageFrameTypeSequence;
};

// SOP Instance UID, Instance Number, Image Type, Number of Frames, the Total Pixel Matrix, its origin and the
// Imaged Volume size, Derivation Code "Spatial resampling" below the base level, and the Shared Functional
// Groups Sequence
// (Pixel Measures, the level's frame_type_sequence with Frame Type). Returns the shared functional groups item (owned
// by `dataset`) for the caller's further groups.
DcmItem& put_wsi_level(DcmItem& dataset, const WsiLevelInstance& level);

// Multi-frame Dimension: TILED_FULL or TILED_SPARSE, indexed by the tile's row and column position, with a
// Dimension Organization UID derived from the series'.
void put_tile_dimensions(DcmItem& dataset, const std::string& series_instance_uid, bool sparse);

// The Optical Path Sequence of a single path, identifier "1", with `description`, `illumination` and
// full-spectrum illumination colour, and Number of Optical Paths 1. Returns the path's item (owned by
// `dataset`) for the caller's further attributes.
DcmItem& put_single_optical_path(DcmItem& dataset, std::string_view description, const dcmtk::Code& illumination);

// The source's optical path `identifier` ("" or not found: its first) copied as the single optical path of
// `dataset` (its identification, illumination, lenses, filters, ICC profile...), or, for a source without
// one, a brightfield full-spectrum path "1" described as "Brightfield, full spectrum". Number of Optical
// Paths 1. Returns the path's item (owned by `dataset`).
DcmItem& put_source_optical_path(DcmItem& dataset, DcmItem& source, const std::string& identifier);

// Replaces the Palette Color Lookup Table Sequence of optical path `path` by a 256-entry table with 16-bit
// entries running linearly from black (pixel value 0) to `colour` (255): for MONOCHROME2 maps.
void put_palette(DcmItem& path, Rgb8 colour);

// Image Pixel of unsigned samples of `bits` bits (8 or 16): Samples per Pixel, Photometric Interpretation,
// Rows and Columns of a frame, Bits Allocated and Stored `bits`, High Bit bits - 1, Pixel Representation 0.
void put_image_pixel(DcmItem& dataset, int samples_per_pixel, std::string_view photometric, int columns, int rows,
                     int bits = 8);

// The lossy compression history of the representative source `source`, read from the file at `path` (its
// size estimates a missing ratio, see source_lossy_history). Never throws.
LossyHistory representative_source_history(DcmDataset& source, const std::string& path);

// Lossy Image Compression, Method and Ratio of pixels with `history`, then encoded with `codec`: a lossy
// codec adds its method and, as its ratio, kRatioPlaceholder.
void put_lossy_compression(DcmItem& dataset, LossyHistory history, FrameCodec codec);

}  // namespace scalestain
