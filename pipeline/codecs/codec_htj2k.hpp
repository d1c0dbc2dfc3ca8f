// High-Throughput JPEG 2000 (HTJ2K, ISO 15444-15) from and to memory, with OpenJPH: raw codestreams (what
// DICOM frames hold; no JPH file box) of 8-bit gray or RGB images.
//
// Every function is thread-safe: each call has its own OpenJPH codestream. OpenJPH reports errors through one
// process-wide handler, which this file installs once (it throws, and prints nothing).
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "pipeline/image.hpp"

namespace scalestain {

// Whether `bytes` start like a codestream (SOC, then SIZ) that declares HTJ2K capabilities (a CAP marker
// with the Part 15 bit) in its main header. Never throws.
bool is_htj2k_codestream(std::span<const std::uint8_t> bytes) noexcept;

// Decode an HTJ2K codestream to RGB (one- or two-component images are replicated, components past the third
// ignored) or to gray (the first component of gray images, 0.299 R + 0.587 G + 0.114 B of colour ones).
// Precisions other than 8 bits are scaled to 0..255, signed samples offset; subsampled components are
// refused. Throws Error(CorruptData) for bytes that are no codestream or do not decode (truncated ones
// included), Error(Unsupported) for subsampled components, Error(ResourceExhausted) for images past the
// decode limit (2^28 pixels).
RgbImage decode_htj2k_rgb(std::span<const std::uint8_t> bytes);
GrayImage decode_htj2k_gray(std::span<const std::uint8_t> bytes);

struct Htj2kEncodeOptions {
    // Component precision declared in the codestream, 8..16, gray images only: the 8-bit samples are coded as
    // values of that many bits (16 for a Parametric Map's 16-bit words, see J2kEncodeOptions::precision).
    int precision = 8;
};

// Encodes a lossless HTJ2K codestream: reversible 5/3 wavelet (and reversible colour transform for RGB),
// one tile (the frame is the tile), one quality layer, RPCL progression, 64x64 code-blocks, 5 wavelet levels
// (fewer for images too small for them). OpenJPH 0.9 writes no TLM marker, so the codestreams suit the
// HTJ2K Lossless transfer syntax (1.2.840.10008.1.2.4.201), not HTJ2K Lossless RPCL (.202, which requires
// TLM). Throws Error(InvalidArgument) for an empty image or a bad precision, Error(Internal) if OpenJPH fails.
std::vector<std::uint8_t> encode_htj2k(ConstGrayView image, const Htj2kEncodeOptions& options = {});
std::vector<std::uint8_t> encode_htj2k(ConstRgbView image);

}  // namespace scalestain
