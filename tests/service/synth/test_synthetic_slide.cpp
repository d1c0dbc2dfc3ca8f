#include "service/synth/synthetic_slide.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "pipeline/base/error.hpp"
#include "error_code.hpp"

// Counts heap bytes requested by this program, to show that render() memory follows the tile, not the
// slide.
namespace {
std::atomic<std::size_t> g_allocated_bytes{0};
}

// Out of line so that the compiler never pairs the inlined free() with operator new and warns.
[[gnu::noinline]] void* operator new(std::size_t size) {
    g_allocated_bytes.fetch_add(size, std::memory_order_relaxed);
    if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
    throw std::bad_alloc();
}
[[gnu::noinline]] void operator delete(void* p) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace scalestain {
namespace {

using Vec3 = std::array<double, 3>;

Vec3 unit(const OdVector& v) {
    const double n = std::sqrt(double(v[0]) * v[0] + double(v[1]) * v[1] + double(v[2]) * v[2]);
    return {v[0] / n, v[1] / n, v[2] / n};
}

// Colour deconvolution written independently of the generator: OD = -log10(I / 255) per channel, then
// concentrations = OD * M^-1 where M's rows are the hematoxylin, DAB and residual (cross product) vectors.
class Deconvolver {
public:
    Deconvolver(const OdVector& hematoxylin, const OdVector& dab) {
        const Vec3 h = unit(hematoxylin), d = unit(dab);
        Vec3 r{h[1] * d[2] - h[2] * d[1], h[2] * d[0] - h[0] * d[2], h[0] * d[1] - h[1] * d[0]};
        const double rn = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
        for (double& c : r) c /= rn;
        const double m[3][3] = {{h[0], h[1], h[2]}, {d[0], d[1], d[2]}, {r[0], r[1], r[2]}};
        const double det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                           m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                           m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j) {
                // Cofactor of m[j][i] over the determinant: the inverse's entry (i, j).
                const int r0 = (j + 1) % 3, r1 = (j + 2) % 3, c0 = (i + 1) % 3, c1 = (i + 2) % 3;
                inv_[i][j] = (m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0]) / det;
            }
    }

    // {hematoxylin, dab, residual} concentrations of an 8-bit pixel.
    Vec3 operator()(Rgb8 p) const {
        const double od[3] = {optical_density(p.r), optical_density(p.g), optical_density(p.b)};
        Vec3 c{};
        for (int j = 0; j < 3; ++j)
            for (int i = 0; i < 3; ++i) c[std::size_t(j)] += od[i] * inv_[i][j];
        return c;
    }

private:
    static double optical_density(std::uint8_t v) { return -std::log10(std::max(1.0, double(v)) / 255.0); }
    double inv_[3][3];
};

SyntheticSlideParams busy_params(int width, int height, std::uint64_t seed) {
    SyntheticSlideParams p;
    p.width = width;
    p.height = height;
    p.seed = seed;
    p.dab_objects_per_megapixel = 300.0;
    p.tissue_fraction = 0.7;
    p.tissue_scale = 256;
    return p;
}

RgbImage render_tiled(const SyntheticSlide& slide, int tile_w, int tile_h, bool reverse) {
    RgbImage image(slide.width(), slide.height());
    std::vector<std::pair<int, int>> origins;
    for (int y = 0; y < slide.height(); y += tile_h)
        for (int x = 0; x < slide.width(); x += tile_w) origins.emplace_back(x, y);
    if (reverse) std::reverse(origins.begin(), origins.end());
    for (auto [x, y] : origins) {
        const int w = std::min(tile_w, slide.width() - x), h = std::min(tile_h, slide.height() - y);
        slide.render(x, y, image.view().sub(x, y, w, h));
    }
    return image;
}

RgbImage render_all(const SyntheticSlide& slide) {
    RgbImage image(slide.width(), slide.height());
    slide.render(0, 0, image.view());
    return image;
}

std::vector<DabObject> all_objects(const SyntheticSlide& slide) {
    std::vector<DabObject> objects;
    slide.for_each_object([&](const DabObject& o) { objects.push_back(o); });
    return objects;
}

TEST(SyntheticSlide, TilesOfAnySizeAndOrderAssembleToTheSameImage) {
    // 1300 x 900 is no multiple of any tile size; one call of 1.17 Mpixel is rendered in several bands.
    const SyntheticSlide slide(busy_params(1300, 900, 7));
    const RgbImage whole = render_all(slide);
    EXPECT_TRUE(render_tiled(slide, 256, 256, false) == whole);
    EXPECT_TRUE(render_tiled(slide, 512, 512, false) == whole);
    EXPECT_TRUE(render_tiled(slide, 100, 77, true) == whole);
    EXPECT_TRUE(render_tiled(slide, 1300, 1, true) == whole);
    // Objects cross tile borders: the equality above covers shared objects, not only empty tissue.
    EXPECT_GT(slide.objects_in(0, 0, 1300, 900).size(), 100u);
}

TEST(SyntheticSlide, ConcurrentRenderingMatchesSequentialRendering) {
    const SyntheticSlide slide(busy_params(1024, 768, 13));
    const RgbImage whole = render_all(slide);
    RgbImage shared(1024, 768);
    // Two threads take alternate 128-pixel tiles of one image.
    const auto worker = [&](int parity) {
        for (int y = 0; y < 768; y += 128)
            for (int x = 0; x < 1024; x += 128)
                if (((x + y) / 128) % 2 == parity) slide.render(x, y, shared.view().sub(x, y, 128, 128));
    };
    std::thread other(worker, 1);
    worker(0);
    other.join();
    EXPECT_TRUE(shared == whole);
}

TEST(SyntheticSlide, SameSeedGivesSamePixelsAndOtherSeedOthers) {
    const SyntheticSlide a(busy_params(2000, 2000, 5)), b(busy_params(2000, 2000, 5)), c(busy_params(2000, 2000, 6));
    RgbImage ta(512, 512), tb(512, 512), tc(512, 512);
    a.render(300, 200, ta.view());
    b.render(300, 200, tb.view());
    c.render(300, 200, tc.view());
    EXPECT_TRUE(ta == tb);
    int differing = 0;
    for (int y = 0; y < 512; ++y)
        for (int x = 0; x < 512; ++x) differing += !(ta.at(x, y) == tc.at(x, y));
    EXPECT_GT(differing, 512 * 512 / 2);
    EXPECT_NE(all_objects(a), all_objects(c));
    EXPECT_EQ(all_objects(a), all_objects(b));
}

class DeconvolutionAgreement : public ::testing::TestWithParam<std::pair<OdVector, OdVector>> {};

TEST_P(DeconvolutionAgreement, RenderedPixelsDeconvolveToTheGroundTruth) {
    SyntheticSlideParams p = busy_params(512, 512, 11);
    p.tissue_fraction = 1.0;
    p.hematoxylin_od = GetParam().first;
    p.dab_od = GetParam().second;
    const SyntheticSlide slide(p);
    const Deconvolver deconvolve(p.hematoxylin_od, p.dab_od);
    const RgbImage image = render_all(slide);
    int compared = 0, stained = 0;
    double worst_dab = 0.0, worst_hem = 0.0;
    for (int y = 0; y < 512; ++y)
        for (int x = 0; x < 512; ++x) {
            const Rgb8 px = image.at(x, y);
            // Dark pixels carry too few intensity levels for a meaningful OD.
            if (std::min({px.r, px.g, px.b}) < 30) continue;
            const StainConcentrations truth = slide.concentrations_at(x, y);
            const Vec3 c = deconvolve(px);
            worst_dab = std::max(worst_dab, std::abs(c[1] - truth.dab));
            worst_hem = std::max(worst_hem, std::abs(c[0] - truth.hematoxylin));
            ++compared;
            stained += truth.dab > 0.1f;
        }
    EXPECT_GT(compared, 512 * 512 * 9 / 10);
    EXPECT_GT(stained, 5000);  // the check covers DAB-stained pixels, not only counterstain
    EXPECT_LT(worst_dab, 0.08);
    EXPECT_LT(worst_hem, 0.08);
}

INSTANTIATE_TEST_SUITE_P(StainVectors, DeconvolutionAgreement,
                         ::testing::Values(std::pair{OdVector{0.650f, 0.704f, 0.286f},
                                                     OdVector{0.268f, 0.570f, 0.776f}},
                                           std::pair{OdVector{0.2f, 0.9f, 0.4f}, OdVector{0.05f, 0.25f, 0.95f}}));

TEST(SyntheticSlide, ReportedObjectsAreWhereTheDabIs) {
    SyntheticSlideParams p = busy_params(1024, 1024, 3);
    p.dab_objects_per_megapixel = 150.0;
    const SyntheticSlide slide(p);
    const Deconvolver deconvolve(p.hematoxylin_od, p.dab_od);
    const RgbImage image = render_all(slide);
    const std::vector<DabObject> objects = all_objects(slide);
    ASSERT_GT(objects.size(), 50u);

    for (const DabObject& o : objects) {
        EXPECT_TRUE(slide.in_tissue(o.x, o.y));
        EXPECT_GE(slide.concentrations_at(o.x, o.y).dab, o.peak_concentration * 0.9999f) << "object " << o.id;
        const Rgb8 px = image.at(o.x, o.y);
        if (std::min({px.r, px.g, px.b}) >= 30)
            EXPECT_GT(deconvolve(px)[1], 0.8 * o.peak_concentration) << "object " << o.id;
        else  // too dark to deconvolve: only a strong stain gets there
            EXPECT_GT(o.peak_concentration, 0.6f) << "object " << o.id;
    }

    // Away from every object the DAB ground truth is exactly 0 and the pixels deconvolve to almost no DAB.
    std::vector<char> near(std::size_t(1024) * 1024, 0);
    for (const DabObject& o : objects) {
        const int r = int(o.radius) + 1;
        for (int y = std::max(0, o.y - r); y <= std::min(1023, o.y + r); ++y)
            for (int x = std::max(0, o.x - r); x <= std::min(1023, o.x + r); ++x) near[std::size_t(y) * 1024 + x] = 1;
    }
    int far_pixels = 0;
    for (int y = 0; y < 1024; y += 3)
        for (int x = 0; x < 1024; x += 3) {
            if (near[std::size_t(y) * 1024 + x]) continue;
            ++far_pixels;
            ASSERT_EQ(slide.concentrations_at(x, y).dab, 0.0f) << x << "," << y;
            const Rgb8 px = image.at(x, y);
            if (std::min({px.r, px.g, px.b}) >= 30) {
                ASSERT_LT(std::abs(deconvolve(px)[1]), 0.06) << x << "," << y;
            }
        }
    EXPECT_GT(far_pixels, 50000);
}

TEST(SyntheticSlide, IsolatedObjectsHaveTheDocumentedProfile) {
    SyntheticSlideParams p = busy_params(1024, 1024, 17);
    p.tissue_fraction = 1.0;
    const SyntheticSlide slide(p);
    const std::vector<DabObject> objects = all_objects(slide);
    int checked = 0;
    for (const DabObject& o : objects) {
        // No other object reaches the square checked around this one.
        const bool isolated = std::none_of(objects.begin(), objects.end(), [&](const DabObject& other) {
            return other.id != o.id && std::hypot(double(other.x - o.x), double(other.y - o.y)) <
                                           std::sqrt(2.0) * (o.radius + 1.0) + other.radius;
        });
        if (!isolated) continue;
        ++checked;
        EXPECT_LE(o.minor_radius, o.radius);
        EXPECT_GE(o.minor_radius, o.radius / 1.6f - 1e-4f);
        const int r = int(o.radius) + 1;
        for (int y = std::max(0, o.y - r); y <= std::min(1023, o.y + r); ++y)
            for (int x = std::max(0, o.x - r); x <= std::min(1023, o.x + r); ++x) {
                const double du = x - o.x, dv = y - o.y;
                const double u = (du * std::cos(o.angle) + dv * std::sin(o.angle)) / o.radius;
                const double v = (dv * std::cos(o.angle) - du * std::sin(o.angle)) / o.minor_radius;
                const double rho = std::sqrt(u * u + v * v);
                const double expected = rho < 1.0 ? o.peak_concentration * std::min(1.0, (1.0 - rho) / 0.35) : 0.0;
                ASSERT_NEAR(slide.concentrations_at(x, y).dab, expected, 1e-3)
                    << "object " << o.id << " at " << x << "," << y;
            }
    }
    EXPECT_GT(checked, 50);
}

TEST(SyntheticSlide, ObjectCountMatchesDensityOverAllTissue) {
    SyntheticSlideParams p;
    p.width = 8192;
    p.height = 8192;
    p.seed = 21;
    p.dab_objects_per_megapixel = 25.0;
    p.tissue_fraction = 1.0;
    const SyntheticSlide slide(p);
    std::size_t count = 0;
    slide.for_each_object([&](const DabObject&) { ++count; });
    const double expected = 25.0 * 8192.0 * 8192.0 / 1e6;  // Poisson: sd = sqrt(mean), about 41
    EXPECT_NEAR(double(count), expected, 4.5 * std::sqrt(expected));
}

TEST(SyntheticSlide, ObjectCountFollowsTissueArea) {
    SyntheticSlideParams p;
    p.width = 8192;
    p.height = 8192;
    p.seed = 22;
    p.dab_objects_per_megapixel = 60.0;
    p.tissue_fraction = 0.5;
    p.tissue_scale = 512;
    const SyntheticSlide slide(p);
    std::size_t tissue_samples = 0, samples = 0;
    for (int y = 2; y < p.height; y += 8)
        for (int x = 2; x < p.width; x += 8, ++samples) tissue_samples += slide.in_tissue(x, y);
    const double tissue_pixels = double(tissue_samples) / double(samples) * 8192.0 * 8192.0;
    std::size_t count = 0;
    slide.for_each_object([&](const DabObject& o) {
        ++count;
        EXPECT_TRUE(slide.in_tissue(o.x, o.y));
    });
    const double expected = 60.0 * tissue_pixels / 1e6;
    EXPECT_GT(expected, 1000.0);
    EXPECT_NEAR(double(count), expected, 5.0 * std::sqrt(expected));
}

TEST(SyntheticSlide, TissueCoversTheRequestedFraction) {
    for (double fraction : {0.3, 0.7}) {
        SyntheticSlideParams p;
        p.width = 16384;
        p.height = 16384;
        p.seed = 9;
        p.tissue_fraction = fraction;
        p.tissue_scale = 256;
        const SyntheticSlide slide(p);
        std::size_t inside = 0, samples = 0;
        for (int y = 5; y < p.height; y += 16)
            for (int x = 5; x < p.width; x += 16, ++samples) inside += slide.in_tissue(x, y);
        EXPECT_NEAR(double(inside) / double(samples), fraction, 0.05) << "requested " << fraction;
    }
}

TEST(SyntheticSlide, GlassIsNearWhiteAndTissueIsNot) {
    SyntheticSlideParams glass;
    glass.width = 600;
    glass.height = 400;
    glass.tissue_fraction = 0.0;
    glass.dab_objects_per_megapixel = 1000.0;
    const SyntheticSlide empty(glass);
    const RgbImage blank = render_all(empty);
    double sum = 0.0;
    for (int y = 0; y < 400; ++y)
        for (int x = 0; x < 600; ++x) {
            const Rgb8 px = blank.at(x, y);
            ASSERT_GE(std::min({px.r, px.g, px.b}), 252) << x << "," << y;  // 255 - noise amplitude - rounding
            sum += px.r + px.g + px.b;
        }
    EXPECT_GT(sum / (3.0 * 600 * 400), 253.5);
    EXPECT_TRUE(empty.objects_in(0, 0, 600, 400).empty());

    // On a mixed slide, pixels with no stain are glass-white and tissue is visibly darker.
    const SyntheticSlide mixed(busy_params(1024, 1024, 4));
    const RgbImage image = render_all(mixed);
    int glass_pixels = 0, tissue_pixels = 0;
    double tissue_red = 0.0;
    for (int y = 0; y < 1024; y += 2)
        for (int x = 0; x < 1024; x += 2) {
            const StainConcentrations c = mixed.concentrations_at(x, y);
            const Rgb8 px = image.at(x, y);
            if (c.hematoxylin == 0.0f && c.dab == 0.0f) {
                ++glass_pixels;
                ASSERT_GE(std::min({px.r, px.g, px.b}), 252) << x << "," << y;
            } else if (mixed.in_tissue(x, y)) {
                ++tissue_pixels;
                tissue_red += px.r;
            }
        }
    ASSERT_GT(glass_pixels, 1000);
    ASSERT_GT(tissue_pixels, 1000);
    // The counterstain alone gives 255 * 10^-(0.12 * 0.65) = 213 in red.
    EXPECT_LT(tissue_red / tissue_pixels, 225.0);
}

TEST(SyntheticSlide, PixelsPastTheSlideEdgeAreWhite) {
    const SyntheticSlide slide(busy_params(1000, 700, 8));
    const RgbImage whole = render_all(slide);
    RgbImage tile(256, 256, Rgb8{1, 2, 3});
    slide.render(900, 600, tile.view());
    for (int y = 0; y < 256; ++y)
        for (int x = 0; x < 256; ++x) {
            const Rgb8 expected = (900 + x < 1000 && 600 + y < 700) ? whole.at(900 + x, 600 + y) : Rgb8{255, 255, 255};
            ASSERT_EQ(tile.at(x, y), expected) << x << "," << y;
        }
    RgbImage outside(64, 64, Rgb8{1, 2, 3});
    slide.render(-100, -100, outside.view());
    EXPECT_TRUE(outside == RgbImage(64, 64, Rgb8{255, 255, 255}));
    slide.render(-32, -32, outside.view());
    EXPECT_EQ(outside.at(31, 31), (Rgb8{255, 255, 255}));
    EXPECT_EQ(outside.at(32, 32), whole.at(0, 0));
}

TEST(SyntheticSlide, ObjectQueriesAgreeWithTheEnumeration) {
    const SyntheticSlide slide(busy_params(1100, 1000, 12));
    const std::vector<DabObject> objects = all_objects(slide);
    ASSERT_GT(objects.size(), 100u);
    for (std::size_t i = 1; i < objects.size(); ++i) EXPECT_LT(objects[i - 1].id, objects[i].id);

    // Tiles partition the objects by centre.
    std::vector<DabObject> by_tiles;
    for (int y = 0; y < 1000; y += 256)
        for (int x = 0; x < 1100; x += 256)
            for (const DabObject& o : slide.objects_in(x, y, 256, 256, ObjectSelection::CentreInside))
                by_tiles.push_back(o);
    std::sort(by_tiles.begin(), by_tiles.end(), [](const DabObject& a, const DabObject& b) { return a.id < b.id; });
    EXPECT_EQ(by_tiles, objects);
    EXPECT_EQ(slide.objects_in(-50, -50, 2000, 2000, ObjectSelection::CentreInside), objects);

    // Row ranges split the enumeration.
    std::vector<DabObject> by_rows;
    slide.for_each_object(0, 2, [&](const DabObject& o) { by_rows.push_back(o); });
    slide.for_each_object(2, slide.cell_rows(), [&](const DabObject& o) { by_rows.push_back(o); });
    EXPECT_EQ(by_rows, objects);

    // Every DAB pixel of a tile belongs to an object reported as overlapping it, and no object is reported
    // whose disc misses the tile.
    const int tx = 300, ty = 250, tw = 200, th = 180;
    const std::vector<DabObject> overlapping = slide.objects_in(tx, ty, tw, th);
    ASSERT_FALSE(overlapping.empty());
    for (int y = ty; y < ty + th; ++y)
        for (int x = tx; x < tx + tw; ++x) {
            if (slide.concentrations_at(x, y).dab == 0.0f) continue;
            const bool covered = std::any_of(overlapping.begin(), overlapping.end(), [&](const DabObject& o) {
                return std::hypot(double(x - o.x), double(y - o.y)) <= o.radius;
            });
            ASSERT_TRUE(covered) << x << "," << y;
        }
    for (const DabObject& o : overlapping) {
        const double dx = std::max({tx - o.x, 0, o.x - (tx + tw - 1)});
        const double dy = std::max({ty - o.y, 0, o.y - (ty + th - 1)});
        EXPECT_LE(std::hypot(dx, dy), o.radius);
    }
}

TEST(SyntheticSlide, HugeSlideRendersItsFarCornerWithTileSizedMemory) {
    SyntheticSlideParams small_params = busy_params(1000, 1000, 31);
    SyntheticSlideParams huge_params = busy_params(50000, 50000, 31);

    std::size_t before = g_allocated_bytes.load();
    const SyntheticSlide huge(huge_params);
    const std::size_t construction = g_allocated_bytes.load() - before;
    EXPECT_LT(construction, std::size_t(1) << 20);  // a constant-size calibration buffer, nothing per cell

    RgbImage tile(256, 256);
    before = g_allocated_bytes.load();
    huge.render(49744, 49744, tile.view());
    const std::size_t huge_render = g_allocated_bytes.load() - before;

    const SyntheticSlide small(small_params);
    RgbImage small_tile(256, 256);
    before = g_allocated_bytes.load();
    small.render(744, 744, small_tile.view());
    const std::size_t small_render = g_allocated_bytes.load() - before;
    EXPECT_LT(huge_render, std::size_t(4) << 20);
    EXPECT_LT(huge_render, 2 * small_render + 65536);

    // The corner tile is real slide content, consistent with a smaller tile at the same place.
    RgbImage corner(100, 100);
    huge.render(49900, 49900, corner.view());
    EXPECT_TRUE(corner == [&] {
        RgbImage part(100, 100);
        copy_pixels<Rgb8>(tile.view().sub(156, 156, 100, 100), part.view());
        return part;
    }());
    EXPECT_EQ(huge.cell_columns(), 196);
    EXPECT_FALSE(huge.objects_in(40000, 40000, 10000, 10000).empty());
}

TEST(SyntheticSlide, RejectsParametersOutOfRange) {
    const auto expect_invalid = [](SyntheticSlideParams p, const std::string& name) {
        {
            const test::ThrownError e = test::error_of([&] { SyntheticSlide slide(p); });
            EXPECT_EQ(e.code, ErrorCode::InvalidArgument);
            EXPECT_NE(e.message.find(name), std::string::npos) << e.message;
        }
    };
    SyntheticSlideParams p;
    p.width = 0;
    expect_invalid(p, "width");
    p = {};
    p.dab_max_radius = 2.0f;  // below the minimum radius
    expect_invalid(p, "dab_max_radius");
    p = {};
    p.tissue_fraction = 1.5;
    expect_invalid(p, "tissue_fraction");
    p = {};
    p.dab_od = {0.0f, 0.0f, 0.0f};
    expect_invalid(p, "dab_od");
    p = {};
    p.hematoxylin_od = {0.5f, -0.1f, 0.3f};
    expect_invalid(p, "hematoxylin_od");
    p = {};
    p.dab_objects_per_megapixel = std::nan("");
    expect_invalid(p, "dab_objects_per_megapixel");

    const SyntheticSlide slide(SyntheticSlideParams{});
    EXPECT_THROW(slide.concentrations_at(1024, 0), Error);
    EXPECT_THROW(slide.objects_in(0, 0, -1, 5), Error);
    EXPECT_THROW(slide.for_each_object(0, slide.cell_rows() + 1, [](const DabObject&) {}), Error);
}

}  // namespace
}  // namespace scalestain
