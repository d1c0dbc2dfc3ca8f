#include "dicom/read/detail/frame_decode.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "pipeline/base/error.hpp"

namespace scalestain {

std::size_t native_frame_bytes(std::string_view photometric, int width, int height) noexcept {
    const std::size_t pixels = std::size_t(width) * std::size_t(height);
    return photometric == "YBR_FULL_422" ? pixels * 2 : pixels * 3;
}

Rgb8 ycbcr_to_rgb(std::uint8_t y, std::uint8_t cb, std::uint8_t cr) noexcept {
    const double Y = y, Cb = double(cb) - 128.0, Cr = double(cr) - 128.0;
    auto clamp = [](double v) { return std::uint8_t(std::clamp(std::lround(v), 0L, 255L)); };
    return {clamp(Y + 1.402 * Cr), clamp(Y - 0.344136 * Cb - 0.714136 * Cr), clamp(Y + 1.772 * Cb)};
}

void native_to_rgb(std::span<const std::uint8_t> bytes, std::string_view photometric, int planar_configuration,
                   RgbView out) {
    const std::size_t need = native_frame_bytes(photometric, out.width(), out.height());
    if (bytes.size() < need) {
        throw Error(ErrorCode::CorruptData,
                    "frame holds " + std::to_string(bytes.size()) + " bytes, " + std::to_string(need) + " expected");
    }
    const int w = out.width();
    if (photometric == "YBR_FULL_422") {
        // Two pixels share one chroma pair: Y1 Y2 Cb Cr.
        if (w % 2 != 0) throw Error(ErrorCode::CorruptData, "YBR_FULL_422 frame with an odd width");
        for (int y = 0; y < out.height(); ++y) {
            const std::uint8_t* s = bytes.data() + std::size_t(y) * std::size_t(w) * 2;
            Rgb8* d = out.row(y);
            for (int x = 0; x < w; x += 2, s += 4) {
                d[x] = ycbcr_to_rgb(s[0], s[2], s[3]);
                d[x + 1] = ycbcr_to_rgb(s[1], s[2], s[3]);
            }
        }
        return;
    }
    const bool ybr = photometric == "YBR_FULL";
    const std::size_t plane = std::size_t(w) * std::size_t(out.height());
    for (int y = 0; y < out.height(); ++y) {
        Rgb8* d = out.row(y);
        for (int x = 0; x < w; ++x) {
            const std::size_t i = std::size_t(y) * std::size_t(w) + std::size_t(x);
            std::uint8_t a, b, c;
            if (planar_configuration == 1) {
                a = bytes[i];
                b = bytes[plane + i];
                c = bytes[2 * plane + i];
            } else {
                a = bytes[3 * i];
                b = bytes[3 * i + 1];
                c = bytes[3 * i + 2];
            }
            d[x] = ybr ? ycbcr_to_rgb(a, b, c) : Rgb8{a, b, c};
        }
    }
}

void copy_overlap(ConstRgbView src, RgbView out) {
    const int w = std::min(src.width(), out.width());
    const int h = std::min(src.height(), out.height());
    copy_pixels<Rgb8>(src.sub(0, 0, w, h), out.sub(0, 0, w, h));
}

void fill_pixels(RgbView out, Rgb8 colour) {
    for (int y = 0; y < out.height(); ++y) std::fill(out.row(y), out.row(y) + out.width(), colour);
}

}  // namespace scalestain
