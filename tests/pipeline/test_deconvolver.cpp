#include "pipeline/deconvolver.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <random>
#include <string>

#include "pipeline/deconvolver_simd.hpp"
#include "pipeline/base/error.hpp"
#include "pipeline/importance_gate.hpp"
#include "pipeline/stain_presets.hpp"
#include "error_code.hpp"

namespace scalestain {
namespace {

const StainMatrix& h_dab() {
    // The hand-computed values below were worked out with the squares-rule third vector.
    static const StainMatrix m = preset_stain_matrix("H-DAB", ThirdVector::SquaresComplement);
    return m;
}

// The range the hand-computed values below were worked out with (a cut-off lower than the default 0.15,
// so that faint pixels give non-zero values to check).
constexpr ImportanceRange kLowCutOff{0.05, 1.2};

// The pixel a concentration `c` of a unit OD vector transmits: 255 * 10^(-c * od).
Rgb8 transmitted(const Vec3& od, double c) {
    auto t = [&](double x) { return std::uint8_t(std::lround(255.0 * std::pow(10.0, -c * x))); };
    return {t(od[0]), t(od[1]), t(od[2])};
}

TEST(Deconvolver, WhiteIsZero) {
    const Deconvolver dab(h_dab(), "dab");
    EXPECT_EQ(dab.importance({255, 255, 255}), 0);
    EXPECT_DOUBLE_EQ(dab.concentration({255, 255, 255}), 0.0);
    // Neutral grey glass (OD 0.049 per component) stays below od_background.
    EXPECT_EQ(dab.importance({210, 210, 210}), 0);
}

TEST(Deconvolver, PureDabIsHighAndPureHematoxylinIsZero) {
    const Deconvolver dab(h_dab(), "dab", kLowCutOff);
    // Unit DAB pixel (138,69,43): c = 0.99601 (numpy) -> 255 * (0.99601 - 0.05) / 1.15 = 209.77 -> 210.
    const Rgb8 dab_pixel = transmitted(h_dab().rows()[1], 1.0);
    EXPECT_EQ(dab_pixel, (Rgb8{138, 69, 43}));
    EXPECT_NEAR(dab.concentration(dab_pixel), 0.99601041, 1e-6);
    EXPECT_EQ(dab.importance(dab_pixel), 210);
    // Unit hematoxylin pixel (57,50,132): c_dab = 0.0020 (numpy), below od_background.
    const Rgb8 hem_pixel = transmitted(h_dab().rows()[0], 1.0);
    EXPECT_NEAR(dab.concentration(hem_pixel), 0.00199797, 1e-6);
    EXPECT_EQ(dab.importance(hem_pixel), 0);
    // And the hematoxylin channel sees the hematoxylin pixel.
    const Deconvolver hem(h_dab(), "Hematoxylin");
    EXPECT_GT(hem.importance(hem_pixel), 200);
}

TEST(Deconvolver, HandComputedIdentityMatrix) {
    // With unit stain vectors along R, G, B the concentration of channel 1 is od(G) itself.
    const StainMatrix rgb({{"r", {1, 0, 0}}, {"g", {0, 1, 0}}, {"b", {0, 0, 1}}});
    const Deconvolver g(rgb, 1, {0.05, 1.2});
    // od(100) = log10(2.55) = 0.406540; 255 * 0.356540 / 1.15 = 79.06 -> 79.
    EXPECT_EQ(g.importance({0, 100, 0}), 79);
    // od(200) = log10(1.275) = 0.105510; 255 * 0.055510 / 1.15 = 12.31 -> 12.
    EXPECT_EQ(g.importance({7, 200, 99}), 12);
    // od(10) = 1.40654 -> 300.8, saturates; od(0) is taken as od(1) = log10(255), saturates.
    EXPECT_EQ(g.importance({255, 10, 255}), 255);
    EXPECT_EQ(g.importance({255, 0, 255}), 255);
    EXPECT_NEAR(g.concentration({255, 0, 255}), std::log10(255.0), 1e-12);
    // od(240) = 0.026329 < 0.05 -> negative -> 0.
    EXPECT_EQ(g.importance({0, 240, 0}), 0);
}

TEST(Deconvolver, HandComputedHDabPixels) {
    // numpy: od = -log10(max(I,1)/255) @ inv(unit-row H-DAB matrix, squares-completed)[:, 1].
    const Deconvolver dab(h_dab(), "dab", kLowCutOff);
    EXPECT_EQ(dab.importance({120, 80, 60}), 141);   // c 0.688041, value 141.48
    EXPECT_EQ(dab.importance({200, 150, 120}), 83);  // c 0.423957, value 82.92
    EXPECT_EQ(dab.importance({90, 60, 140}), 30);    // c 0.187064, value 30.39
}

TEST(Deconvolver, DefaultCutOffDropsFaintBleedThrough) {
    // Identity matrix: the concentration of channel 1 is od(G). Default range 0.17 .. 1.2.
    const StainMatrix rgb({{"r", {1, 0, 0}}, {"g", {0, 1, 0}}, {"b", {0, 0, 1}}});
    const Deconvolver g(rgb, 1);
    EXPECT_DOUBLE_EQ(g.range().od_background, 0.17);
    EXPECT_DOUBLE_EQ(g.range().od_full, 1.2);
    // od(190) = 0.127795: bleed-through, 0 (the cut-off 0.05 gave 17).
    EXPECT_EQ(g.importance({0, 190, 0}), 0);
    EXPECT_EQ(Deconvolver(rgb, 1, kLowCutOff).importance({0, 190, 0}), 17);
    // od(180) = 0.151268, below the cut-off: 0; od(160) = 0.202488: 255 * 0.032488 / 1.03 = 8.04 -> 8.
    EXPECT_EQ(g.importance({0, 180, 0}), 0);
    EXPECT_EQ(g.importance({0, 160, 0}), 8);
    // od(110) = 0.365140: 255 * 0.195140 / 1.03 = 48.31 -> 48.
    EXPECT_EQ(g.importance({0, 110, 0}), 48);
}

TEST(Deconvolver, TablesFollowTheFormulaForEveryColour) {
    const Deconvolver dab(h_dab(), "dab");
    const ImportanceRange r = dab.range();
    long compared = 0;
    for (int R = 0; R < 256; ++R) {
        for (int G = 0; G < 256; ++G) {
            for (int B = 0; B < 256; ++B) {
                const Rgb8 p{std::uint8_t(R), std::uint8_t(G), std::uint8_t(B)};
                const double exact = 255.0 * (dab.concentration(p) - r.od_background) / (r.od_full - r.od_background);
                // Float tables may round the other way only at a hair's breadth from a .5 boundary.
                if (std::abs(exact - std::floor(exact) - 0.5) < 1e-3) continue;
                const double expected = std::clamp(std::round(exact), 0.0, 255.0);
                if (dab.importance(p) != expected) {
                    ADD_FAILURE() << "pixel " << R << "," << G << "," << B << ": " << int(dab.importance(p)) << " vs "
                                  << expected;
                    return;
                }
                ++compared;
            }
        }
    }
    EXPECT_GT(compared, 16'000'000);
}

TEST(Deconvolver, MonotoneInDabDensity) {
    const Deconvolver dab(h_dab(), "dab");
    const Vec3 d = h_dab().rows()[1];
    // A ramp of DAB over a fixed hematoxylin background, rendered to 8-bit pixels. Steps of 0.05 OD are
    // wider than the concentration error of rounding a pixel to 8 bits, so the map must rise at each step
    // until it saturates.
    int previous = -1;
    for (int step = 0; step <= 40; ++step) {
        const double c = step * 0.05;
        Vec3 od = h_dab().rows()[0];
        for (int k = 0; k < 3; ++k) od[k] = 0.3 * od[k] + c * d[k];
        const int v = dab.importance(transmitted(od, 1.0));
        if (previous > 0 && previous < 255) {
            EXPECT_GT(v, previous) << "DAB OD " << c;
        }
        EXPECT_GE(v, previous) << "DAB OD " << c;
        previous = v;
    }
    EXPECT_EQ(previous, 255);
    // Darkening G or B (the components DAB absorbs most, positive weights in its column) never lowers it.
    for (int v = 0; v < 255; ++v) {
        EXPECT_GE(dab.importance({120, std::uint8_t(v), 90}), dab.importance({120, std::uint8_t(v + 1), 90}));
        EXPECT_GE(dab.importance({120, 90, std::uint8_t(v)}), dab.importance({120, 90, std::uint8_t(v + 1)}));
    }
}

TEST(Deconvolver, RunWritesEveryPixelOfStridedViews) {
    const Deconvolver dab(h_dab(), "dab", kLowCutOff);
    RgbImage in(5, 4, Rgb8{255, 255, 255});
    in.at(1, 1) = {120, 80, 60};
    in.at(3, 2) = {200, 150, 120};
    GrayImage out(7, 6, 77);
    dab.run(in.view(), out.view().sub(1, 1, 5, 4));
    for (int y = 0; y < 6; ++y) {
        for (int x = 0; x < 7; ++x) {
            const bool inside = x >= 1 && x < 6 && y >= 1 && y < 5;
            int expected = inside ? 0 : 77;
            if (x == 2 && y == 2) expected = 141;
            if (x == 4 && y == 3) expected = 83;
            EXPECT_EQ(out.at(x, y), expected) << x << "," << y;
        }
    }
    const GrayImage fresh = dab.run(in.view());
    EXPECT_EQ(fresh.at(1, 1), 141);
    EXPECT_EQ(fresh.width(), 5);
}

TEST(Deconvolver, RejectsBadArguments) {
    GrayImage small(2, 2);
    RgbImage in(3, 2);
    const Deconvolver dab(h_dab(), "dab");
    EXPECT_EQ(test::code_of([&] { dab.run(in.view(), small.view()); }), ErrorCode::InvalidArgument);
    EXPECT_EQ(test::code_of([&] { Deconvolver(h_dab(), "eosin"); }), ErrorCode::NotFound);
    for (ImportanceRange bad : {ImportanceRange{1.0, 1.0}, ImportanceRange{1.0, 0.5}, ImportanceRange{0.0, NAN}}) {
        EXPECT_EQ(test::code_of([&] { Deconvolver(h_dab(), 1, bad); }), ErrorCode::InvalidArgument);
    }
    EXPECT_THROW(Deconvolver(h_dab(), std::size_t{3}), Error);
    // A range so narrow that importance values would pass 2^30 grey levels.
    EXPECT_EQ(test::code_of([&] { Deconvolver(h_dab(), 1, {0.0, 1e-9}); }), ErrorCode::InvalidArgument);
}

TEST(Deconvolver, NarrowRangeKeepsTheFormula) {
    // Range 0..0.02 OD: 255 * log10(255) / 0.02 = 30683 grey levels at most, so the tables drop a fraction
    // bit to stay within 31 bits; values must still follow 255 * od(G) / 0.02.
    const StainMatrix rgb({{"r", {1, 0, 0}}, {"g", {0, 1, 0}}, {"b", {0, 0, 1}}});
    const Deconvolver g(rgb, 1, {0.0, 0.02});
    EXPECT_EQ(g.importance({0, 255, 0}), 0);
    EXPECT_EQ(g.importance({0, 254, 0}), 22);   // 21.757
    EXPECT_EQ(g.importance({0, 253, 0}), 44);   // 43.601
    EXPECT_EQ(g.importance({0, 250, 0}), 110);  // 109.652
    EXPECT_EQ(g.importance({0, 245, 0}), 222);  // 221.520
    EXPECT_EQ(g.importance({0, 0, 0}), 255);
}

// Colour number i of the 2^24, r in the high byte.
Rgb8 colour_number(int i) { return {std::uint8_t(i >> 16), std::uint8_t(i >> 8), std::uint8_t(i)}; }

// run() over every colour once, row-major in a `width`-wide view (the last row padded with white) that starts
// `x0` pixels into rows of a wider buffer, into a strided view of a wider map: every output byte must be
// importance() of its pixel, and the bytes around the view must stay untouched.
void expect_run_is_importance_of_every_colour(const Deconvolver& d, int width, int x0) {
    SCOPED_TRACE("width " + std::to_string(width) + " at x " + std::to_string(x0) + ", path " +
                 std::string(d.simd_path()));
    constexpr int kColours = 1 << 24;
    const int height = (kColours + width - 1) / width;
    RgbImage in(x0 + width + 5, height, Rgb8{255, 255, 255});
    for (int i = 0; i < kColours; ++i) in.at(x0 + i % width, i / width) = colour_number(i);
    constexpr std::uint8_t kUntouched = 0xa5;
    GrayImage out(width + 3, height, kUntouched);
    const ConstRgbView view = in.view().sub(x0, 0, width, height);
    d.run(view, out.view().sub(1, 0, width, height));
    long mismatches = 0;
    for (int y = 0; y < height; ++y) {
        for (int x = 0; x < out.width(); ++x) {
            const bool inside = x >= 1 && x <= width;
            const int expected = inside ? d.importance(view.at(x - 1, y)) : kUntouched;
            if (out.at(x, y) != expected && mismatches++ < 5) {
                ADD_FAILURE() << "map pixel " << x << "," << y << ": " << int(out.at(x, y)) << ", expected "
                              << expected;
            }
        }
    }
    EXPECT_EQ(mismatches, 0);
}

void expect_run_is_importance(const Deconvolver& d) {
    expect_run_is_importance_of_every_colour(d, 4096, 0);  // contiguous, rows of whole 64-pixel blocks
    expect_run_is_importance_of_every_colour(d, 1000, 0);  // a 40-pixel scalar tail, colours in every lane
    expect_run_is_importance_of_every_colour(d, 4089, 7);  // strided, unaligned rows, odd tail
}

// Which path the run() equality tests below exercise on this machine (they run on either).
void expect_vector_path_where_available(const Deconvolver& d) {
    std::printf("[          ] Deconvolver::run path: %s\n", std::string(d.simd_path()).c_str());
    if (detail::avx512_vbmi_available()) {
        EXPECT_EQ(d.simd_path(), "avx512-vbmi");
    }
}

TEST(Deconvolver, RunIsImportanceOfEveryColourHDab) {
    for (const char* channel : {"dab", "hematoxylin"}) {
        SCOPED_TRACE(channel);
        const Deconvolver d(preset_stain_matrix("H-DAB"), channel);
        expect_vector_path_where_available(d);
        expect_run_is_importance(d);
    }
}

TEST(Deconvolver, RunIsImportanceOfEveryColourGatedAndOtherPresets) {
    const Deconvolver gated(preset_stain_matrix("H-DAB"), "dab", gated_range(ImportanceGate{}, ImportanceRange{}));
    expect_vector_path_where_available(gated);
    expect_run_is_importance(gated);
    // Fast blue's column has negative weights, so its tables have entries of both signs.
    for (const auto& [preset, channel] : {std::pair{"H-E", "eosin"}, std::pair{"FastRed-FastBlue-DAB", "fast-blue"}}) {
        SCOPED_TRACE(preset);
        const Deconvolver d(preset_stain_matrix(preset), channel, kLowCutOff);
        expect_vector_path_where_available(d);
        expect_run_is_importance(d);
    }
}

TEST(Deconvolver, RunIsImportanceOfEveryColourWhenTheTablesDoNotSplit) {
    // 0.02 OD wide: tens of thousands of grey levels, beyond the 16-bit words of the vector path.
    const Deconvolver narrow(preset_stain_matrix("H-DAB"), "dab", {0.1, 0.12});
    EXPECT_EQ(narrow.simd_path(), "scalar");
    expect_run_is_importance(narrow);
}

TEST(Deconvolver, SplitTablesGiveTheScalarSumForEveryColour) {
    // The vector path's arithmetic on split tables, emulated in scalar code, so that its proof is checked on
    // any CPU: random tables of both signs spanning -100..700 grey levels with 16 fraction bits.
    std::mt19937 rng(7);
    std::uniform_int_distribution<std::int32_t> entry(-100 << 16, 700 << 16);
    std::array<std::array<std::int32_t, 256>, 3> table{};
    for (auto& component : table) {
        for (auto& t : component) t = entry(rng) / 3;
    }
    constexpr int kShift = 16;
    const std::optional<detail::SplitTables> split = detail::split_tables(table, kShift);
    ASSERT_TRUE(split);
    auto word = [](const auto& lo, const auto& hi, int k, int i) { return std::uint16_t(lo[k][i] | hi[k][i] << 8); };
    long mismatches = 0;
    for (int i = 0; i < (1 << 24); ++i) {
        const int c[3] = {i >> 16, (i >> 8) & 255, i & 255};
        std::uint16_t coarse = 0;
        std::uint16_t fine = 0;
        for (int k = 0; k < 3; ++k) {
            coarse = std::uint16_t(coarse + word(split->coarse_lo, split->coarse_hi, k, c[k]));
            fine = std::uint16_t(fine + word(split->fine_lo, split->fine_hi, k, c[k]));
        }
        const int vector = std::int16_t(coarse + (fine >> split->fine_bits)) >> split->coarse_fraction_bits;
        const int scalar = (table[0][c[0]] + table[1][c[1]] + table[2][c[2]]) >> kShift;
        if (std::clamp(vector, 0, 255) != std::clamp(scalar, 0, 255) && mismatches++ < 5)
            ADD_FAILURE() << "colour " << c[0] << "," << c[1] << "," << c[2] << ": " << vector << " vs " << scalar;
    }
    EXPECT_EQ(mismatches, 0);
    // Three tables of 2^13 grey levels: 3 * 2^15 in the coarse words' units (2 fraction bits) leave int16.
    for (auto& component : table) component.fill(std::int32_t{1} << 29);
    EXPECT_FALSE(detail::split_tables(table, kShift));
}

TEST(Deconvolver, ExposesChannelColour) {
    const Deconvolver dab(h_dab(), "DAB");
    EXPECT_EQ(dab.channel(), 1u);
    EXPECT_EQ(dab.colour(), (Rgb8{138, 69, 43}));
}

}  // namespace
}  // namespace scalestain
