// The RGB mean cascade against mean_subsample_2x2 applied to the whole image level by level, on random
// images of odd sizes, for several tile shapes and thread counts, exact equality; plus the white padding
// of edge tiles and the tile order.
#include <gtest/gtest.h>

#include <random>
#include <tuple>
#include <vector>

#include "pipeline/pyramid_builder.hpp"
#include "pipeline/subsample.hpp"

namespace scalestain {
namespace {

RgbImage random_rgb(int width, int height, std::mt19937& rng) {
    RgbImage image(width, height);
    for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x)
            image.at(x, y) = {std::uint8_t(rng()), std::uint8_t(rng()), std::uint8_t(rng())};
    return image;
}

std::vector<RgbImage> whole_image_levels(const RgbImage& start, int count) {
    std::vector<RgbImage> levels{start};
    while (int(levels.size()) < count) {
        const RgbImage& src = levels.back();
        RgbImage dst(half_size(src.width()), half_size(src.height()));
        mean_subsample_2x2(src.view(), dst.view());
        levels.push_back(std::move(dst));
    }
    return levels;
}

// Reassembles the levels and checks order, geometry and padding of every tile.
struct AssemblingRgbSink : RgbTileSink {
    AssemblingRgbSink(const std::vector<RgbImage>& reference, int tw, int th, Rgb8 padding)
        : tile_width(tw), tile_height(th), padding(padding) {
        for (const RgbImage& level : reference) {
            levels.emplace_back(level.width(), level.height());
            next.push_back(0);
        }
    }
    void write_tile(const RgbPyramidTile& t) override {
        ASSERT_LT(t.level, int(levels.size()));
        RgbImage& level = levels[std::size_t(t.level)];
        const int across = (level.width() + tile_width - 1) / tile_width;
        const int index = next[std::size_t(t.level)]++;
        EXPECT_EQ(t.column, index % across);
        EXPECT_EQ(t.row, index / across);
        ASSERT_EQ(t.pixels.width(), tile_width);
        ASSERT_EQ(t.pixels.height(), tile_height);
        ASSERT_EQ(t.valid_width, std::min(tile_width, level.width() - t.column * tile_width));
        ASSERT_EQ(t.valid_height, std::min(tile_height, level.height() - t.row * tile_height));
        for (int y = 0; y < tile_height; ++y)
            for (int x = 0; x < tile_width; ++x) {
                if (x < t.valid_width && y < t.valid_height)
                    level.at(t.column * tile_width + x, t.row * tile_height + y) = t.pixels.at(x, y);
                else if (!(t.pixels.at(x, y) == padding)) {
                    ADD_FAILURE() << "padding pixel " << x << "," << y << " of level " << t.level;
                    return;
                }
            }
    }
    int tile_width, tile_height;
    Rgb8 padding;
    std::vector<RgbImage> levels;
    std::vector<int> next;
};

TEST(RgbPyramidBuilder, MatchesWholeImageMeanSubsamplingLevelByLevel) {
    const std::tuple<int, int> sizes[] = {{1, 1}, {1, 29}, {29, 1}, {5, 4}, {97, 61}, {258, 130}};
    const std::tuple<int, int> tiles[] = {{2, 2}, {3, 4}, {16, 8}, {7, 10}};
    std::mt19937 rng(11);
    for (unsigned threads : {1u, 3u}) {
        ThreadPool pool(threads);
        for (auto [w, h] : sizes) {
            const RgbImage image = random_rgb(w, h, rng);
            for (auto [tw, th] : tiles) {
                SCOPED_TRACE(::testing::Message()
                             << w << "x" << h << " tiles " << tw << "x" << th << ", " << threads << " threads");
                const Rgb8 white{255, 255, 255};
                const auto reference = whole_image_levels(image, int(pyramid_level_sizes(w, h, tw, th).size()));
                AssemblingRgbSink sink(reference, tw, th, white);
                RgbPyramidBuilder builder({w, h, tw, th}, sink, pool);
                for (int y = 0; y < h; y += th) builder.feed(image.view().sub(0, y, w, std::min(th, h - y)));
                ASSERT_TRUE(builder.complete());
                for (std::size_t l = 0; l < reference.size(); ++l) {
                    EXPECT_EQ(sink.next[l],
                              ((reference[l].width() + tw - 1) / tw) * ((reference[l].height() + th - 1) / th));
                    EXPECT_TRUE(sink.levels[l] == reference[l]) << "level " << l;
                }
                if (::testing::Test::HasFailure()) return;
            }
        }
    }
}

TEST(RgbPyramidBuilder, HandComputedMeansAndWhitePadding) {
    // 3 x 2 start level, 2 x 2 tiles: level 1 is 2 x 1, (a+b+c+d+2)/4 on the left, (e+f+1)/2 on the right.
    RgbImage image(3, 2);
    image.at(0, 0) = {10, 0, 255};
    image.at(1, 0) = {20, 1, 255};
    image.at(0, 1) = {30, 2, 254};
    image.at(1, 1) = {41, 2, 254};
    image.at(2, 0) = {100, 7, 0};
    image.at(2, 1) = {101, 8, 1};
    ThreadPool pool(2);
    const Rgb8 grey{128, 128, 128};
    std::vector<RgbImage> reference{image, RgbImage(2, 1)};
    reference[1].at(0, 0) = {25, 1, 255};  // 101/4 = 25.25, 5/4 = 1.25, 1018/4 = 254.5 rounds up
    reference[1].at(1, 0) = {101, 8, 1};   // 100.5, 7.5 and 0.5 round up
    AssemblingRgbSink sink(reference, 2, 2, grey);
    RgbPyramidBuilder builder({3, 2, 2, 2}, sink, pool, grey);
    ASSERT_EQ(builder.level_count(), 2);
    builder.feed(image.view());
    EXPECT_TRUE(sink.levels[0] == reference[0]);
    EXPECT_TRUE(sink.levels[1] == reference[1]);
    EXPECT_EQ(sink.next[0], 2);
    EXPECT_EQ(sink.next[1], 1);
}

}  // namespace
}  // namespace scalestain
