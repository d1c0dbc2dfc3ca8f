// PNG from and to memory (libpng). Decoding always yields 8-bit pixels: palettes are expanded, 16-bit
// samples scaled to 8 bits, alpha composited on white (slides are white where nothing is), and gray and
// colour converted to whatever the caller asked for.
//
// Every function here is thread-safe: each call owns its libpng state.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "pipeline/image.hpp"

namespace scalestain {

// zlib level 2: on importance tiles, level 6 costs three times the time for output under a tenth smaller.
inline constexpr int kPngDefaultCompressionLevel = 2;

// Decodes a PNG to 8-bit gray; colour images are converted with libpng's luminance weights
// (0.2126 R + 0.7152 G + 0.0722 B). Throws Error(CorruptData) for bytes that are not a complete PNG and
// Error(ResourceExhausted) for images too large to hold.
GrayImage decode_png_gray(std::span<const std::uint8_t> bytes);

// Decodes a PNG to 8-bit RGB; gray images are replicated to the three channels. Throws like
// decode_png_gray.
RgbImage decode_png_rgb(std::span<const std::uint8_t> bytes);

// Encodes an 8-bit gray or RGB PNG (non-interlaced). `compression_level` is zlib's 0 (store) to 9 (smallest);
// anything else throws Error(InvalidArgument), as does an empty image.
std::vector<std::uint8_t> encode_png(ConstGrayView image, int compression_level = kPngDefaultCompressionLevel);
std::vector<std::uint8_t> encode_png(ConstRgbView image, int compression_level = kPngDefaultCompressionLevel);

}  // namespace scalestain
