#include "pipeline/blend.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <random>

#include "pipeline/base/error.hpp"
#include "error_code.hpp"

namespace scalestain {
namespace {

constexpr Rgb8 kOriginal{200, 100, 50};
constexpr Rgb8 kDab{138, 69, 43};
constexpr std::uint8_t kImportance = 51;  // alpha = 0.2 exactly

TEST(Blend, FactorZeroIsTheOriginal) {
    EXPECT_EQ(blend_pixel(kOriginal, kImportance, kDab, 0.0), kOriginal);
    EXPECT_EQ(blend_pixel(kOriginal, 255, kDab, 0.0), kOriginal);
}

TEST(Blend, FactorHalfIsImportanceOverOriginal) {
    // 200*0.8 + 138*0.2 = 187.6 -> 188; 100*0.8 + 69*0.2 = 93.8 -> 94; 50*0.8 + 43*0.2 = 48.6 -> 49.
    EXPECT_EQ(blend_pixel(kOriginal, kImportance, kDab, 0.5), (Rgb8{188, 94, 49}));
    EXPECT_EQ(blend_pixel(kOriginal, 0, kDab, 0.5), kOriginal);
    EXPECT_EQ(blend_pixel(kOriginal, 255, kDab, 0.5), kDab);
}

TEST(Blend, FactorOneIsImportanceOnWhite) {
    // 255*0.8 = 204: 204 + 27.6 = 231.6 -> 232; 204 + 13.8 = 217.8 -> 218; 204 + 8.6 = 212.6 -> 213.
    EXPECT_EQ(blend_pixel(kOriginal, kImportance, kDab, 1.0), (Rgb8{232, 218, 213}));
    EXPECT_EQ(blend_pixel(kOriginal, 0, kDab, 1.0), (Rgb8{255, 255, 255}));
    EXPECT_EQ(blend_pixel(kOriginal, 255, kDab, 1.0), kDab);
}

TEST(Blend, MidpointsBetweenAnchors) {
    // f = 0.25: alpha 0.1 over the original: 180 + 13.8 = 193.8 -> 194; 90 + 6.9 = 96.9 -> 97; 45 + 4.3 -> 49.
    EXPECT_EQ(blend_pixel(kOriginal, kImportance, kDab, 0.25), (Rgb8{194, 97, 49}));
    // f = 0.75: background halfway to white (227.5, 177.5, 152.5), alpha 0.2:
    // 182 + 27.6 = 209.6 -> 210; 142 + 13.8 = 155.8 -> 156; 122 + 8.6 = 130.6 -> 131.
    EXPECT_EQ(blend_pixel(kOriginal, kImportance, kDab, 0.75), (Rgb8{210, 156, 131}));
}

TEST(Blend, ExactHalvesRoundUp) {
    // f = 0.25, importance 1: alpha' = 1/510; 255/510 = 0.5 exactly -> 1.
    EXPECT_EQ(blend_pixel({0, 0, 0}, 1, {255, 255, 255}, 0.25), (Rgb8{1, 1, 1}));
    // f = 0.75 with no importance: (1 + 255) / 2 = 128 and (0 + 255) / 2 = 127.5 -> 128.
    EXPECT_EQ(blend_pixel({1, 0, 255}, 0, {0, 0, 0}, 0.75), (Rgb8{128, 128, 255}));
}

TEST(Blend, LinearBetweenAnchors) {
    std::mt19937 rng(7);
    std::uniform_int_distribution<int> byte(0, 255);
    for (int i = 0; i < 2000; ++i) {
        const Rgb8 o{std::uint8_t(byte(rng)), std::uint8_t(byte(rng)), std::uint8_t(byte(rng))};
        const Rgb8 c{std::uint8_t(byte(rng)), std::uint8_t(byte(rng)), std::uint8_t(byte(rng))};
        const auto imp = std::uint8_t(byte(rng));
        const double a = imp / 255.0;
        const double f = (i % 101) / 100.0;
        const Rgb8 got = blend_pixel(o, imp, c, f);
        auto expected = [&](double orig, double col) {
            const double over = orig * (1 - a) + col * a;
            const double on_white = 255.0 * (1 - a) + col * a;
            return f <= 0.5 ? orig + 2 * f * (over - orig) : over + (2 * f - 1) * (on_white - over);
        };
        EXPECT_NEAR(got.r, expected(o.r, c.r), 0.5 + 1e-9);
        EXPECT_NEAR(got.g, expected(o.g, c.g), 0.5 + 1e-9);
        EXPECT_NEAR(got.b, expected(o.b, c.b), 0.5 + 1e-9);
    }
}

TEST(Blend, ImageBlendMatchesPixelBlendAndWorksInPlace) {
    RgbImage original(3, 2, kOriginal);
    original.at(2, 1) = {10, 20, 30};
    GrayImage importance(3, 2, kImportance);
    importance.at(0, 0) = 0;
    RgbImage out(3, 2);
    blend(original.view(), importance.view(), kDab, 0.5, out.view());
    for (int y = 0; y < 2; ++y)
        for (int x = 0; x < 3; ++x)
            EXPECT_EQ(out.at(x, y), blend_pixel(original.at(x, y), importance.at(x, y), kDab, 0.5));
    EXPECT_EQ(out.at(0, 0), kOriginal);
    blend(original.view(), importance.view(), kDab, 0.5, original.view());
    EXPECT_EQ(original, out);
}

TEST(Blend, RejectsBadArguments) {
    RgbImage original(2, 2);
    GrayImage importance(2, 3);
    RgbImage out(2, 2);
    for (double f : {-0.01, 1.01, double(NAN)}) {
        EXPECT_EQ(test::code_of([&] { blend_pixel(kOriginal, 0, kDab, f); }), ErrorCode::InvalidArgument);
    }
    EXPECT_EQ(test::code_of([&] { blend(original.view(), importance.view(), kDab, 0.5, out.view()); }),
              ErrorCode::InvalidArgument);
}

TEST(ZoomFade, ZeroAtStartAndBelowOneAtOverview) {
    // Start at the base (downsample 1), overview at 32: five levels, linear in levels.
    EXPECT_DOUBLE_EQ(zoom_fade(1, 1, 32), 0.0);
    EXPECT_NEAR(zoom_fade(4, 1, 32), 0.4, 1e-12);
    EXPECT_NEAR(zoom_fade(8, 1, 32), 0.6, 1e-12);
    EXPECT_DOUBLE_EQ(zoom_fade(32, 1, 32), 1.0);
    EXPECT_DOUBLE_EQ(zoom_fade(64, 1, 32), 1.0);
    // Start at downsample 4, overview 64: level 16 is halfway; levels at or finer than the start show none.
    EXPECT_NEAR(zoom_fade(16, 4, 64), 0.5, 1e-12);
    EXPECT_DOUBLE_EQ(zoom_fade(4, 4, 64), 0.0);
    EXPECT_DOUBLE_EQ(zoom_fade(2, 4, 64), 0.0);
    EXPECT_DOUBLE_EQ(zoom_fade(1, 4, 64), 0.0);
    // Start at the overview: nothing finer fades in.
    EXPECT_DOUBLE_EQ(zoom_fade(16, 32, 32), 0.0);
    EXPECT_DOUBLE_EQ(zoom_fade(32, 32, 32), 0.0);
}

TEST(ZoomFade, RejectsBadFactors) {
    for (auto [l, s, o] : {std::array{0.5, 1.0, 32.0}, std::array{1.0, 0.0, 32.0}, std::array{1.0, 1.0, double(NAN)}}) {
        EXPECT_EQ(test::code_of([&] { zoom_fade(l, s, o); }), ErrorCode::InvalidArgument);
    }
}

}  // namespace
}  // namespace scalestain
