// The Scale Stain parameters a derived instance carries, so that a viewer or `scalestain info` can tell
// how its pixels were computed. They are stored in a private block (documented in dicom/PRIVATE_TAGS.md):
//
//   (0099,0010) LO  private creator "SCALESTAIN 1.0" (the block xx may be any free 0x10..0xFF when read)
//   (0099,xx01) LO  stain preset name ("H-DAB", or "custom" for vectors given on the command line)
//   (0099,xx02) LO  channel names, VM 3, in stain-matrix row order
//   (0099,xx03) FD  OD vectors, VM 9, row-major: channel 0 (R,G,B), channel 1 (R,G,B), channel 2 (R,G,B)
//   (0099,xx04) US  target channel, 0-based index into the channel names
//   (0099,xx05) FD  OD mapped to pixel value 0 (background; with the median gate, its floor)
//   (0099,xx06) FD  OD mapped to pixel value 255 (full); values in between map linearly, clamped
//   (0099,xx07) US  start level: index of the source pyramid level the map was computed at (0 = base)
//   (0099,xx08) FD  start level pixel spacing, mm, VM 2: row spacing then column spacing
//   (0099,xx09) FD  nominal magnification of the start level (absent when unknown)
//   (0099,xx0A) LO  software version that computed the map
//   (0099,xx0B) LO  sensitivity label ("10x")
//   (0099,xx0C) LO  spatial gate of the start level's map: "median" (absent: "none", no gate)
//   (0099,xx0D) US  gate neighbourhood side, pixels (median only)
//   (0099,xx0E) FD  OD at or above which a pixel is kept whatever its neighbourhood (median only)
//   (0099,xx0F) LO  where the OD vectors came from: "preset" or "estimated" (from the slide); absent when
//                   no estimate was asked for
//   (0099,xx10) FD  angles in degrees of the two given stains' vectors to the preset's, VM 2 (with xx0F)
//   (0099,xx11) LO  where the gate's floor (xx05) came from: "fixed" or "estimated" (with xx0F)
//
// The stain is also recorded where the standard has room for it: a Staining step in the Specimen
// Preparation Sequence, with the stains that CID 8112 codes and the others as text.
#pragma once

#include <array>
#include <optional>
#include <string>

#include "pipeline/importance_gate.hpp"
#include "pipeline/stain_matrix.hpp"

namespace scalestain {

inline constexpr const char* kStainPrivateCreator = "SCALESTAIN 1.0";
inline constexpr unsigned kStainPrivateGroup = 0x0099;

struct StainMetadata {
    std::string preset;                        // preset name, or "custom"
    std::array<std::string, 3> channel_names;  // stain-matrix row order
    Mat3 od_vectors{};                         // rows: channels; columns: R, G, B
    int target_channel = 0;                    // index into channel_names
    double od_background = 0.0;                // OD mapped to 0
    double od_full = 1.0;                      // OD mapped to 255
    int start_level = 0;                       // source level index (0 = base)
    double start_pixel_spacing_row_mm = 0.0;
    double start_pixel_spacing_column_mm = 0.0;
    std::optional<double> nominal_magnification;
    std::string software_version;
    std::string sensitivity_label;  // "10x"
    // The spatial gate (pipeline/importance_gate.hpp): with Median, a pixel is kept when the median of its
    // gate_size^2 neighbourhood reaches od_background, or its own OD reaches od_strong.
    GateKind gate_kind = GateKind::None;
    int gate_size = 0;
    double od_strong = 0.0;
    // Where the vectors and the floor came from (pipeline/stain_estimation.hpp): "preset" / "estimated" and
    // "fixed" / "estimated"; both empty when the conversion asked for no estimate (then not written).
    std::string vector_source;
    std::array<double, 2> angles_to_preset{};
    std::string floor_source;

    friend bool operator==(const StainMetadata&, const StainMetadata&) = default;
};

// Checks that the metadata can be written: names and labels non-empty and free of '\\', target channel in
// [0, 3), all numbers finite, od_full > od_background, spacings > 0, start level >= 0; with a median gate, an
// odd gate size in 3..9 and od_background < od_strong < od_full.
// Throws Error(InvalidArgument) naming the offending field. Thread-safe.
void validate_stain_metadata(const StainMetadata& metadata);

// The Scale Stain metadata of the DICOM file at `path` (any transfer syntax; pixel data is not loaded).
// Throws Error(NotFound) when the file does not exist or carries no "SCALESTAIN 1.0" block,
// Error(CorruptData) when the file is not DICOM or the block is incomplete or malformed, Error(Io) when it
// cannot be read. Thread-safe (each call reads its own copy).
StainMetadata read_stain_metadata(const std::string& path);

}  // namespace scalestain
