#include "pipeline/codecs/codec_jpeg.hpp"

#include <turbojpeg.h>

#include <algorithm>
#include <iterator>
#include <string>
#include <string_view>

#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

constexpr int kMaxJpegSide = 65500;  // the format's limit, as libjpeg enforces it

class TjHandle {
public:
    explicit TjHandle(bool decompress) : decompress_(decompress) { handle_ = create(); }
    ~TjHandle() { tjDestroy(handle_); }
    TjHandle(const TjHandle&) = delete;
    TjHandle& operator=(const TjHandle&) = delete;

    tjhandle get() const { return handle_; }

    // TurboJPEG 2.1 leaves a header read that failed half done inside the handle, so that the next stream
    // would be read from the middle of the broken one: a handle is replaced after every failure.
    [[noreturn]] void fail(const char* what, ErrorCode code) {
        const std::string message = std::string("JPEG: ") + what + ": " + tjGetErrorStr2(handle_);
        tjhandle fresh = create();
        tjDestroy(handle_);
        handle_ = fresh;
        throw Error(code, message);
    }

private:
    tjhandle create() const {
        tjhandle handle = decompress_ ? tjInitDecompress() : tjInitCompress();
        if (handle == nullptr) {
            throw Error(ErrorCode::ResourceExhausted,
                        std::string("JPEG: cannot create a TurboJPEG handle: ") + tjGetErrorStr2(nullptr));
        }
        return handle;
    }

    bool decompress_;
    tjhandle handle_ = nullptr;
};

JpegColourSpace colour_space_from_tj(int colour_space) {
    switch (colour_space) {
        case TJCS_GRAY:
            return JpegColourSpace::Gray;
        case TJCS_RGB:
            return JpegColourSpace::Rgb;
        case TJCS_CMYK:
            return JpegColourSpace::Cmyk;
        case TJCS_YCCK:
            return JpegColourSpace::Ycck;
        default:
            return JpegColourSpace::YCbCr;
    }
}

JpegSubsampling subsampling_from_tj(int subsampling) {
    switch (subsampling) {
        case TJSAMP_GRAY:
            return JpegSubsampling::Gray;
        case TJSAMP_444:
            return JpegSubsampling::S444;
        case TJSAMP_422:
            return JpegSubsampling::S422;
        case TJSAMP_420:
            return JpegSubsampling::S420;
        case TJSAMP_440:
            return JpegSubsampling::S440;
        case TJSAMP_411:
            return JpegSubsampling::S411;
        default:
            return JpegSubsampling::Other;
    }
}

int components_of(JpegColourSpace colour_space) {
    switch (colour_space) {
        case JpegColourSpace::Gray:
            return 1;
        case JpegColourSpace::Cmyk:
        case JpegColourSpace::Ycck:
            return 4;
        default:
            return 3;
    }
}

struct SegmentWalk {
    std::size_t stop = 0;  // offset of the first byte not walked: the SOS marker when reached_scan
    bool reached_scan = false;
    bool has_frame = false;  // a start-of-frame segment (SOF0..SOF15) was seen
    int frame_width = 0;
    int frame_height = 0;
    int frame_components = 0;
    int frame_precision = 0;      // bits per sample
    bool frame_lossless = false;  // SOF3, 7, 11, 15: the lossless process
};

bool is_start_of_frame(std::uint8_t marker) {
    return marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC;
}

// Walks the marker segments from after SOI to the first scan, calling visit(marker, segment) for each whole
// segment (marker bytes included). Stops early, with reached_scan false, at anything that is not a segment.
template <typename Visit>
SegmentWalk walk_segments(std::span<const std::uint8_t> jpeg, Visit&& visit) {
    SegmentWalk walk;
    std::size_t pos = 2;
    while (pos + 4 <= jpeg.size() && jpeg[pos] == 0xFF) {
        const std::uint8_t marker = jpeg[pos + 1];
        if (marker == 0xFF) {  // a fill byte before a marker
            ++pos;
            continue;
        }
        if (marker == 0xDA) {
            walk.reached_scan = true;
            break;
        }
        const bool has_length =
            marker >= 0xC0 && marker != 0xD8 && marker != 0xD9 && !(marker >= 0xD0 && marker <= 0xD7);
        if (!has_length) break;
        const std::size_t length = (std::size_t(jpeg[pos + 2]) << 8) | jpeg[pos + 3];
        if (length < 2 || pos + 2 + length > jpeg.size()) break;
        const auto segment = jpeg.subspan(pos, 2 + length);
        if (is_start_of_frame(marker) && length >= 8) {
            walk.has_frame = true;
            walk.frame_height = (int(segment[5]) << 8) | segment[6];
            walk.frame_width = (int(segment[7]) << 8) | segment[8];
            walk.frame_components = segment[9];
            walk.frame_precision = segment[4];
            walk.frame_lossless = (marker & 0x03) == 0x03;
        }
        visit(marker, segment);
        pos += 2 + length;
    }
    walk.stop = pos;
    return walk;
}

bool payload_starts_with(std::span<const std::uint8_t> segment, std::string_view id) {
    return segment.size() >= 4 + id.size() && std::equal(id.begin(), id.end(), segment.begin() + 4);
}

// TurboJPEG exposes no way to override libjpeg's reading of the colour markers, so the override is applied
// to the stream: its JFIF (APP0) and Adobe (APP14) segments are dropped and one Adobe segment is put first,
// whose transform flag (0: RGB, 1: YCbCr) libjpeg then obeys. The scan and everything after are copied
// unchanged.
void rewrite_colour_markers(std::span<const std::uint8_t> jpeg, bool rgb, std::vector<std::uint8_t>& out) {
    const std::uint8_t adobe[] = {0xFF,
                                  0xD8,  // SOI
                                  0xFF,
                                  0xEE,
                                  0x00,
                                  0x0E,
                                  'A',
                                  'd',
                                  'o',
                                  'b',
                                  'e',  // APP14, length 14
                                  0x00,
                                  0x64,
                                  0x00,
                                  0x00,
                                  0x00,
                                  0x00,                        // version 100, flags
                                  std::uint8_t(rgb ? 0 : 1)};  // transform
    out.assign(std::begin(adobe), std::end(adobe));
    out.reserve(jpeg.size() + sizeof adobe);
    const SegmentWalk walk = walk_segments(jpeg, [&](std::uint8_t marker, std::span<const std::uint8_t> segment) {
        const bool colour_marker = (marker == 0xE0 && payload_starts_with(segment, std::string_view("JFIF\0", 5))) ||
                                   (marker == 0xEE && payload_starts_with(segment, "Adobe"));
        if (!colour_marker) out.insert(out.end(), segment.begin(), segment.end());
    });
    out.insert(out.end(), jpeg.begin() + std::ptrdiff_t(walk.stop), jpeg.end());
}

template <typename T>
void check_encodable(ImageView<const T> image, const JpegEncodeOptions& options) {
    if (image.empty() || image.width() > kMaxJpegSide || image.height() > kMaxJpegSide) {
        throw Error(ErrorCode::InvalidArgument, "JPEG: cannot encode an image of " + std::to_string(image.width()) +
                                                    "x" + std::to_string(image.height()) + " pixels");
    }
    if (options.quality < 1 || options.quality > 100) {
        throw Error(ErrorCode::InvalidArgument,
                    "JPEG: quality " + std::to_string(options.quality) + " is outside 1..100");
    }
}

}  // namespace

// ---------------------------------------------------------------------------------------------------------

struct JpegDecoder::State {
    TjHandle handle{true};
    std::vector<std::uint8_t> rewritten;  // kept between calls so that overrides do not allocate per tile

    void decode(std::span<const std::uint8_t> jpeg, std::uint8_t* pixels, int width, int height,
                std::size_t pitch_bytes, int pixel_format, const JpegDecodeOptions& options, const JpegHeader& header) {
        std::span<const std::uint8_t> source = jpeg;
        if (header.components == 3 && options.components != JpegComponents::FromMarkers) {
            rewrite_colour_markers(jpeg, options.components == JpegComponents::Rgb, rewritten);
            source = rewritten;
        }
        const int flags = options.accept_recoverable_damage ? 0 : TJFLAG_STOPONWARNING;
        if (tjDecompress2(handle.get(), source.data(), static_cast<unsigned long>(source.size()), pixels, width,
                          int(pitch_bytes), height, pixel_format, flags) != 0) {
            if (options.accept_recoverable_damage && tjGetErrorCode(handle.get()) == TJERR_WARNING) return;
            handle.fail("cannot decode", ErrorCode::CorruptData);
        }
    }
};

JpegDecoder::JpegDecoder() : state_(std::make_unique<State>()) {}
JpegDecoder::~JpegDecoder() = default;
JpegDecoder::JpegDecoder(JpegDecoder&&) noexcept = default;
JpegDecoder& JpegDecoder::operator=(JpegDecoder&&) noexcept = default;

JpegHeader JpegDecoder::read_header(std::span<const std::uint8_t> jpeg) {
    if (jpeg.size() < 2 || jpeg[0] != 0xFF || jpeg[1] != 0xD8) {
        throw Error(ErrorCode::CorruptData, "JPEG: missing start-of-image marker");
    }
    // TurboJPEG 2.1 reports success, with zero or stale sizes, for a stream that ends inside its headers;
    // the frame header and the start of the scan are therefore checked here first.
    const SegmentWalk walk = walk_segments(jpeg, [](std::uint8_t, std::span<const std::uint8_t>) {});
    if (!walk.has_frame || !walk.reached_scan) {
        throw Error(ErrorCode::CorruptData, walk.has_frame ? "JPEG: stream ends before its first scan"
                                                           : "JPEG: no frame header before the scan");
    }
    if (walk.frame_lossless) throw Error(ErrorCode::Unsupported, "JPEG: lossless JPEG is not supported");
    if (walk.frame_precision != 8) {
        throw Error(ErrorCode::Unsupported,
                    "JPEG: " + std::to_string(walk.frame_precision) + "-bit samples are not supported");
    }
    int width = 0, height = 0, subsampling = 0, colour_space = 0;
    if (tjDecompressHeader3(state_->handle.get(), jpeg.data(), static_cast<unsigned long>(jpeg.size()), &width, &height,
                            &subsampling, &colour_space) != 0) {
        state_->handle.fail("cannot read the header", ErrorCode::CorruptData);
    }
    if (width != walk.frame_width || height != walk.frame_height || width < 1 || height < 1) {
        throw Error(ErrorCode::CorruptData, "JPEG: frame header of " + std::to_string(walk.frame_width) + "x" +
                                                std::to_string(walk.frame_height) + " pixels cannot be read");
    }
    JpegHeader header;
    header.width = width;
    header.height = height;
    header.colour_space = colour_space_from_tj(colour_space);
    header.components = walk.frame_components;
    header.subsampling = subsampling_from_tj(subsampling);
    if (header.components != components_of(header.colour_space)) {
        throw Error(ErrorCode::Unsupported,
                    "JPEG: " + std::to_string(header.components) + "-component codestreams are not supported");
    }
    return header;
}

namespace {

template <typename Pixel>
constexpr int tj_pixel_format() {
    return sizeof(Pixel) == 3 ? TJPF_RGB : TJPF_GRAY;
}

template <typename Pixel>
JpegHeader checked_header(JpegDecoder& decoder, std::span<const std::uint8_t> jpeg, ImageView<Pixel>* destination) {
    JpegHeader header = decoder.read_header(jpeg);
    if (header.components == 4) {
        throw Error(ErrorCode::Unsupported, "JPEG: CMYK and YCCK codestreams are not supported");
    }
    if (destination != nullptr && (destination->width() != header.width || destination->height() != header.height)) {
        throw Error(ErrorCode::InvalidArgument, "JPEG: destination of " + std::to_string(destination->width()) + "x" +
                                                    std::to_string(destination->height()) +
                                                    " does not match the codestream's " + std::to_string(header.width) +
                                                    "x" + std::to_string(header.height));
    }
    return header;
}

}  // namespace

void JpegDecoder::decode_into(std::span<const std::uint8_t> jpeg, RgbView destination,
                              const JpegDecodeOptions& options) {
    const JpegHeader header = checked_header(*this, jpeg, &destination);
    state_->decode(jpeg, reinterpret_cast<std::uint8_t*>(destination.data()), header.width, header.height,
                   std::size_t(destination.stride()) * sizeof(Rgb8), tj_pixel_format<Rgb8>(), options, header);
}

void JpegDecoder::decode_into(std::span<const std::uint8_t> jpeg, GrayView destination,
                              const JpegDecodeOptions& options) {
    const JpegHeader header = checked_header(*this, jpeg, &destination);
    state_->decode(jpeg, destination.data(), header.width, header.height, std::size_t(destination.stride()),
                   tj_pixel_format<std::uint8_t>(), options, header);
}

RgbImage JpegDecoder::decode_rgb(std::span<const std::uint8_t> jpeg, const JpegDecodeOptions& options) {
    const JpegHeader header = checked_header<Rgb8>(*this, jpeg, nullptr);
    RgbImage image(header.width, header.height);
    state_->decode(jpeg, reinterpret_cast<std::uint8_t*>(image.data()), header.width, header.height,
                   std::size_t(header.width) * sizeof(Rgb8), tj_pixel_format<Rgb8>(), options, header);
    return image;
}

GrayImage JpegDecoder::decode_gray(std::span<const std::uint8_t> jpeg, const JpegDecodeOptions& options) {
    const JpegHeader header = checked_header<std::uint8_t>(*this, jpeg, nullptr);
    GrayImage image(header.width, header.height);
    state_->decode(jpeg, image.data(), header.width, header.height, std::size_t(header.width),
                   tj_pixel_format<std::uint8_t>(), options, header);
    return image;
}

// ---------------------------------------------------------------------------------------------------------

struct JpegEncoder::State {
    TjHandle handle{false};

    std::vector<std::uint8_t> encode(const std::uint8_t* pixels, int width, int height, std::size_t pitch_bytes,
                                     int pixel_format, int subsampling, int quality) {
        // Encoding straight into a buffer of the worst-case size avoids TurboJPEG's own allocation and a copy.
        std::vector<std::uint8_t> out(tjBufSize(width, height, subsampling));
        unsigned char* buffer = out.data();
        unsigned long size = static_cast<unsigned long>(out.size());
        if (tjCompress2(handle.get(), pixels, width, int(pitch_bytes), height, pixel_format, &buffer, &size,
                        subsampling, quality, TJFLAG_NOREALLOC) != 0) {
            handle.fail("cannot encode", ErrorCode::Internal);
        }
        out.resize(size);
        return out;
    }
};

JpegEncoder::JpegEncoder() : state_(std::make_unique<State>()) {}
JpegEncoder::~JpegEncoder() = default;
JpegEncoder::JpegEncoder(JpegEncoder&&) noexcept = default;
JpegEncoder& JpegEncoder::operator=(JpegEncoder&&) noexcept = default;

std::vector<std::uint8_t> JpegEncoder::encode(ConstRgbView image, const JpegEncodeOptions& options) {
    check_encodable(image, options);
    const int subsampling = options.chroma == JpegChroma::S444 ? TJSAMP_444 : TJSAMP_420;
    return state_->encode(reinterpret_cast<const std::uint8_t*>(image.data()), image.width(), image.height(),
                          std::size_t(image.stride()) * sizeof(Rgb8), TJPF_RGB, subsampling, options.quality);
}

std::vector<std::uint8_t> JpegEncoder::encode(ConstGrayView image, const JpegEncodeOptions& options) {
    check_encodable(image, options);
    return state_->encode(image.data(), image.width(), image.height(), std::size_t(image.stride()), TJPF_GRAY,
                          TJSAMP_GRAY, options.quality);
}

// ---------------------------------------------------------------------------------------------------------

namespace {

JpegDecoder& thread_decoder() {
    thread_local JpegDecoder decoder;
    return decoder;
}

JpegEncoder& thread_encoder() {
    thread_local JpegEncoder encoder;
    return encoder;
}

}  // namespace

JpegHeader read_jpeg_header(std::span<const std::uint8_t> jpeg) { return thread_decoder().read_header(jpeg); }

RgbImage decode_jpeg_rgb(std::span<const std::uint8_t> jpeg, const JpegDecodeOptions& options) {
    return thread_decoder().decode_rgb(jpeg, options);
}

GrayImage decode_jpeg_gray(std::span<const std::uint8_t> jpeg, const JpegDecodeOptions& options) {
    return thread_decoder().decode_gray(jpeg, options);
}

std::vector<std::uint8_t> encode_jpeg(ConstRgbView image, const JpegEncodeOptions& options) {
    return thread_encoder().encode(image, options);
}

std::vector<std::uint8_t> encode_jpeg(ConstGrayView image, const JpegEncodeOptions& options) {
    return thread_encoder().encode(image, options);
}

}  // namespace scalestain
