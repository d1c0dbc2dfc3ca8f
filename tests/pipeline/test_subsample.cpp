// Max and mean 2x2 subsampling against hand-computed values on tiny images, including odd edges, and
// against the pixel-by-pixel definition on random images of every small width (vector and tail paths).
#include <gtest/gtest.h>

#include <random>
#include <vector>

#include "naive_pyramid.hpp"
#include "pipeline/base/error.hpp"
#include "pipeline/subsample.hpp"
#include "error_code.hpp"

namespace scalestain {
namespace {

GrayImage gray(int width, int height, const std::vector<int>& values) {
    GrayImage image(width, height);
    for (int i = 0; i < width * height; ++i) image.data()[i] = std::uint8_t(values[std::size_t(i)]);
    return image;
}

// RGB image whose channels are (v, g, b) for every value v.
RgbImage rgb(int width, int height, const std::vector<int>& values, int g, int b) {
    RgbImage image(width, height);
    for (int i = 0; i < width * height; ++i)
        image.data()[i] = {std::uint8_t(values[std::size_t(i)]), std::uint8_t(g), std::uint8_t(b)};
    return image;
}

GrayImage max_half(const GrayImage& src) {
    GrayImage dst(half_size(src.width()), half_size(src.height()));
    max_subsample_2x2(src.view(), dst.view());
    return dst;
}

RgbImage mean_half(const RgbImage& src) {
    RgbImage dst(half_size(src.width()), half_size(src.height()));
    mean_subsample_2x2(src.view(), dst.view());
    return dst;
}

TEST(HalfSize, RoundsUp) {
    EXPECT_EQ(half_size(0), 0);
    EXPECT_EQ(half_size(1), 1);
    EXPECT_EQ(half_size(2), 1);
    EXPECT_EQ(half_size(3), 2);
    EXPECT_EQ(half_size(100001), 50001);
}

TEST(MaxSubsample, ThreeByThreeKeepsMaxOfExistingPixels) {
    EXPECT_EQ(max_half(gray(3, 3,
                            {1, 5, 2,  //
                             7, 3, 9,  //
                             4, 8, 6})),
              gray(2, 2, {7, 9, 8, 6}));
}

TEST(MaxSubsample, OneByOneIsCopied) { EXPECT_EQ(max_half(gray(1, 1, {42})), gray(1, 1, {42})); }

TEST(MaxSubsample, SingleColumnAndSingleRow) {
    EXPECT_EQ(max_half(gray(1, 5, {3, 9, 1, 4, 7})), gray(1, 3, {9, 4, 7}));
    EXPECT_EQ(max_half(gray(5, 1, {3, 9, 1, 4, 7})), gray(3, 1, {9, 4, 7}));
}

TEST(MaxSubsample, FiveByFour) {
    EXPECT_EQ(max_half(gray(5, 4, {12, 0,  7,   7, 200,  //
                                   3,  45, 9,   1, 0,    //
                                   0,  0,  0,   0, 5,    //
                                   99, 0,  255, 1, 0})),
              gray(3, 2, {45, 9, 200, 99, 255, 5}));
}

TEST(MaxSubsample, ReadsAndWritesStridedViews) {
    GrayImage big(8, 6, 77);
    const GrayImage src = gray(3, 3, {1, 5, 2, 7, 3, 9, 4, 8, 6});
    copy_pixels(src.view(), big.view().sub(3, 2, 3, 3));
    GrayImage out(5, 5, 11);
    max_subsample_2x2(big.view().sub(3, 2, 3, 3), out.view().sub(1, 2, 2, 2));
    EXPECT_EQ(out.at(1, 2), 7);
    EXPECT_EQ(out.at(2, 2), 9);
    EXPECT_EQ(out.at(1, 3), 8);
    EXPECT_EQ(out.at(2, 3), 6);
    EXPECT_EQ(out.at(0, 2), 11);  // untouched outside the destination view
    EXPECT_EQ(out.at(3, 3), 11);
    EXPECT_EQ(out.at(1, 4), 11);
}

TEST(MaxSubsample, MatchesDefinitionOnRandomImagesOfEverySmallWidth) {
    std::mt19937 rng(1234);
    for (int width = 1; width <= 100; ++width) {
        for (int height : {1, 2, 5}) {
            const GrayImage src = testing::random_gray(width, height, 0.7, rng);
            ASSERT_EQ(max_half(src), testing::naive_max_half(src)) << width << "x" << height;
        }
    }
}

TEST(MaxSubsample, RejectsWrongDestinationSize) {
    GrayImage src(5, 4), dst(2, 2);
    EXPECT_EQ(test::code_of([&] { max_subsample_2x2(src.view(), dst.view()); }), ErrorCode::InvalidArgument);
}

TEST(MeanSubsample, ThreeByThreeRoundsHalfUpPerChannel) {
    RgbImage src(3, 3);
    const int r[] = {1, 2, 10, 3, 5, 20, 7, 8, 30};
    for (int i = 0; i < 9; ++i)
        src.data()[i] = {std::uint8_t(r[i]), std::uint8_t(r[i] + 100), std::uint8_t(255 - r[i])};
    RgbImage expected(2, 2);
    expected.at(0, 0) = {3, 103, 252};   // 11/4, 411/4, 1009/4
    expected.at(1, 0) = {15, 115, 240};  // 30/2, 230/2, 480/2
    expected.at(0, 1) = {8, 108, 248};   // 7.5, 107.5, 247.5 round up
    expected.at(1, 1) = {30, 130, 225};  // the corner pixel alone
    EXPECT_EQ(mean_half(src), expected);
}

TEST(MeanSubsample, ExactHalvesRoundUpAndFullWhiteDoesNotOverflow) {
    EXPECT_EQ(mean_half(rgb(2, 2, {1, 2, 3, 4}, 255, 0)), rgb(1, 1, {3}, 255, 0));  // 2.5 -> 3
}

TEST(MeanSubsample, OneByOneIsCopied) { EXPECT_EQ(mean_half(rgb(1, 1, {42}, 7, 9)), rgb(1, 1, {42}, 7, 9)); }

TEST(MeanSubsample, SingleColumnAndSingleRow) {
    EXPECT_EQ(mean_half(rgb(1, 5, {3, 9, 1, 4, 7}, 0, 255)), rgb(1, 3, {6, 3, 7}, 0, 255));
    EXPECT_EQ(mean_half(rgb(5, 1, {3, 9, 1, 4, 7}, 0, 255)), rgb(3, 1, {6, 3, 7}, 0, 255));
}

TEST(MeanSubsample, FiveByFour) {
    EXPECT_EQ(mean_half(rgb(5, 4, {12, 0,  7,   7, 200,  //
                                   3,  45, 9,   1, 0,    //
                                   0,  0,  0,   0, 5,    //
                                   99, 0,  255, 1, 0},
                            0, 255)),
              rgb(3, 2, {15, 6, 100, 25, 64, 3}, 0, 255));
}

TEST(MeanSubsample, RejectsWrongDestinationSize) {
    RgbImage src(3, 3), dst(1, 2);
    EXPECT_EQ(test::code_of([&] { mean_subsample_2x2(src.view(), dst.view()); }), ErrorCode::InvalidArgument);
}

}  // namespace
}  // namespace scalestain
