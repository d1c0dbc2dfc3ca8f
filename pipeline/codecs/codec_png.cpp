#include "pipeline/codecs/codec_png.hpp"

#include <png.h>

#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <new>
#include <string>

#include "pipeline/base/error.hpp"

// libpng reports errors by longjmp. Every function that calls into libpng while a jump is possible holds
// only trivially destructible locals, and the libpng structs are owned by RAII objects in the caller's
// frame, which the jump never crosses.

namespace scalestain {
namespace {

// 2^28 pixels (768 MiB as RGB): far above any overview or tile, low enough to refuse decompression bombs.
constexpr std::size_t kMaxDecodedPixels = std::size_t(1) << 28;

struct PngContext {
    char message[200] = "unknown libpng error";
    const std::uint8_t* input = nullptr;
    std::size_t input_size = 0;
    std::size_t input_offset = 0;
    std::vector<std::uint8_t>* output = nullptr;
};

[[noreturn]] void throw_png_error(const PngContext& context, ErrorCode code) {
    throw Error(code, std::string("PNG: ") + context.message);
}

void on_png_error(png_structp png, png_const_charp message) {
    auto* context = static_cast<PngContext*>(png_get_error_ptr(png));
    std::snprintf(context->message, sizeof context->message, "%s", message);
    png_longjmp(png, 1);
}

void on_png_warning(png_structp, png_const_charp) {}

void read_from_memory(png_structp png, png_bytep destination, png_size_t count) {
    auto* context = static_cast<PngContext*>(png_get_io_ptr(png));
    if (context->input_size - context->input_offset < count) png_error(png, "data truncated");
    std::memcpy(destination, context->input + context->input_offset, count);
    context->input_offset += count;
}

void write_to_memory(png_structp png, png_bytep source, png_size_t count) {
    auto* context = static_cast<PngContext*>(png_get_io_ptr(png));
    bool stored = true;
    try {
        context->output->insert(context->output->end(), source, source + count);
    } catch (const std::bad_alloc&) {
        stored = false;
    }
    if (!stored) png_error(png, "out of memory while encoding");
}

void flush_memory(png_structp) {}

class PngReadHandle {
public:
    explicit PngReadHandle(PngContext& context) {
        png_ = png_create_read_struct(PNG_LIBPNG_VER_STRING, &context, on_png_error, on_png_warning);
        if (png_ != nullptr) info_ = png_create_info_struct(png_);
        if (info_ == nullptr) {
            png_destroy_read_struct(&png_, nullptr, nullptr);
            throw Error(ErrorCode::ResourceExhausted, "PNG: cannot allocate the decoder");
        }
        png_set_read_fn(png_, &context, read_from_memory);
    }
    ~PngReadHandle() { png_destroy_read_struct(&png_, &info_, nullptr); }
    PngReadHandle(const PngReadHandle&) = delete;
    PngReadHandle& operator=(const PngReadHandle&) = delete;

    png_structp png() const { return png_; }
    png_infop info() const { return info_; }

private:
    png_structp png_ = nullptr;
    png_infop info_ = nullptr;
};

class PngWriteHandle {
public:
    explicit PngWriteHandle(PngContext& context) {
        png_ = png_create_write_struct(PNG_LIBPNG_VER_STRING, &context, on_png_error, on_png_warning);
        if (png_ != nullptr) info_ = png_create_info_struct(png_);
        if (info_ == nullptr) {
            png_destroy_write_struct(&png_, nullptr);
            throw Error(ErrorCode::ResourceExhausted, "PNG: cannot allocate the encoder");
        }
        png_set_write_fn(png_, &context, write_to_memory, flush_memory);
    }
    ~PngWriteHandle() { png_destroy_write_struct(&png_, &info_); }
    PngWriteHandle(const PngWriteHandle&) = delete;
    PngWriteHandle& operator=(const PngWriteHandle&) = delete;

    png_structp png() const { return png_; }
    png_infop info() const { return info_; }

private:
    png_structp png_ = nullptr;
    png_infop info_ = nullptr;
};

struct DecodedLayout {
    png_uint_32 width = 0;
    png_uint_32 height = 0;
    int channels = 0;  // after the transforms: the requested channels, plus one when there is alpha
    std::size_t row_bytes = 0;
};

// Reads the header and sets up the transforms to 8-bit gray or RGB (with alpha kept, if any). Returns false
// after a libpng error, whose text is in the context.
bool read_layout(png_structp png, png_infop info, bool want_rgb, DecodedLayout* layout) {
    if (setjmp(png_jmpbuf(png))) return false;
    png_read_info(png, info);
    png_set_expand(png);    // palette -> RGB, gray below 8 bits -> 8 bits, tRNS -> alpha
    png_set_scale_16(png);  // rounds, where stripping the low byte would truncate
    const bool is_colour = (png_get_color_type(png, info) & PNG_COLOR_MASK_COLOR) != 0;
    if (want_rgb && !is_colour) png_set_gray_to_rgb(png);
    if (!want_rgb && is_colour) png_set_rgb_to_gray_fixed(png, 1, -1, -1);
    png_set_interlace_handling(png);
    png_read_update_info(png, info);
    layout->width = png_get_image_width(png, info);
    layout->height = png_get_image_height(png, info);
    layout->channels = png_get_channels(png, info);
    layout->row_bytes = png_get_rowbytes(png, info);
    return true;
}

bool read_rows(png_structp png, png_infop info, png_bytepp rows) {
    if (setjmp(png_jmpbuf(png))) return false;
    png_read_image(png, rows);
    png_read_end(png, info);  // reaches IEND, so a file cut after its pixel data is still refused
    return true;
}

// Alpha is composited on white, in encoded values: what a viewer shows on a white page.
void composite_on_white(const std::uint8_t* source, int channels_with_alpha, std::size_t pixels,
                        std::uint8_t* destination) {
    const int colour_channels = channels_with_alpha - 1;
    for (std::size_t i = 0; i < pixels; ++i) {
        const std::uint8_t* s = source + i * std::size_t(channels_with_alpha);
        const unsigned alpha = s[colour_channels];
        for (int c = 0; c < colour_channels; ++c) {
            destination[i * std::size_t(colour_channels) + std::size_t(c)] =
                std::uint8_t((s[c] * alpha + 255u * (255u - alpha) + 127u) / 255u);
        }
    }
}

template <typename Pixel>
ImageBuffer<Pixel> decode_png(std::span<const std::uint8_t> bytes) {
    constexpr int kChannels = int(sizeof(Pixel));
    if (bytes.size() < 8 || png_sig_cmp(bytes.data(), 0, 8) != 0) {
        throw Error(ErrorCode::CorruptData, "PNG: missing PNG signature");
    }
    PngContext context;
    context.input = bytes.data();
    context.input_size = bytes.size();
    PngReadHandle handle(context);

    DecodedLayout layout;
    if (!read_layout(handle.png(), handle.info(), kChannels == 3, &layout)) {
        throw_png_error(context, ErrorCode::CorruptData);
    }
    if (layout.channels != kChannels && layout.channels != kChannels + 1) {
        throw Error(ErrorCode::Internal, "PNG: unexpected channel count " + std::to_string(layout.channels));
    }
    const std::size_t pixels = std::size_t(layout.width) * std::size_t(layout.height);
    if (pixels > kMaxDecodedPixels) {
        throw Error(ErrorCode::ResourceExhausted, "PNG: image of " + std::to_string(layout.width) + "x" +
                                                      std::to_string(layout.height) +
                                                      " pixels exceeds the decode limit");
    }

    ImageBuffer<Pixel> image(int(layout.width), int(layout.height));
    const bool has_alpha = layout.channels == kChannels + 1;
    std::vector<std::uint8_t> with_alpha(has_alpha ? layout.row_bytes * layout.height : 0);
    std::vector<png_bytep> rows(layout.height);
    for (png_uint_32 y = 0; y < layout.height; ++y) {
        rows[y] = has_alpha ? with_alpha.data() + std::size_t(y) * layout.row_bytes
                            : reinterpret_cast<png_bytep>(image.data() + std::size_t(y) * layout.width);
    }
    if (!read_rows(handle.png(), handle.info(), rows.data())) throw_png_error(context, ErrorCode::CorruptData);
    if (has_alpha) {
        composite_on_white(with_alpha.data(), layout.channels, pixels, reinterpret_cast<std::uint8_t*>(image.data()));
    }
    return image;
}

bool write_image(png_structp png, png_infop info, png_uint_32 width, png_uint_32 height, int colour_type,
                 int compression_level, int filters, png_bytepp rows) {
    if (setjmp(png_jmpbuf(png))) return false;
    png_set_IHDR(png, info, width, height, 8, colour_type, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
                 PNG_FILTER_TYPE_DEFAULT);
    png_set_compression_level(png, compression_level);
    png_set_filter(png, PNG_FILTER_TYPE_BASE, filters);
    png_write_info(png, info);
    png_write_image(png, rows);
    png_write_end(png, nullptr);
    return true;
}

template <typename Pixel>
std::vector<std::uint8_t> encode(ImageView<const Pixel> image, int colour_type, int filters, int compression_level) {
    if (image.empty()) throw Error(ErrorCode::InvalidArgument, "PNG: cannot encode an empty image");
    if (compression_level < 0 || compression_level > 9) {
        throw Error(ErrorCode::InvalidArgument,
                    "PNG: compression level " + std::to_string(compression_level) + " is outside 0..9");
    }
    std::vector<std::uint8_t> encoded;
    PngContext context;
    context.output = &encoded;
    PngWriteHandle handle(context);
    // libpng takes non-const row pointers but does not write through them when no transform is set.
    std::vector<png_bytep> rows(std::size_t(image.height()));
    for (int y = 0; y < image.height(); ++y) {
        rows[std::size_t(y)] = reinterpret_cast<png_bytep>(const_cast<Pixel*>(image.row(y)));
    }
    if (!write_image(handle.png(), handle.info(), png_uint_32(image.width()), png_uint_32(image.height()), colour_type,
                     compression_level, filters, rows.data())) {
        throw_png_error(context, ErrorCode::ResourceExhausted);
    }
    return encoded;
}

}  // namespace

GrayImage decode_png_gray(std::span<const std::uint8_t> bytes) { return decode_png<std::uint8_t>(bytes); }

RgbImage decode_png_rgb(std::span<const std::uint8_t> bytes) { return decode_png<Rgb8>(bytes); }

// Importance maps are flat along rows and, at coarser levels, repeat the row above (max-subsampling makes
// blocks); libpng's per-row choice among None, Sub and Up comes within 4 % of the size that trying all five
// filters gives on a real IHC map, for less time.
std::vector<std::uint8_t> encode_png(ConstGrayView image, int compression_level) {
    return encode<std::uint8_t>(image, PNG_COLOR_TYPE_GRAY, PNG_FILTER_NONE | PNG_FILTER_SUB | PNG_FILTER_UP,
                                compression_level);
}

std::vector<std::uint8_t> encode_png(ConstRgbView image, int compression_level) {
    return encode<Rgb8>(image, PNG_COLOR_TYPE_RGB, PNG_ALL_FILTERS, compression_level);
}

}  // namespace scalestain
