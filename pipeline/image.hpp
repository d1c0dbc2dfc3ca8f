// Image views (non-owning, with a stride) and buffers (owning) for the two pixel types the pipeline uses:
// 8-bit interleaved RGB and 8-bit gray. Views are cheap to copy and never allocate; a buffer owns its
// pixels contiguously (stride == width) and hands out views.
#pragma once

#include <cassert>
#include <cstddef>
#include <cstdint>
#include <type_traits>
#include <vector>

namespace scalestain {

struct Rgb8 {
    std::uint8_t r, g, b;
    friend bool operator==(const Rgb8&, const Rgb8&) = default;
};
static_assert(sizeof(Rgb8) == 3, "Rgb8 must be packed: buffers are handed to codecs as bytes");

// The luminance of an 8-bit RGB pixel (ITU-R BT.601 weights, rounded): how the codecs read a colour frame
// where a gray one is asked for.
constexpr std::uint8_t luminance(std::uint8_t r, std::uint8_t g, std::uint8_t b) {
    return std::uint8_t((299 * r + 587 * g + 114 * b + 500) / 1000);
}

// A rectangle of pixels of type T (const T for a read-only view). `stride` counts pixels, not bytes,
// from the start of one row to the start of the next; it is at least `width`.
template <typename T>
class ImageView {
public:
    using Pixel = std::remove_const_t<T>;

    ImageView() = default;
    ImageView(T* data, int width, int height, std::ptrdiff_t stride)
        : data_(data), width_(width), height_(height), stride_(stride) {
        assert(width >= 0 && height >= 0 && stride >= width);
    }
    ImageView(T* data, int width, int height) : ImageView(data, width, height, width) {}

    // A view of const pixels converts implicitly from a view of mutable ones.
    template <typename U, typename = std::enable_if_t<std::is_same_v<const U, T> && !std::is_same_v<U, T>>>
    ImageView(const ImageView<U>& other)  // NOLINT(google-explicit-constructor)
        : data_(other.data()), width_(other.width()), height_(other.height()), stride_(other.stride()) {}

    T* data() const { return data_; }
    int width() const { return width_; }
    int height() const { return height_; }
    std::ptrdiff_t stride() const { return stride_; }
    bool empty() const { return width_ == 0 || height_ == 0; }
    std::size_t pixel_count() const { return std::size_t(width_) * std::size_t(height_); }

    T* row(int y) const {
        assert(y >= 0 && y < height_);
        return data_ + std::ptrdiff_t(y) * stride_;
    }
    T& at(int x, int y) const {
        assert(x >= 0 && x < width_);
        return row(y)[x];
    }
    // The sub-rectangle [x, x+w) x [y, y+h); it shares pixels and stride with this view.
    ImageView sub(int x, int y, int w, int h) const {
        assert(x >= 0 && y >= 0 && w >= 0 && h >= 0 && x + w <= width_ && y + h <= height_);
        return ImageView(data_ + std::ptrdiff_t(y) * stride_ + x, w, h, stride_);
    }

private:
    T* data_ = nullptr;
    int width_ = 0;
    int height_ = 0;
    std::ptrdiff_t stride_ = 0;
};

using GrayView = ImageView<std::uint8_t>;
using ConstGrayView = ImageView<const std::uint8_t>;
using RgbView = ImageView<Rgb8>;
using ConstRgbView = ImageView<const Rgb8>;

// Owning, contiguous image. Copyable (it is plain data) and movable.
template <typename T>
class ImageBuffer {
public:
    ImageBuffer() = default;
    ImageBuffer(int width, int height, T fill = T{})
        : pixels_(std::size_t(width) * std::size_t(height), fill), width_(width), height_(height) {
        assert(width >= 0 && height >= 0);
    }

    int width() const { return width_; }
    int height() const { return height_; }
    bool empty() const { return pixels_.empty(); }
    T* data() { return pixels_.data(); }
    const T* data() const { return pixels_.data(); }
    std::size_t size_bytes() const { return pixels_.size() * sizeof(T); }

    ImageView<T> view() { return ImageView<T>(pixels_.data(), width_, height_); }
    ImageView<const T> view() const { return ImageView<const T>(pixels_.data(), width_, height_); }
    T& at(int x, int y) { return pixels_[std::size_t(y) * std::size_t(width_) + std::size_t(x)]; }
    const T& at(int x, int y) const { return pixels_[std::size_t(y) * std::size_t(width_) + std::size_t(x)]; }

    friend bool operator==(const ImageBuffer&, const ImageBuffer&) = default;

private:
    std::vector<T> pixels_;
    int width_ = 0;
    int height_ = 0;
};

using GrayImage = ImageBuffer<std::uint8_t>;
using RgbImage = ImageBuffer<Rgb8>;

// Copies src into dst pixel by pixel; both must have the same size.
template <typename T>
void copy_pixels(ImageView<const T> src, ImageView<T> dst) {
    assert(src.width() == dst.width() && src.height() == dst.height());
    for (int y = 0; y < src.height(); ++y) {
        const T* s = src.row(y);
        T* d = dst.row(y);
        for (int x = 0; x < src.width(); ++x) d[x] = s[x];
    }
}

}  // namespace scalestain
