// The streaming builder against repeated whole-image max subsampling (written out pixel by pixel in
// naive_pyramid.hpp) on random images of odd sizes, for several tile shapes and thread counts, exact
// equality; plus tile geometry, ordering, the width-proportional memory bound and input validation.
#include <gtest/gtest.h>

#include <atomic>
#include <random>
#include <stdexcept>
#include <tuple>
#include <vector>

#include "naive_pyramid.hpp"
#include "pipeline/base/error.hpp"
#include "pipeline/pyramid_builder.hpp"
#include "error_code.hpp"

namespace scalestain {
namespace {

using testing::build_and_check;
using testing::random_gray;

struct CountingSink : TileSink {
    std::vector<PyramidTile> tiles;  // geometry only: pixel views die after the call
    void write_tile(const PyramidTile& t) override {
        tiles.push_back({t.level, t.column, t.row, t.valid_width, t.valid_height, {}});
    }
};

void expect_invalid_argument(const std::function<void()>& fn) {
    EXPECT_EQ(test::code_of([&] { fn(); }), ErrorCode::InvalidArgument);
}

TEST(PyramidBuilder, MatchesWholeImageSubsamplingForAnyTilingAndThreadCount) {
    const std::tuple<int, int> sizes[] = {{1, 1}, {1, 37}, {37, 1}, {5, 4}, {97, 61}, {200, 333}, {513, 129}};
    const std::tuple<int, int> tiles[] = {{2, 2}, {3, 4}, {16, 8}, {64, 32}, {7, 10}};
    std::mt19937 rng(42);
    for (unsigned threads : {1u, 2u, 4u}) {
        ThreadPool pool(threads);
        for (auto [w, h] : sizes) {
            const GrayImage image = random_gray(w, h, 0.05, rng);
            for (auto [tw, th] : tiles) {
                SCOPED_TRACE(::testing::Message()
                             << w << "x" << h << " tiles " << tw << "x" << th << ", " << threads << " threads");
                build_and_check(image, tw, th, pool);
                if (::testing::Test::HasFailure()) return;
            }
        }
    }
}

TEST(PyramidBuilder, DenseImagesToo) {
    std::mt19937 rng(7);
    ThreadPool pool(3);
    build_and_check(random_gray(301, 211, 1.0, rng), 32, 16, pool);
}

TEST(PyramidBuilder, FeedsRgbThroughTheTransform) {
    std::mt19937 rng(9);
    RgbImage rgb(123, 45);
    for (int i = 0; i < rgb.width() * rgb.height(); ++i)
        rgb.data()[i] = {std::uint8_t(rng()), std::uint8_t(rng()), std::uint8_t(rng())};
    GrayImage expected_start(rgb.width(), rgb.height());
    for (int y = 0; y < rgb.height(); ++y)
        for (int x = 0; x < rgb.width(); ++x) expected_start.at(x, y) = rgb.at(x, y).g;
    const auto reference = testing::naive_max_pyramid(expected_start, 4);  // 123, 62, 31, 16 fits 16

    ThreadPool pool(4);
    testing::AssemblingSink sink(testing::sizes_of(reference), 16, 16);
    PyramidBuilder builder({rgb.width(), rgb.height(), 16, 16}, sink, pool);
    ASSERT_EQ(builder.level_count(), 4);
    const auto green = [](ConstRgbView in, GrayView out) {
        ASSERT_EQ(in.width(), out.width());
        ASSERT_EQ(in.height(), out.height());
        for (int y = 0; y < in.height(); ++y)
            for (int x = 0; x < in.width(); ++x) out.at(x, y) = in.at(x, y).g;
    };
    for (int y = 0; y < rgb.height(); y += 16) {
        builder.feed_rgb(rgb.view().sub(0, y, rgb.width(), std::min(16, rgb.height() - y)), green);
    }
    EXPECT_TRUE(builder.complete());
    for (std::size_t l = 0; l < reference.size(); ++l) EXPECT_TRUE(sink.levels[l] == reference[l]) << "level " << l;
}

TEST(PyramidBuilder, ProducedStripsEqualFedOnes) {
    // A producer that writes each column chunk from a known image gives the same pyramid as feed(), and
    // its chunks tile every strip exactly once (counted per pixel).
    std::mt19937 rng(11);
    GrayImage image(203, 70);
    for (int i = 0; i < image.width() * image.height(); ++i) image.data()[i] = std::uint8_t(rng() % 7 == 0 ? rng() : 0);
    const auto reference = testing::naive_max_pyramid(image, 5);  // 203, 102, 51, 26, 13 fits 16

    ThreadPool pool(3);
    testing::AssemblingSink sink(testing::sizes_of(reference), 16, 16);
    PyramidBuilder builder({image.width(), image.height(), 16, 16}, sink, pool);
    ASSERT_EQ(builder.level_count(), 5);
    std::vector<std::atomic<int>> written(std::size_t(image.width() * image.height()));
    for (int y = 0; !builder.complete(); y += 16) {
        const int h = builder.next_strip_height();
        builder.feed_produced([&](int x, GrayView out) {
            ASSERT_EQ(x % 16, 0);
            ASSERT_EQ(out.height(), h);
            ASSERT_LE(x + out.width(), image.width());
            for (int r = 0; r < h; ++r)
                for (int c = 0; c < out.width(); ++c) {
                    out.at(c, r) = image.at(x + c, y + r);
                    ++written[std::size_t((y + r) * image.width() + x + c)];
                }
        });
    }
    for (const auto& n : written) ASSERT_EQ(n.load(), 1);
    for (std::size_t l = 0; l < reference.size(); ++l) EXPECT_TRUE(sink.levels[l] == reference[l]) << "level " << l;
}

TEST(PyramidBuilder, ProducedChunksFollowTheSourceTilesWhenTheyCan) {
    // 16 px pyramid tiles over 40 px source tiles: chunks start on multiples of 80 (both), which leave
    // two chunks per thread on a 700 px strip; with 17 px source tiles the common multiple (272) would
    // not, so chunks start on 16 px tiles only. The pyramid is the same either way.
    std::mt19937 rng(5);
    GrayImage image(700, 40);
    for (int i = 0; i < image.width() * image.height(); ++i) image.data()[i] = std::uint8_t(rng());
    const auto reference = testing::naive_max_pyramid(image, 7);  // 700 .. 11 fits 16
    for (const auto& [alignment, step] : {std::pair{40, 80}, std::pair{17, 16}, std::pair{0, 16}}) {
        ThreadPool pool(2);
        testing::AssemblingSink sink(testing::sizes_of(reference), 16, 16);
        PyramidBuilder builder({image.width(), image.height(), 16, 16}, sink, pool);
        ASSERT_EQ(builder.level_count(), 7);
        std::atomic<int> misaligned{0}, chunks{0};
        for (int y = 0; !builder.complete(); y += 16) {
            const int h = builder.next_strip_height();
            builder.feed_produced(
                [&](int x, GrayView out) {
                    ++chunks;
                    if (x % step != 0) ++misaligned;
                    for (int r = 0; r < h; ++r)
                        for (int c = 0; c < out.width(); ++c) out.at(c, r) = image.at(x + c, y + r);
                },
                alignment);
        }
        EXPECT_EQ(misaligned.load(), 0) << "alignment " << alignment;
        EXPECT_GE(chunks.load(), 3 * 4) << "alignment " << alignment;  // three strips, two chunks per thread
        for (std::size_t l = 0; l < reference.size(); ++l)
            EXPECT_TRUE(sink.levels[l] == reference[l]) << "alignment " << alignment << ", level " << l;
    }
}

TEST(PyramidBuilder, TilesOfALevelFollowTheTilesTheyCover) {
    ThreadPool pool(2);
    CountingSink sink;
    PyramidBuilder builder({40, 40, 8, 4}, sink, pool);  // 40, 20, 10, 5, 3: the first to fit in 8x4
    ASSERT_EQ(builder.level_count(), 5);
    const GrayImage image(40, 40, 1);
    for (int y = 0; y < 40; y += 4) builder.feed(image.view().sub(0, y, 40, 4));
    // Each level's tile (c, r) covers level-below rows up to 2 * (r + 1) * 4 - 1, which must have been sent.
    std::vector<int> rows_sent(5, 0);
    for (const PyramidTile& t : sink.tiles) {
        if (t.level > 0) {
            const int needed = std::min(2 * (t.row * 4 + t.valid_height), builder.level_size(t.level - 1).height);
            EXPECT_GE(rows_sent[std::size_t(t.level - 1)], needed) << "level " << t.level << " row " << t.row;
        }
        if (t.column == (builder.level_size(t.level).width + 7) / 8 - 1)
            rows_sent[std::size_t(t.level)] += t.valid_height;
    }
    EXPECT_EQ(rows_sent, (std::vector<int>{40, 20, 10, 5, 3}));
}

TEST(PyramidBuilder, CanLeaveOutTheStartLevelAndStopEarly) {
    ThreadPool pool(2);
    CountingSink sink;
    PyramidBuilderOptions options{100, 60, 16, 16};
    options.emit_start_level = false;
    options.level_count = 2;
    PyramidBuilder builder(options, sink, pool);
    ASSERT_EQ(builder.level_count(), 2);
    const GrayImage image(100, 60, 5);
    for (int y = 0; y < 60; y += 16) builder.feed(image.view().sub(0, y, 100, std::min(16, 60 - y)));
    ASSERT_EQ(sink.tiles.size(), 8u);  // level 1 is 50x30: 4 x 2 tiles
    for (const PyramidTile& t : sink.tiles) EXPECT_EQ(t.level, 1);
    EXPECT_EQ(sink.tiles.back().valid_width, 2);
    EXPECT_EQ(sink.tiles.back().valid_height, 14);
}

TEST(PyramidBuilder, MemoryGrowsWithWidthNotHeight) {
    ThreadPool pool(2);
    CountingSink sink_short, sink_tall;
    PyramidBuilder short_builder({300, 64, 32, 16}, sink_short, pool);
    PyramidBuilder tall_builder({300, 20000, 32, 16}, sink_tall, pool);
    // One padded strip per level: 320, 160, 96, 64, 32, ... columns of 16 rows.
    EXPECT_LE(tall_builder.bytes_held(), std::size_t(16) * (2 * 320 + 32 * std::size_t(tall_builder.level_count())));
    EXPECT_LT(tall_builder.bytes_held(), std::size_t(300) * 20000 / 100);
    // Every level past the short image's last holds one tile-width strip at most.
    EXPECT_LE(tall_builder.bytes_held() - short_builder.bytes_held(),
              std::size_t(32 * 16) * std::size_t(tall_builder.level_count() - short_builder.level_count()));

    const std::size_t before = tall_builder.bytes_held();
    std::mt19937 rng(3);
    const GrayImage strip = random_gray(300, 16, 0.1, rng);
    for (int y = 0; y < 20000; y += 16) tall_builder.feed(strip.view());
    EXPECT_TRUE(tall_builder.complete());
    EXPECT_EQ(tall_builder.bytes_held(), before);
}

TEST(PyramidBuilder, RejectsInvalidOptions) {
    ThreadPool pool(1);
    CountingSink sink;
    expect_invalid_argument([&] { PyramidBuilder({0, 10, 16, 16}, sink, pool); });
    expect_invalid_argument([&] { PyramidBuilder({10, 10, 0, 16}, sink, pool); });
    expect_invalid_argument([&] { PyramidBuilder({10, 10, 16, 15}, sink, pool); });
    expect_invalid_argument([&] { PyramidBuilder({10, 10, 16, 16, true, -1}, sink, pool); });
    PyramidBuilder builder({10, 10, 4, 4}, sink, pool);  // 10, 5, 3
    EXPECT_EQ(builder.level_size(2).width, 3);
    expect_invalid_argument([&] { builder.level_size(3); });
    expect_invalid_argument([&] { builder.level_size(-1); });
}

TEST(PyramidBuilder, RejectsStripsOfTheWrongSizeAndFeedsAfterTheEnd) {
    ThreadPool pool(1);
    CountingSink sink;
    PyramidBuilder builder({20, 20, 8, 8}, sink, pool);
    const GrayImage image(21, 24);
    expect_invalid_argument([&] { builder.feed(image.view().sub(0, 0, 21, 8)); });  // too wide
    expect_invalid_argument([&] { builder.feed(image.view().sub(0, 0, 20, 6)); });  // too short
    builder.feed(image.view().sub(0, 0, 20, 8));
    builder.feed(image.view().sub(0, 8, 20, 8));
    EXPECT_EQ(builder.next_strip_height(), 4);
    expect_invalid_argument([&] { builder.feed(image.view().sub(0, 16, 20, 8)); });  // only 4 rows are left
    builder.feed(image.view().sub(0, 16, 20, 4));
    expect_invalid_argument([&] { builder.feed(image.view().sub(0, 16, 20, 4)); });
}

TEST(PyramidBuilder, SinkErrorsPropagateAndDisableTheBuilder) {
    struct FailingSink : TileSink {
        void write_tile(const PyramidTile&) override { throw std::runtime_error("disk full"); }
    } sink;
    ThreadPool pool(2);
    PyramidBuilder builder({20, 20, 8, 8}, sink, pool);
    const GrayImage image(20, 8);
    EXPECT_THROW(builder.feed(image.view()), std::runtime_error);
    expect_invalid_argument([&] { builder.feed(image.view()); });
}

}  // namespace
}  // namespace scalestain
