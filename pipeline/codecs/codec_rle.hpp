// DICOM RLE Lossless (transfer syntax 1.2.840.10008.1.2.5, PS3.5 Annex G) of one frame, from and to memory:
// 8-bit gray (one segment) and 8-bit RGB (three segments: the R, G and B planes, in that order).
//
// A frame is a 64-byte header (number of segments, then 15 little-endian 32-bit segment offsets from the
// start of the frame, unused ones 0) followed by the segments. Each segment is PackBits over one byte plane:
// a replicate run of 2..128 equal bytes is the count byte 1 - count (-1..-127) and the byte, a literal run of
// 1..128 bytes is the count byte count - 1 (0..127) and the bytes. As G.3.1 requires, every row is encoded
// separately (no run crosses a row boundary) and repeats of three or more bytes are replicate runs; a
// two-byte repeat joins a literal run it follows, else it is a replicate run. Segments are padded to even
// length with a zero byte.
//
// Importance maps of sparse stains are mostly 0, which this codes as two bytes per 128 pixels: encoding is
// a few memory passes (8 bytes compared at a time), decoding is memset and memcpy.
//
// Every function here is thread-safe: none keeps state between calls.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "pipeline/image.hpp"

namespace scalestain {

// Upper bound of the encoded size of a width x height frame with `samples` (1 or 3) samples per pixel: the
// header, plus per segment every row as literal runs (one count byte per 128 bytes) and one padding byte.
// Never throws.
std::size_t rle_max_encoded_bytes(int width, int height, int samples) noexcept;

// Encode `frame` (1..65535 pixels a side, any stride) and replace `out` with the bytes of one frame, of even
// length. Reusing `out` across calls keeps its allocation. Throw Error(InvalidArgument) for a size outside
// 1..65535.
void encode_rle(ConstGrayView frame, std::vector<std::uint8_t>& out);
void encode_rle(ConstRgbView frame, std::vector<std::uint8_t>& out);

// Decode one frame of width x height pixels (what Columns and Rows say). Throw Error(InvalidArgument) for a
// size outside 1..65535, and Error(CorruptData) with a message starting "RLE: " for a header that is not one
// of exactly 1 (gray) or 3 (RGB) segments with increasing offsets inside the frame, for a segment that ends
// before its plane is complete or runs past it, and for more than one padding byte after a plane.
GrayImage decode_rle_gray(std::span<const std::uint8_t> frame, int width, int height);
RgbImage decode_rle_rgb(std::span<const std::uint8_t> frame, int width, int height);

}  // namespace scalestain
