// Baseline/progressive JPEG from and to memory (libjpeg-turbo's TurboJPEG API), 8-bit gray and RGB.
//
// Thread safety: a JpegDecoder or JpegEncoder holds one TurboJPEG handle and must be used by one thread at
// a time (keep one per worker); a moved-from one may only be assigned or destroyed. The free functions are
// thread-safe: each thread gets its own handles.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "pipeline/image.hpp"

namespace scalestain {

// How the components of a codestream are coded, as libjpeg reads it from the markers.
enum class JpegColourSpace { Gray, YCbCr, Rgb, Cmyk, Ycck };

// Chroma subsampling of a codestream; Other for factors TurboJPEG has no name for.
enum class JpegSubsampling { Gray, S444, S422, S420, S440, S411, Other };

struct JpegHeader {
    int width = 0;
    int height = 0;
    int components = 0;  // 1, 3 or 4
    JpegColourSpace colour_space = JpegColourSpace::YCbCr;
    JpegSubsampling subsampling = JpegSubsampling::Other;
};

// What a 3-component codestream holds. FromMarkers follows libjpeg: a JFIF marker means YCbCr, an Adobe
// marker's transform flag decides, else component ids 'R','G','B' mean RGB and anything else YCbCr. The
// other two ignore the markers, for streams whose producer left them out or contradicts its container
// (DICOM's Photometric Interpretation).
enum class JpegComponents { FromMarkers, Rgb, YCbCr };

struct JpegDecodeOptions {
    JpegComponents components = JpegComponents::FromMarkers;
    // libjpeg recovers from some damage (a stream cut short, stray bytes between segments) with a warning
    // and grey or garbled blocks; by default such a stream is refused, true accepts what was recovered.
    bool accept_recoverable_damage = false;
};

enum class JpegChroma { S444, S420 };

struct JpegEncodeOptions {
    int quality = 90;                      // 1..100
    JpegChroma chroma = JpegChroma::S420;  // ignored for gray images
};

class JpegDecoder {
public:
    // Throws Error(ResourceExhausted) when TurboJPEG cannot allocate its state.
    JpegDecoder();
    ~JpegDecoder();
    JpegDecoder(JpegDecoder&&) noexcept;
    JpegDecoder& operator=(JpegDecoder&&) noexcept;
    JpegDecoder(const JpegDecoder&) = delete;
    JpegDecoder& operator=(const JpegDecoder&) = delete;

    // Reads the frame header without decoding. Throws Error(CorruptData) when there is none (or the stream
    // ends before its first scan) and Error(Unsupported) for lossless, 12-bit and 2-component streams.
    JpegHeader read_header(std::span<const std::uint8_t> jpeg);

    // Decode to RGB (gray streams are replicated) or to gray (colour streams give their luma, or for RGB-coded
    // streams the luminance). Throw Error(CorruptData) for undecodable bytes and Error(Unsupported) for
    // CMYK/YCCK streams.
    RgbImage decode_rgb(std::span<const std::uint8_t> jpeg, const JpegDecodeOptions& options = {});
    GrayImage decode_gray(std::span<const std::uint8_t> jpeg, const JpegDecodeOptions& options = {});

    // Decode into caller-owned pixels (any stride), allocating nothing once warmed up. `destination` must have
    // exactly the stream's size, else Error(InvalidArgument); throws otherwise like decode_rgb/decode_gray.
    // On a throw the destination's content is unspecified.
    void decode_into(std::span<const std::uint8_t> jpeg, RgbView destination, const JpegDecodeOptions& options = {});
    void decode_into(std::span<const std::uint8_t> jpeg, GrayView destination, const JpegDecodeOptions& options = {});

private:
    struct State;
    std::unique_ptr<State> state_;
};

class JpegEncoder {
public:
    // Throws Error(ResourceExhausted) when TurboJPEG cannot allocate its state.
    JpegEncoder();
    ~JpegEncoder();
    JpegEncoder(JpegEncoder&&) noexcept;
    JpegEncoder& operator=(JpegEncoder&&) noexcept;
    JpegEncoder(const JpegEncoder&) = delete;
    JpegEncoder& operator=(const JpegEncoder&) = delete;

    // Encodes a YCbCr (JFIF) or grayscale baseline JPEG. Throws Error(InvalidArgument) for an empty image, a
    // side above 65500 or a quality outside 1..100.
    std::vector<std::uint8_t> encode(ConstRgbView image, const JpegEncodeOptions& options = {});
    std::vector<std::uint8_t> encode(ConstGrayView image, const JpegEncodeOptions& options = {});

private:
    struct State;
    std::unique_ptr<State> state_;
};

// Thread-safe conveniences over a per-thread JpegDecoder / JpegEncoder; same results and errors.
JpegHeader read_jpeg_header(std::span<const std::uint8_t> jpeg);
RgbImage decode_jpeg_rgb(std::span<const std::uint8_t> jpeg, const JpegDecodeOptions& options = {});
GrayImage decode_jpeg_gray(std::span<const std::uint8_t> jpeg, const JpegDecodeOptions& options = {});
std::vector<std::uint8_t> encode_jpeg(ConstRgbView image, const JpegEncodeOptions& options = {});
std::vector<std::uint8_t> encode_jpeg(ConstGrayView image, const JpegEncodeOptions& options = {});

}  // namespace scalestain
