// Pixel conversions behind FrameSource: raw DICOM samples (RGB, YBR_FULL, YBR_FULL_422; interleaved or
// colour-by-plane) and JPEG 2000 and HTJ2K frames to 8-bit RGB. All functions are thread-safe.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

#include "pipeline/image.hpp"

namespace scalestain {

// Bytes of one uncompressed 8-bit 3-sample frame of width x height: YBR_FULL_422 stores 2 bytes per
// pixel, the others 3.
std::size_t native_frame_bytes(std::string_view photometric, int width, int height) noexcept;

// Converts one uncompressed frame to RGB. `photometric` "YBR_FULL" / "YBR_FULL_422" are converted with
// the full-range (JFIF) equations, everything else is taken as RGB. `planar_configuration` 1 means the
// three planes follow each other (not allowed with YBR_FULL_422). Throws Error(CorruptData) when `bytes`
// is shorter than native_frame_bytes for `out`, or a 4:2:2 frame has an odd width.
void native_to_rgb(std::span<const std::uint8_t> bytes, std::string_view photometric, int planar_configuration,
                   RgbView out);

// Full-range YCbCr (JFIF, DICOM YBR_FULL) to RGB, rounded and clamped.
Rgb8 ycbcr_to_rgb(std::uint8_t y, std::uint8_t cb, std::uint8_t cr) noexcept;

// Decodes a JPEG 2000 codestream (J2K or JP2) to RGB. The codestream's multiple-component transform is
// undone by the decoder (YBR_ICT/YBR_RCT); a 3-component stream without one that the header labels
// YBR_FULL is converted from YCbCr. A stream smaller than `out` fills its top-left corner, the rest is
// left as is; a larger one is cropped. Throws what decode_j2k_rgb (pipeline/codecs/codec_j2k.hpp) throws:
// Error(CorruptData) for an undecodable stream, Error(Unsupported) for one with no usable component.
void decode_j2k_frame(std::span<const std::uint8_t> codestream, std::string_view photometric, RgbView out);

// decode_j2k_frame for the frames of the HTJ2K transfer syntaxes: HTJ2K codestreams are decoded by OpenJPH
// (codec_htj2k.hpp), and ISO 15444-1 ones, which those syntaxes allow too, by OpenJPEG. Throws as the
// decoder that decodes: Error(CorruptData) for an undecodable stream, Error(Unsupported) for a layout it
// does not handle.
void decode_htj2k_frame(std::span<const std::uint8_t> codestream, std::string_view photometric, RgbView out);
// The same, to gray (the frames of 1-sample images).
GrayImage decode_htj2k_gray_frame(std::span<const std::uint8_t> codestream);

// Copies the overlap of src (placed at out's top-left) into out; the rest of out is left as is.
void copy_overlap(ConstRgbView src, RgbView out);

// Sets every pixel of out to colour.
void fill_pixels(RgbView out, Rgb8 colour);

}  // namespace scalestain
