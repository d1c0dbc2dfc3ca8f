// What a conversion computes, apart from where and how fast it runs: the stain and channel, the importance
// mapping, the codec of the derived frames, the start level kept or left out, the instance size limit.
// Each default is written here (or, where dicom/write needs it too, as a named constant there) and nowhere
// else: `scalestain convert` fills one from its options, the daemon's [processing] table holds one as its
// defaults, a processing rule overrides fields of a copy, and convert_series reads it.
#pragma once

#include <cstdint>
#include <string>

#include "dicom/write/derived_series_writer.hpp"
#include "dicom/write/frame_encoder.hpp"
#include "pipeline/deconvolver.hpp"
#include "pipeline/importance_gate.hpp"

namespace scalestain {

struct ConversionParams {
    std::string stain = "H-DAB";  // preset name or custom vectors (stain_matrix_from_spec)
    std::string channel = "dab";
    // od_background, od_full: concentrations mapped to 0 and 255 without a gate; with the median gate
    // (the default), od_background is the OD that keeps a pixel whatever its neighbours, and the map runs
    // linearly from the gate's floor.
    ImportanceRange range{};
    ImportanceGate gate{};
    // Estimate the stain vectors from the slide (Macenko; pipeline/stain_estimation.hpp), falling back to
    // the preset's with a note; and the median gate's floor from the slide's counterstained pixels instead of
    // gate.od_floor. Both off by default; a sample of a low level is read before the conversion.
    bool estimate_vectors = false;
    bool estimate_floor = false;
    FrameCodec codec = kDefaultFrameCodec;   // of the derived frames (frame_encoder.hpp)
    int jpeg_quality = kDefaultJpegQuality;  // 1..100, for FrameCodec::JpegBaseline only
    // Leave each pyramid's start level out of its derived series (the paper's storage saving, on by
    // default: the start level holds three quarters of a pyramid's pixels, and a viewer never blends it,
    // since the blending fades to nothing there; its map is one deconvolution of the source's own tiles
    // away). The series then starts at the first max-subsampled level.
    bool omit_start_level = true;
    std::uint64_t max_instance_bytes = kDefaultMaxInstanceBytes;  // a larger level becomes a concatenation
    // Give the derived optical path a Palette Color Lookup Table from black to the stain's colour (with the
    // sRGB ICC profile the palette requires), for viewers that colour a monochrome path by it. Off by
    // default: Orthanc's DICOMweb (1.7) turns binary values inside sequences into BulkDataURIs, and
    // dicom-microscopy-viewer 0.48 then refuses the whole series ("Red Palette Color Lookup Data must be
    // provided"), so a default series must not carry one. scalestaind's own DICOMweb sends it inline.
    bool palette = false;
    // Also carry each sensitivity as a Parametric Map in the source's Frame of Reference (DerivedCarrier::
    // ParametricMap), for viewers that overlay it on the source with an opacity (dicom-microscopy-viewer,
    // Slim). Off by default: a second copy of every map, in 16-bit words.
    bool parametric_map = false;

    bool operator==(const ConversionParams&) const = default;
};

}  // namespace scalestain
