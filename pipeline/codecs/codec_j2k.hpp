// JPEG 2000 from and to memory (OpenJPEG): decoding of raw J2K codestreams (what DICOM frames hold) and of
// JP2 files, to 8-bit gray or RGB; encoding of 8-bit gray and RGB as J2K codestreams.
//
// Every function here is thread-safe: each call creates its own OpenJPEG codec (OpenJPEG cannot reuse one, and
// takes ownership of the image it encodes), and the cache of constant codestreams below is mutex-protected.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "pipeline/image.hpp"

namespace scalestain {

enum class J2kContainer { None, Codestream, Jp2 };

// Which JPEG 2000 form the bytes start with (JP2 signature box, or SOC + SIZ markers). Never throws.
J2kContainer detect_j2k_container(std::span<const std::uint8_t> bytes) noexcept;

// Decode to RGB (one- or two-component images are replicated; a fourth component is ignored) or to gray (the
// first component of gray images; 0.299 R + 0.587 G + 0.114 B of colour ones). Subsampled components are
// upsampled by replication, precisions other than 8 bits scaled to 0..255, signed samples offset, and sYCC
// JP2 images converted to RGB. Throw Error(CorruptData) for bytes that do not decode completely (truncated
// codestreams included) and Error(Unsupported) for images with no usable component.
RgbImage decode_j2k_rgb(std::span<const std::uint8_t> bytes);
GrayImage decode_j2k_gray(std::span<const std::uint8_t> bytes);

// J2kEncodeOptions::resolutions value: chosen from the image size (see encode_j2k).
inline constexpr int kJ2kAutoResolutions = 0;

struct J2kEncodeOptions {
    // Lossless: reversible 5/3 wavelet (and reversible colour transform for RGB); the decoded pixels equal the
    // input. Lossy: irreversible 9/7 wavelet and colour transform, rate-controlled to compression_ratio.
    bool lossless = true;
    double compression_ratio = 20.0;  // uncompressed size / coded size, lossy only; must be > 1
    // Wavelet levels + 1, reduced for images too small for it; 1..32, or kJ2kAutoResolutions.
    int resolutions = kJ2kAutoResolutions;
    // Selective arithmetic coding bypass (the BYPASS / "lazy" code-block style, ISO 15444-1 D.6): the low
    // bit-planes' significance and refinement passes are stored raw. About a quarter faster on dense tiles
    // for 1 % more bytes, but half as large again on sparse ones (tests/bench/bench_codec_rle), so the frame
    // encoder turns it on per tile (dicom/write/frame_encoder.cpp). Every Part 1 decoder reads it.
    bool bypass = false;
    // Component precision declared in the codestream, 8..16, gray images only: the 8-bit samples are coded
    // as values of that many bits (16 for the 16-bit words of a Parametric Map, whose Bits Stored must
    // equal the codestream's precision). The high bit-planes are all zero and cost almost nothing.
    int precision = 8;
};

// Encodes a J2K codestream (ISO 15444-1 part 1, no extensions) with one quality layer, one tile, 64x64
// code-blocks, no code-block mode switches, no SOP/EPH/TLM/PLT and no COM marker. Throws
// Error(InvalidArgument) for an empty image or bad options, Error(Internal) if OpenJPEG fails.
//
// Tuned for the frames the pyramids write: 8-bit gray importance-map tiles of 256x256 (smaller at the right
// and bottom edges), mostly 0 with some dense stained regions. Measured with tests/bench/bench_codecs
// (BM_J2kLosslessEncodeMap, -O3, one core of a loaded, shared 2-core machine, OpenJPEG 2.5.0), against the
// former encoder (6 resolutions, no cache, COM marker):
// - Constant gray tiles, lossless (all-zero is most tiles of a sparse map): detected with memcmp and coded
//   once per (width, height, value, resolutions option) into a bounded, mutex-protected cache; later calls
//   copy the codestream. All-zero 256x256: ~210 us -> ~0.9 us per tile (~300 Mpixel/s -> ~70 Gpixel/s).
// - Automatic resolutions (the default), lossless: 4, i.e. 3 wavelet levels. 3 to 6 coded within noise of
//   each other in speed (OpenJPEG's T1 coding dominates: sparse ~60, dense ~13 Mpixel/s either way), and
//   fewer levels give fewer bytes; 1-2 are slower (the DC-shifted background, -128, is then coded at full
//   size). Lossy keeps 6.
// - No COM marker (OpenJPEG always writes one; it is dropped from the main header): 39 bytes less per frame.
//   Sizes, before -> after: sparse 2108 -> 1992 B, dense 25991 -> 25879 B, all-zero 148 -> 104 B, sparse
//   255x130 edge 1049 -> 946 B.
// - BYPASS mode only when asked (J2kEncodeOptions::bypass: faster on dense tiles, larger on sparse and
//   all-zero ones). Kept off: OpenJPEG's threads (tiles are already encoded in parallel), 32x32 code-blocks (larger, no
//   faster). OpenJPEG cannot reuse a codec or an image between calls (opj_start_compress takes the image's samples), so
//   the per-call setup that remains is its own; the samples are not cleared before being written.
std::vector<std::uint8_t> encode_j2k(ConstGrayView image, const J2kEncodeOptions& options = {});
std::vector<std::uint8_t> encode_j2k(ConstRgbView image, const J2kEncodeOptions& options = {});

}  // namespace scalestain
