#include "pipeline/blend.hpp"

#include <cmath>
#include <cstdint>
#include <string>

#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

constexpr std::uint64_t kN = kBlendSteps;
constexpr std::uint64_t kDenominator = 255 * kN * kN;  // a constant, so the division compiles to a multiply

// The factor as alpha weight T (of kN) and white weight U (of kN).
struct Weights {
    std::uint64_t alpha;
    std::uint64_t white;
};

Weights weights(double factor) {
    if (!(factor >= 0.0 && factor <= 1.0))
        throw Error(ErrorCode::InvalidArgument, "blending factor " + std::to_string(factor) + " is not in [0, 1]");
    const auto steps = std::uint64_t(std::lround(factor * double(2 * kN)));
    return {steps < kN ? steps : kN, steps > kN ? steps - kN : 0};
}

std::uint8_t blend_component(std::uint64_t original, std::uint64_t importance, std::uint64_t colour, Weights w) {
    const std::uint64_t background = original * kN + (255 - original) * w.white;  // x kN
    const std::uint64_t alpha = importance * w.alpha;                             // x 255 kN
    const std::uint64_t numerator = background * (255 * kN - alpha) + colour * kN * alpha;
    return std::uint8_t((numerator + kDenominator / 2) / kDenominator);
}

Rgb8 blend_with(Rgb8 original, std::uint8_t importance, Rgb8 colour, Weights w) {
    return {blend_component(original.r, importance, colour.r, w), blend_component(original.g, importance, colour.g, w),
            blend_component(original.b, importance, colour.b, w)};
}

void check_downsample(double value, const char* what) {
    if (!std::isfinite(value) || value < 1.0)
        throw Error(ErrorCode::InvalidArgument,
                    std::string(what) + " downsample factor " + std::to_string(value) + " is not a finite value >= 1");
}

}  // namespace

Rgb8 blend_pixel(Rgb8 original, std::uint8_t importance, Rgb8 colour, double factor) {
    return blend_with(original, importance, colour, weights(factor));
}

void blend(ConstRgbView original, ConstGrayView importance, Rgb8 colour, double factor, RgbView out) {
    if (original.width() != importance.width() || original.height() != importance.height() ||
        original.width() != out.width() || original.height() != out.height())
        throw Error(ErrorCode::InvalidArgument, "blend sizes differ: original " + std::to_string(original.width()) +
                                                    "x" + std::to_string(original.height()) + ", importance " +
                                                    std::to_string(importance.width()) + "x" +
                                                    std::to_string(importance.height()) + ", output " +
                                                    std::to_string(out.width()) + "x" + std::to_string(out.height()));
    const Weights w = weights(factor);
    for (int y = 0; y < out.height(); ++y) {
        const Rgb8* src = original.row(y);
        const std::uint8_t* imp = importance.row(y);
        Rgb8* dst = out.row(y);
        for (int x = 0; x < out.width(); ++x) dst[x] = blend_with(src[x], imp[x], colour, w);
    }
}

double zoom_fade(double level_downsample, double start_downsample, double overview_downsample) {
    check_downsample(level_downsample, "level");
    check_downsample(start_downsample, "start level");
    check_downsample(overview_downsample, "overview");
    if (level_downsample <= start_downsample) return 0.0;
    if (level_downsample >= overview_downsample) return 1.0;
    return std::log(level_downsample / start_downsample) / std::log(overview_downsample / start_downsample);
}

}  // namespace scalestain
