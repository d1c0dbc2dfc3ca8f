#include "service/dicomweb/detail/picture.hpp"

#include <algorithm>
#include <cmath>

#include "pipeline/codecs/codec_jpeg.hpp"
#include "pipeline/codecs/codec_png.hpp"
#include "pipeline/base/error.hpp"
#include "service/dicomweb/multipart.hpp"

namespace scalestain::dicomweb {
namespace {

template <typename T>
void paste_view(ImageView<const T> tile, ImageView<T> canvas, int x, int y) {
    const int w = std::min(tile.width(), canvas.width() - x), h = std::min(tile.height(), canvas.height() - y);
    if (w <= 0 || h <= 0 || x < 0 || y < 0) return;
    copy_pixels(tile.sub(0, 0, w, h), canvas.sub(x, y, w, h));
}

// Output column i covers source columns [lo[i], hi[i]): at least one, so that enlarging repeats pixels.
void spans(int from, int to, std::vector<int>& lo, std::vector<int>& hi) {
    lo.resize(std::size_t(to));
    hi.resize(std::size_t(to));
    for (int i = 0; i < to; ++i) {
        lo[std::size_t(i)] = int(std::int64_t(i) * from / to);
        hi[std::size_t(i)] = std::max(lo[std::size_t(i)] + 1, int(std::int64_t(i + 1) * from / to));
    }
}

template <typename T, typename Add, typename Mean>
ImageBuffer<T> box_scale(const ImageBuffer<T>& src, int width, int height, Add add, Mean mean) {
    std::vector<int> x0, x1, y0, y1;
    spans(src.width(), width, x0, x1);
    spans(src.height(), height, y0, y1);
    ImageBuffer<T> out(width, height);
    for (int y = 0; y < height; ++y) {
        for (int x = 0; x < width; ++x) {
            std::uint64_t sum[3] = {0, 0, 0};
            for (int sy = y0[std::size_t(y)]; sy < y1[std::size_t(y)]; ++sy)
                for (int sx = x0[std::size_t(x)]; sx < x1[std::size_t(x)]; ++sx) add(sum, src.at(sx, sy));
            const std::uint64_t n = std::uint64_t(y1[std::size_t(y)] - y0[std::size_t(y)]) *
                                    std::uint64_t(x1[std::size_t(x)] - x0[std::size_t(x)]);
            out.at(x, y) = mean(sum, n);
        }
    }
    return out;
}

std::uint8_t rounded_mean(std::uint64_t sum, std::uint64_t n) { return std::uint8_t((sum + n / 2) / n); }

}  // namespace

Picture blank_picture(bool colour, int width, int height) {
    Picture p;
    p.colour = colour;
    if (colour) p.rgb = RgbImage(width, height, Rgb8{255, 255, 255});
    else p.gray = GrayImage(width, height, 0);
    return p;
}

Picture frame_picture(const std::vector<std::uint8_t>& samples, int columns, int rows, int samples_per_pixel,
                      int bits_allocated, const std::string& photometric) {
    if (bits_allocated != 8 || (samples_per_pixel != 1 && samples_per_pixel != 3))
        throw Error(ErrorCode::Unsupported, "cannot render " + std::to_string(samples_per_pixel) + " samples of " +
                                                std::to_string(bits_allocated) + " bits (8-bit gray or colour only)");
    const std::size_t n = std::size_t(columns) * std::size_t(rows);
    if (samples.size() < n * std::size_t(samples_per_pixel))
        throw Error(ErrorCode::CorruptData, "a decoded frame holds fewer samples than its rows and columns");
    Picture p = blank_picture(samples_per_pixel == 3, columns, rows);
    if (p.colour) {
        std::copy_n(samples.data(), n * 3, reinterpret_cast<std::uint8_t*>(p.rgb.data()));
    } else {
        const bool invert = photometric == "MONOCHROME1";
        for (std::size_t i = 0; i < n; ++i) p.gray.data()[i] = invert ? std::uint8_t(255 - samples[i]) : samples[i];
    }
    return p;
}

void paste(const Picture& tile, Picture& canvas, int x, int y) {
    if (tile.colour != canvas.colour) throw Error(ErrorCode::CorruptData, "frames of one image differ in colour");
    if (canvas.colour) paste_view(tile.rgb.view(), canvas.rgb.view(), x, y);
    else paste_view(tile.gray.view(), canvas.gray.view(), x, y);
}

Picture through_palette(Picture picture, const std::vector<Rgb8>& palette) {
    if (picture.colour || palette.size() < 256) return picture;
    Picture out = blank_picture(true, picture.width(), picture.height());
    for (std::size_t i = 0; i < picture.gray.view().pixel_count(); ++i)
        out.rgb.data()[i] = palette[picture.gray.data()[i]];
    return out;
}

Picture fit_into(const Picture& picture, int width, int height) {
    const double scale = std::min(double(width) / picture.width(), double(height) / picture.height());
    const int w = std::clamp(int(std::lround(picture.width() * scale)), 1, width);
    const int h = std::clamp(int(std::lround(picture.height() * scale)), 1, height);
    if (w == picture.width() && h == picture.height()) return picture;
    Picture out;
    out.colour = picture.colour;
    if (picture.colour) {
        out.rgb = box_scale(
            picture.rgb, w, h,
            [](std::uint64_t* s, const Rgb8& p) {
                s[0] += p.r;
                s[1] += p.g;
                s[2] += p.b;
            },
            [](const std::uint64_t* s, std::uint64_t n) {
                return Rgb8{rounded_mean(s[0], n), rounded_mean(s[1], n), rounded_mean(s[2], n)};
            });
    } else {
        out.gray = box_scale(
            picture.gray, w, h, [](std::uint64_t* s, std::uint8_t p) { s[0] += p; },
            [](const std::uint64_t* s, std::uint64_t n) { return rounded_mean(s[0], n); });
    }
    return out;
}

const char* media_type_of(PictureType type) { return type == PictureType::Jpeg ? "image/jpeg" : "image/png"; }

std::optional<PictureType> choose_picture_type(const std::string& accept) {
    for (const MediaType& range : parse_accept(accept)) {
        if (range.q <= 0) continue;
        if (range.type == "image/jpeg" || range.type == "image/*" || range.type == "*/*" || range.type == "*")
            return PictureType::Jpeg;
        if (range.type == "image/png") return PictureType::Png;
    }
    return std::nullopt;
}

std::vector<std::uint8_t> encode_picture(const Picture& picture, PictureType type, int quality) {
    if (type == PictureType::Png)
        return picture.colour ? encode_png(picture.rgb.view()) : encode_png(picture.gray.view());
    JpegEncodeOptions options;
    options.quality = quality;
    return picture.colour ? encode_jpeg(picture.rgb.view(), options) : encode_jpeg(picture.gray.view(), options);
}

}  // namespace scalestain::dicomweb
