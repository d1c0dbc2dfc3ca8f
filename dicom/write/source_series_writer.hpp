// Writes a scanner-side DICOM whole-slide series: VL Whole Slide Microscopy Image instances, RGB 8-bit,
// ORIGINAL\PRIMARY\VOLUME\NONE, one instance per pyramid level, sharing Study, Series, Frame of Reference
// and Pyramid UIDs, with an sRGB ICC profile in the Optical Path and the staining steps in the Specimen
// Description. It stands in for a scanner's output (synthetic slides), so it invents the Patient and Study
// data instead of copying them; with SourceSeriesSpec::derived_from it instead writes an RGB series computed
// from another series (a blended preview), which copies them from its source. Every UID except the ones a
// derivation names derives from SourceSeriesSpec::identity (uid_generator.hpp): the same spec written twice
// gives the same UIDs.
//
// Frames stream in, already encoded (encode_source_frame, on any thread), level by level in TILED_FULL
// order; levels may interleave. TILED_FULL: each level's file is written as its frames arrive. TILED_SPARSE:
// frames may be skipped; the header lists the frames present (Plane Position (Slide) per frame), so it can
// only be written once the level is complete: until then frames go to a spool file next to the instance and
// are copied behind the header at the end. Memory held per level: a few bytes per frame.
// Files are written as "<SOP Instance UID>.dcm.part" and renamed to "<SOP Instance UID>.dcm" when complete.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "dicom/write/derived_series_writer.hpp"
#include "dicom/write/frame_encoder.hpp"
#include "pipeline/image.hpp"

namespace scalestain {

struct SourceSeriesLevel {
    int columns = 0;
    int rows = 0;
    int downsample = 1;  // power of two; columns == ceil(base columns / downsample), rows likewise
    // The level's geometry when given (a derived series lined up with its source's levels); absent: the base
    // level's extent (columns x pixel_spacing_mm, rows likewise) over the level's pixels, with the spec's origin.
    std::optional<LevelGeometry> geometry = std::nullopt;
};

// An RGB series computed from the pixels of another series. Its instances copy the source's Patient,
// Clinical Trial, Study, Specimen and acquisition data (a source without a Specimen Description gets the
// invented one), join the source's study and Frame of Reference, have Image Type DERIVED\PRIMARY\VOLUME\NONE
// (RESAMPLED below the base level), list the source instances in Source Image Sequence and Referenced
// Series Sequence, and carry the source's lossy compression history before their own.
struct SourceSeriesDerivation {
    std::string representative_source_path;           // re-read for the copied modules
    std::vector<SourceInstanceRef> source_instances;  // at least one
    std::string study_instance_uid;                   // the study the series joins
    std::string frame_of_reference_uid;               // shared with the source
    // Derivation Description of each level (one per SourceSeriesSpec::levels entry): how its pixels were
    // computed from the source's.
    std::vector<std::string> derivation_descriptions;
    int series_number = 1;
    std::string pyramid_label;
    // Optical Path Identifier of the source's path whose pixels were used ("": the first). The series copies
    // that path (identification, illumination, ICC profile...), and the source's Slice Thickness and Imaged
    // Volume Depth; SourceSeriesSpec::section_thickness_um only stands in where the source states neither.
    std::string source_optical_path;
};

struct SourceSeriesSpec {
    std::string output_directory;  // must exist
    // Text naming everything that determines the pixels (size, seed, parameters, codec...): the UIDs are
    // derived from it. Must not be empty.
    std::string identity;
    std::vector<SourceSeriesLevel> levels;  // levels[0] is the base (downsample 1)
    int tile_columns = 256;
    int tile_rows = 256;
    double pixel_spacing_mm = 0.00025;  // of the base level, square pixels (0.25 um: 40x)
    double origin_x_mm = 0.0;           // Total Pixel Matrix Origin, slide coordinates
    double origin_y_mm = 0.0;
    FrameCodec codec = FrameCodec::JpegBaseline;  // Uncompressed, Jpeg2000Lossless, Htj2kLossless or JpegBaseline
    int jpeg_quality = 90;
    bool sparse = false;  // TILED_SPARSE: frames may be skipped
    std::string container_identifier = "SLIDE-1";
    std::string patient_id = "SYNTHETIC";
    std::string patient_name = "Synthetic^Slide";
    std::string series_description = "Synthetic slide";
    std::vector<std::string> stains{"Hematoxylin", "DAB"};  // recorded as one Staining step
    std::vector<std::uint8_t> icc_profile;                  // required: RGB WSI needs one
    double section_thickness_um = 4.0;                      // Imaged Volume Depth and Slice Thickness
    std::string software_version = "unknown";               // Software Versions
    std::string content_datetime;                           // "YYYYMMDDHHMMSS"; empty: now
    std::optional<SourceSeriesDerivation> derived_from;     // absent: a scanner-side (synthetic) series
};

struct SourceSeriesUids {
    std::string study_instance_uid;
    std::string series_instance_uid;
    std::string frame_of_reference_uid;
    std::string pyramid_uid;
    std::vector<std::string> instance_uids;  // per level
};

// The UIDs of `spec`. Pure; throws only std::bad_alloc.
SourceSeriesUids source_series_uids(const SourceSeriesSpec& spec);

// The geometry of spec.levels[level] (see SourceSeriesLevel::geometry). Pure; the index must be valid.
LevelGeometry source_level_geometry(const SourceSeriesSpec& spec, int level);

// Encodes one RGB tile (tile size, stride allowed) into the frame bytes of `codec`: raw interleaved RGB for
// Uncompressed, a JFIF 4:2:0 JPEG at `jpeg_quality` (Photometric Interpretation YBR_FULL_422) for
// JpegBaseline, a lossless J2K (Jpeg2000Lossless) or HTJ2K (Htj2kLossless) codestream with the reversible
// colour transform (YBR_RCT). Thread-safe. Throws Error(Unsupported) for another codec, Error(InvalidArgument) for
// a quality outside 1..100, Error(Internal) when the codec library fails.
void encode_source_frame(ConstRgbView tile, FrameCodec codec, int jpeg_quality, std::vector<std::uint8_t>& out);

struct SourceInstance {
    std::string path;
    std::string sop_instance_uid;
    int level = 0;
    int frames = 0;
};

// Not thread-safe: call from one thread.
class SourceSeriesWriter {
public:
    // Throws Error(InvalidArgument) for an invalid spec (no levels, sizes not matching the downsample,
    // tile size outside 1..65535, spacing not positive, empty identity or ICC profile, a codec other than
    // the three above, native pixel data of a level over 4 GiB, a derivation without source path, source
    // instances, study or Frame of Reference UID or one description per level), Error(NotFound) when the output
    // directory does not exist. A derivation's source is read when each level's header is written: Error(NotFound) or
    // Error(CorruptData) from add_frame when it is missing or not DICOM.
    explicit SourceSeriesWriter(SourceSeriesSpec spec);
    // Removes the ".part" and spool files of levels that were not completed.
    ~SourceSeriesWriter();
    SourceSeriesWriter(const SourceSeriesWriter&) = delete;
    SourceSeriesWriter& operator=(const SourceSeriesWriter&) = delete;

    const SourceSeriesUids& uids() const noexcept;

    // Appends the encoded frame of the next tile of `level` in TILED_FULL order. Throws
    // Error(InvalidArgument) for a level out of range or a tile beyond the level's last, Error(Io) or
    // Error(ResourceExhausted) when writing fails.
    void add_frame(int level, std::span<const std::uint8_t> frame);
    // Passes over the next tile of `level` without storing it (TILED_SPARSE only). A level must keep at
    // least one frame: skipping its last tile when none was stored throws, as does skipping in TILED_FULL
    // (Error(InvalidArgument)).
    void skip_frame(int level);

    int remaining_tiles(int level) const;
    int frames_stored(int level) const;

    // Checks every level is complete and returns the instances, level by level. Throws
    // Error(InvalidArgument) naming a level with missing tiles.
    std::vector<SourceInstance> finish();

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace scalestain
