// The paper's requirements on the max-value pyramid, checked on many seeded random importance maps built
// through the streaming builder:
//  R1 (100 % sensitivity): every start-level pixel is <= the pixel covering it on every lower level, and
//     one stained pixel anywhere reaches the overview with its value.
//  R2 (rank order): with stained pixels placed independently with probability p (the paper's binomial
//     model), the overview's mean rises with p; for binary maps it matches the expectation of a max over
//     the 4^k pixels an overview pixel covers, 1 - (1 - p)^(4^k).
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "naive_pyramid.hpp"
#include "pipeline/pyramid_builder.hpp"

namespace scalestain {
namespace {

constexpr double kDensities[] = {0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2};

// All levels of the builder's pyramid of `image`, reassembled from its tiles.
std::vector<GrayImage> build(const GrayImage& image, int tile_width, int tile_height, ThreadPool& pool) {
    testing::AssemblingSink sink(testing::expected_level_sizes(image.width(), image.height(), tile_width, tile_height),
                                 tile_width, tile_height);
    PyramidBuilder builder({image.width(), image.height(), tile_width, tile_height}, sink, pool);
    for (int y = 0; y < image.height(); y += tile_height)
        builder.feed(image.view().sub(0, y, image.width(), std::min(tile_height, image.height() - y)));
    return sink.levels;
}

double mean(const GrayImage& image) {
    double sum = 0;
    for (int i = 0; i < image.width() * image.height(); ++i) sum += image.data()[i];
    return sum / (double(image.width()) * image.height());
}

// Binary map: each pixel 255 with probability p.
GrayImage binary_map(int size, double p, std::mt19937& rng) {
    GrayImage image(size, size);
    std::bernoulli_distribution stained(p);
    for (int i = 0; i < size * size; ++i) image.data()[i] = stained(rng) ? 255 : 0;
    return image;
}

TEST(ScaleStainR1, NoStartLevelPixelIsLostOnAnyLevel) {
    std::mt19937 rng(2024);
    ThreadPool pool(2);
    std::uniform_int_distribution<int> size(1, 300);
    std::uniform_real_distribution<double> density(0.0, 0.05);
    for (int trial = 0; trial < 40; ++trial) {
        const GrayImage image = testing::random_gray(size(rng), size(rng), density(rng), rng);
        const auto levels = build(image, 16, 16, pool);
        for (std::size_t k = 1; k < levels.size(); ++k)
            for (int y = 0; y < image.height(); ++y)
                for (int x = 0; x < image.width(); ++x)
                    ASSERT_LE(image.at(x, y), levels[k].at(x >> k, y >> k))
                        << "trial " << trial << ", level " << k << ", pixel " << x << "," << y;
    }
}

TEST(ScaleStainR1, OneStainedPixelReachesTheOverview) {
    std::mt19937 rng(5);
    ThreadPool pool(2);
    for (int trial = 0; trial < 30; ++trial) {
        GrayImage image(1000, 700);
        const int x = int(rng() % 1000), y = int(rng() % 700);
        const std::uint8_t v = std::uint8_t(1 + rng() % 255);
        image.at(x, y) = v;
        const auto levels = build(image, 64, 64, pool);
        const GrayImage& overview = levels.back();  // 1000 -> 500 -> 250 -> 125 -> 63: 4 steps
        ASSERT_EQ(levels.size(), 5u);
        for (int oy = 0; oy < overview.height(); ++oy)
            for (int ox = 0; ox < overview.width(); ++ox)
                ASSERT_EQ(overview.at(ox, oy), (ox == x >> 4 && oy == y >> 4) ? v : 0);
    }
}

// Overview means of `seeds` random 512x512 maps per density; 512 -> 256 -> 128 with 128-pixel tiles, so
// every overview pixel covers exactly 16 start pixels.
template <typename MakeMap>
std::vector<double> overview_means(int seeds, const MakeMap& make_map) {
    ThreadPool pool(2);
    std::vector<double> means;
    for (double p : kDensities) {
        std::mt19937 rng(unsigned(p * 1e6));
        double sum = 0;
        for (int s = 0; s < seeds; ++s) {
            const auto levels = build(make_map(p, rng), 128, 128, pool);
            EXPECT_EQ(levels.size(), 3u);
            sum += mean(levels.back());
        }
        means.push_back(sum / seeds);
    }
    return means;
}

TEST(ScaleStainR2, OverviewMeanRisesWithStainDensityForRandomStrengths) {
    const auto means =
        overview_means(4, [](double p, std::mt19937& rng) { return testing::random_gray(512, 512, p, rng); });
    for (std::size_t i = 1; i < means.size(); ++i)
        EXPECT_GT(means[i], means[i - 1]) << "p = " << kDensities[i - 1] << " -> " << kDensities[i];
}

TEST(ScaleStainR2, BinaryOverviewFollowsTheMaxPoolingExpectation) {
    constexpr int kSeeds = 6;
    constexpr double kSamples = kSeeds * 128.0 * 128.0;  // overview pixels per density
    const auto means = overview_means(kSeeds, [](double p, std::mt19937& rng) { return binary_map(512, p, rng); });
    for (std::size_t i = 0; i < means.size(); ++i) {
        const double p = kDensities[i];
        const double expected = 1.0 - std::pow(1.0 - p, 16.0);
        // The stained fraction is a mean of independent Bernoulli(expected) pixels: 5 standard errors.
        const double tolerance = 5.0 * std::sqrt(expected * (1.0 - expected) / kSamples);
        EXPECT_NEAR(means[i] / 255.0, expected, tolerance) << "p = " << p;
        if (i > 0) {
            EXPECT_GT(means[i], means[i - 1]) << "p = " << kDensities[i - 1] << " -> " << p;
        }
    }
}

}  // namespace
}  // namespace scalestain
