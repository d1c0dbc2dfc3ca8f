#include "pipeline/importance_gate.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <vector>

#include "naive_pyramid.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

using testing::AssemblingSink;
using testing::expected_level_sizes;
using testing::naive_max_pyramid;
using testing::sizes_of;

const ImportanceRange kRange{};  // od_background 0.17, od_full 1.2

GateLevels median_levels(int size = 3) { return gate_levels({GateKind::Median, size, 0.07}, kRange); }

// The gate written as its definition: sort the neighbourhood (0 beyond the image) and compare the median.
GrayImage naive_gate(const GrayImage& m, const GateLevels& levels) {
    const int r = levels.halo;
    GrayImage out(m.width(), m.height());
    std::vector<std::uint8_t> nb;
    for (int y = 0; y < m.height(); ++y)
        for (int x = 0; x < m.width(); ++x) {
            nb.clear();
            for (int dy = -r; dy <= r; ++dy)
                for (int dx = -r; dx <= r; ++dx) {
                    const int xx = x + dx, yy = y + dy;
                    nb.push_back(xx >= 0 && yy >= 0 && xx < m.width() && yy < m.height() ? m.at(xx, yy) : 0);
                }
            std::nth_element(nb.begin(), nb.begin() + std::ptrdiff_t(nb.size() / 2), nb.end());
            const bool keep = m.at(x, y) >= levels.strong || nb[nb.size() / 2] > 0;
            out.at(x, y) = keep ? m.at(x, y) : 0;
        }
    return out;
}

// Faint discs (values 1..17, below the strong level) and strong ones on speckle of every value.
GrayImage blobs_and_speckle(int width, int height, std::mt19937& rng) {
    GrayImage m = testing::random_gray(width, height, 0.08, rng);
    std::uniform_int_distribution<int> px(0, width - 1), py(0, height - 1), faint(1, 17), radius(2, 5);
    for (int i = 0; i < width * height / 300; ++i) {
        const int cx = px(rng), cy = py(rng), rr = radius(rng);
        for (int y = std::max(0, cy - rr); y < std::min(height, cy + rr + 1); ++y)
            for (int x = std::max(0, cx - rr); x < std::min(width, cx + rr + 1); ++x)
                if ((x - cx) * (x - cx) + (y - cy) * (y - cy) <= rr * rr) m.at(x, y) = std::uint8_t(faint(rng));
    }
    return m;
}

TEST(ImportanceGate, LevelsFollowTheRange) {
    const GateLevels l = median_levels();
    EXPECT_EQ(l.halo, 1);
    EXPECT_EQ(l.majority, 5);
    // 255 * (0.17 - 0.07) / (1.2 - 0.07) = 22.57
    EXPECT_EQ(l.strong, 23);
    EXPECT_EQ(gate_levels({}, kRange).strong, 18);  // the default floor 0.09: 255 * 0.08 / 1.11 = 18.38
    EXPECT_EQ(median_levels(5).majority, 13);
    EXPECT_EQ(gate_levels({GateKind::None, 0, -1.0}, kRange).halo, 0);
    EXPECT_EQ(gated_range({}, kRange), (ImportanceRange{0.09, 1.2}));
    EXPECT_EQ(gated_range({GateKind::None, 3, 0.07}, kRange), kRange);
}

TEST(ImportanceGate, RejectsBadParameters) {
    for (const ImportanceGate& g :
         {ImportanceGate{GateKind::Median, 4, 0.07}, ImportanceGate{GateKind::Median, 1, 0.07},
          ImportanceGate{GateKind::Median, 11, 0.07}, ImportanceGate{GateKind::Median, 3, 0.17},
          ImportanceGate{GateKind::Median, 3, -0.01}})
        EXPECT_THROW(gate_levels(g, kRange), Error);
    EXPECT_EQ(parse_gate_kind("median"), GateKind::Median);
    EXPECT_EQ(parse_gate_kind("none"), GateKind::None);
    EXPECT_FALSE(parse_gate_kind("Median"));
    EXPECT_EQ(gate_kind_name(GateKind::Median), "median");
}

TEST(ImportanceGate, KeepsCoherentFaintStainAndStrongSpecksDropsFaintSpecks) {
    GrayImage m(12, 12);
    for (int y = 2; y < 6; ++y)
        for (int x = 2; x < 6; ++x) m.at(x, y) = 3;  // faint 4x4 nucleus
    m.at(9, 9) = 10;                                 // faint speck
    m.at(9, 2) = 200;                                // strong speck
    const GrayImage out = apply_gate(m.view(), median_levels());
    // A median erodes corners: a corner pixel sees 4 of 9 non-zero, every other pixel at least 6.
    for (int y = 2; y < 6; ++y)
        for (int x = 2; x < 6; ++x) {
            const bool corner = (x == 2 || x == 5) && (y == 2 || y == 5);
            EXPECT_EQ(out.at(x, y), corner ? 0 : 3) << x << "," << y;
        }
    EXPECT_EQ(out.at(9, 9), 0);
    EXPECT_EQ(out.at(9, 2), 200);
    EXPECT_EQ(out.at(0, 0), 0);
}

TEST(ImportanceGate, EqualsTheSortedMedianDefinition) {
    std::mt19937 rng(7);
    for (int size : {3, 5, 9}) {
        const GrayImage m = blobs_and_speckle(61, 47, rng);
        const GrayImage got = apply_gate(m.view(), median_levels(size));
        const GrayImage want = naive_gate(m, median_levels(size));
        ASSERT_TRUE(std::equal(got.view().data(), got.view().data() + got.view().pixel_count(), want.view().data()))
            << "size " << size;
    }
}

TEST(ImportanceGate, RejectsAnInputThatDoesNotFrameTheOutput) {
    GrayImage in(10, 10), out(8, 9);
    EXPECT_THROW(apply_gate(in.view(), out.view(), median_levels()), Error);
}

// The streamed map does not depend on the tile size, the chunking or the thread count: every level equals
// the whole-image gate max-subsampled, byte for byte.
TEST(GatedMapFeeder, MapIndependentOfTilesChunksAndThreads) {
    std::mt19937 rng(11);
    const int width = 203, height = 157;
    const GrayImage premap = blobs_and_speckle(width, height, rng);
    for (int size : {3, 5}) {
        const GateLevels levels = median_levels(size);
        const GrayImage gated = apply_gate(premap.view(), levels);
        struct Case {
            int tile_w, tile_h, alignment;
        };
        for (const Case c : {Case{16, 16, 0}, Case{64, 2, 0}, Case{50, 8, 7}, Case{256, 256, 0}, Case{33, 4, 100}})
            for (unsigned threads : {1u, 2u, 4u}) {
                SCOPED_TRACE(
                    ::testing::PrintToString(std::vector<int>{size, c.tile_w, c.tile_h, c.alignment, int(threads)}));
                const auto reference =
                    naive_max_pyramid(gated, int(expected_level_sizes(width, height, c.tile_w, c.tile_h).size()));
                AssemblingSink sink(sizes_of(reference), c.tile_w, c.tile_h);
                ThreadPool pool(threads);
                PyramidBuilder builder({width, height, c.tile_w, c.tile_h}, sink, pool);
                GatedMapFeeder feeder(builder, pool, levels, width, height, c.alignment);
                std::vector<int> produced(std::size_t(height), 0);
                int expected_y = 0;
                while (!builder.complete()) {
                    const int h = builder.next_strip_height();
                    EXPECT_EQ(feeder.feed_next([&](int x, int y, GrayView out) {
                        for (int r = 0; r < out.height(); ++r) {
                            std::copy_n(premap.view().row(y + r) + x, out.width(), out.row(r));
                            if (x == 0) ++produced[std::size_t(y + r)];
                        }
                    }),
                              expected_y);
                    expected_y += h;
                }
                EXPECT_TRUE(std::all_of(produced.begin(), produced.end(), [](int n) { return n == 1; }));
                ASSERT_EQ(sink.levels.size(), reference.size());
                for (std::size_t l = 0; l < reference.size(); ++l)
                    ASSERT_TRUE(std::equal(sink.levels[l].view().data(),
                                           sink.levels[l].view().data() + sink.levels[l].view().pixel_count(),
                                           reference[l].view().data()))
                        << "level " << l;
                EXPECT_THROW(feeder.feed_next([](int, int, GrayView) {}), Error);
            }
    }
}

}  // namespace
}  // namespace scalestain
