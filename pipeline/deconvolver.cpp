#include "pipeline/deconvolver.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

double optical_density(int intensity) noexcept { return -std::log10(double(intensity < 1 ? 1 : intensity) / 255.0); }

ImportanceRange checked(ImportanceRange range) {
    if (!std::isfinite(range.od_background) || !std::isfinite(range.od_full) || !(range.od_full > range.od_background))
        throw Error(ErrorCode::InvalidArgument, "importance range needs finite od_background < od_full, got " +
                                                    std::to_string(range.od_background) + " and " +
                                                    std::to_string(range.od_full));
    return range;
}

std::size_t checked_channel(std::size_t channel) {
    if (channel >= 3)
        throw Error(ErrorCode::InvalidArgument, "stain channel index " + std::to_string(channel) + " is not 0, 1 or 2");
    return channel;
}

}  // namespace

Deconvolver::Deconvolver(const StainMatrix& matrix, std::size_t channel, ImportanceRange range)
    : column_(matrix.inverse_column(checked_channel(channel))),
      range_(checked(range)),
      channel_(channel),
      colour_(matrix.display_colour(channel)) {
    const double scale = 255.0 / (range_.od_full - range_.od_background);
    const double offset = 0.5 - scale * range_.od_background;
    std::array<std::array<double, 256>, 3> grey{};
    double bound = 0.0;  // largest |sum| of the three tables, in grey levels
    for (int k = 0; k < 3; ++k) {
        double largest = 0.0;
        for (int i = 0; i < 256; ++i) {
            grey[k][i] = scale * column_[k] * optical_density(i) + (k == 0 ? offset : 0.0);
            largest = std::max(largest, std::abs(grey[k][i]));
        }
        bound += largest;
    }
    constexpr int kMaxShift = 16;
    shift_ = kMaxShift;
    while (shift_ >= 0 && std::ldexp(bound, shift_) >= std::ldexp(1.0, 30)) --shift_;
    if (shift_ < 0)
        throw Error(ErrorCode::InvalidArgument,
                    "importance range " + std::to_string(range_.od_background) + ".." + std::to_string(range_.od_full) +
                        " with this stain matrix gives importance values beyond 2^30 grey levels");
    for (int k = 0; k < 3; ++k) {
        for (int i = 0; i < 256; ++i) table_[k][i] = std::int32_t(std::llround(std::ldexp(grey[k][i], shift_)));
    }
    split_ = detail::split_tables(table_, shift_);
    simd_ = split_ && detail::avx512_vbmi_available();
}

Deconvolver::Deconvolver(const StainMatrix& matrix, std::string_view channel, ImportanceRange range)
    : Deconvolver(matrix, matrix.channel_index(channel), range) {}

double Deconvolver::concentration(Rgb8 pixel) const noexcept {
    return optical_density(pixel.r) * column_[0] + optical_density(pixel.g) * column_[1] +
           optical_density(pixel.b) * column_[2];
}

void Deconvolver::run(ConstRgbView in, GrayView out) const {
    if (in.width() != out.width() || in.height() != out.height())
        throw Error(ErrorCode::InvalidArgument, "deconvolution output is " + std::to_string(out.width()) + "x" +
                                                    std::to_string(out.height()) + " but the input is " +
                                                    std::to_string(in.width()) + "x" + std::to_string(in.height()));
    for (int y = 0; y < in.height(); ++y) {
        const Rgb8* src = in.row(y);
        std::uint8_t* dst = out.row(y);
        int x = 0;
        if (simd_) {
            x = in.width() / detail::kSimdBlock * detail::kSimdBlock;
            detail::deconvolve_avx512(*split_, src, dst, x);
        }
        for (; x < in.width(); ++x) dst[x] = importance(src[x]);
    }
}

GrayImage Deconvolver::run(ConstRgbView in) const {
    GrayImage out(in.width(), in.height());
    run(in, out.view());
    return out;
}

}  // namespace scalestain
