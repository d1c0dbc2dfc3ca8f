// Reference implementations for the pyramid tests: the definition of max-value subsampling written
// out pixel by pixel, independent of the optimised code under test, and a sink that reassembles tiles.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <random>
#include <vector>

#include "pipeline/image.hpp"
#include "pipeline/pyramid_builder.hpp"

namespace scalestain::testing {

// Level k+1 pixel (x, y) is the max of level k's pixels (2x..2x+1, 2y..2y+1) that exist.
inline GrayImage naive_max_half(const GrayImage& src) {
    GrayImage dst((src.width() + 1) / 2, (src.height() + 1) / 2);
    for (int y = 0; y < src.height(); ++y)
        for (int x = 0; x < src.width(); ++x) dst.at(x / 2, y / 2) = std::max(dst.at(x / 2, y / 2), src.at(x, y));
    return dst;
}

// Levels 0..count-1 of repeated whole-image max subsampling.
inline std::vector<GrayImage> naive_max_pyramid(const GrayImage& start, int count) {
    std::vector<GrayImage> levels{start};
    while (int(levels.size()) < count) levels.push_back(naive_max_half(levels.back()));
    return levels;
}

// Random 8-bit image; each pixel is nonzero with probability `density`, with a value in [1, 255].
inline GrayImage random_gray(int width, int height, double density, std::mt19937& rng) {
    GrayImage image(width, height);
    std::bernoulli_distribution stained(density);
    std::uniform_int_distribution<int> value(1, 255);
    for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x)
            if (stained(rng)) image.at(x, y) = std::uint8_t(value(rng));
    return image;
}

// Reassembles each level from its tiles and checks every tile's geometry and zero padding.
class AssemblingSink : public TileSink {
public:
    // `sizes`: the expected size of every level.
    AssemblingSink(const std::vector<LevelSize>& sizes, int tile_width, int tile_height)
        : tile_width_(tile_width), tile_height_(tile_height) {
        for (const LevelSize& s : sizes) {
            levels.emplace_back(s.width, s.height);
            next_.push_back({0, 0});
            tiles_across_.push_back((s.width + tile_width - 1) / tile_width);
        }
    }

    void write_tile(const PyramidTile& t) override {
        ASSERT_GE(t.level, 0);
        ASSERT_LT(t.level, int(levels.size()));
        GrayImage& level = levels[std::size_t(t.level)];
        // Row-major order per level.
        EXPECT_EQ(t.column, next_[std::size_t(t.level)].first);
        EXPECT_EQ(t.row, next_[std::size_t(t.level)].second);
        auto& n = next_[std::size_t(t.level)];
        if (++n.first == tiles_across_[std::size_t(t.level)]) n = {0, n.second + 1};

        ASSERT_EQ(t.pixels.width(), tile_width_);
        ASSERT_EQ(t.pixels.height(), tile_height_);
        ASSERT_EQ(t.valid_width, std::min(tile_width_, level.width() - t.column * tile_width_));
        ASSERT_EQ(t.valid_height, std::min(tile_height_, level.height() - t.row * tile_height_));
        for (int y = 0; y < tile_height_; ++y)
            for (int x = 0; x < tile_width_; ++x) {
                const std::uint8_t v = t.pixels.at(x, y);
                if (x < t.valid_width && y < t.valid_height) {
                    level.at(t.column * tile_width_ + x, t.row * tile_height_ + y) = v;
                } else if (v != 0) {
                    ADD_FAILURE() << "nonzero padding at level " << t.level << " tile " << t.column << "," << t.row
                                  << " pixel " << x << "," << y;
                    return;
                }
            }
        ++tiles_written;
    }

    std::vector<GrayImage> levels;
    int tiles_written = 0;

private:
    int tile_width_, tile_height_;
    std::vector<std::pair<int, int>> next_;
    std::vector<int> tiles_across_;
};

// Sizes of the levels of `reference`.
inline std::vector<LevelSize> sizes_of(const std::vector<GrayImage>& reference) {
    std::vector<LevelSize> sizes;
    for (const GrayImage& level : reference) sizes.push_back({level.width(), level.height()});
    return sizes;
}

// Level sizes down to and including the first level that fits in one tile.
inline std::vector<LevelSize> expected_level_sizes(int width, int height, int tile_width, int tile_height) {
    std::vector<LevelSize> sizes{{width, height}};
    while (width > tile_width || height > tile_height) {
        width = (width + 1) / 2, height = (height + 1) / 2;
        sizes.push_back({width, height});
    }
    return sizes;
}

// Streams `image` through a builder in strips of tile_height rows and checks the assembled levels, level 0
// included, against repeated whole-image max subsampling; returns the assembled levels.
inline std::vector<GrayImage> build_and_check(const GrayImage& image, int tile_width, int tile_height,
                                              ThreadPool& pool) {
    const auto reference = naive_max_pyramid(
        image, int(expected_level_sizes(image.width(), image.height(), tile_width, tile_height).size()));
    AssemblingSink sink(sizes_of(reference), tile_width, tile_height);
    PyramidBuilder builder({image.width(), image.height(), tile_width, tile_height}, sink, pool);
    EXPECT_EQ(builder.level_count(), int(reference.size()));
    for (int y = 0; y < image.height(); y += tile_height) {
        const int rows = std::min(tile_height, image.height() - y);
        EXPECT_EQ(builder.next_strip_height(), rows);
        EXPECT_FALSE(builder.complete());
        builder.feed(image.view().sub(0, y, image.width(), rows));
    }
    EXPECT_TRUE(builder.complete());
    int expected_tiles = 0;
    for (const GrayImage& level : reference)
        expected_tiles +=
            ((level.width() + tile_width - 1) / tile_width) * ((level.height() + tile_height - 1) / tile_height);
    EXPECT_EQ(sink.tiles_written, expected_tiles);
    for (std::size_t l = 0; l < reference.size(); ++l) EXPECT_TRUE(sink.levels[l] == reference[l]) << "level " << l;
    return sink.levels;
}

}  // namespace scalestain::testing
