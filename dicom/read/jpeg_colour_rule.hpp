// Decides what the three components of a baseline JPEG frame of a slide hold, trusting the codestream over
// the DICOM header where they disagree: scanners and converters label RGB-coded JPEG as YBR_FULL_422 and
// YCbCr-coded JPEG as RGB.
#pragma once

#include <cstdint>
#include <span>
#include <string_view>

#include "pipeline/codecs/codec_jpeg.hpp"

namespace scalestain {

// In order of precedence:
//   1. an Adobe APP14 marker: its transform flag (0 = RGB, otherwise YCbCr);
//   2. a JFIF APP0 marker: YCbCr (JFIF allows nothing else);
//   3. component ids 'R','G','B': RGB;
//   4. subsampled chroma (sampling factors differ between components): YCbCr, as nobody subsamples RGB;
//   5. no evidence in the stream: the header's word, RGB when `photometric` is "RGB", YCbCr otherwise.
// Returns JpegComponents::Rgb or ::YCbCr (never FromMarkers). Bytes that are not a JPEG stream, or end
// before the frame header, fall through to rule 5: the decoder reports the damage. Thread-safe.
JpegComponents jpeg_components_of(std::span<const std::uint8_t> jpeg, std::string_view photometric) noexcept;

}  // namespace scalestain
