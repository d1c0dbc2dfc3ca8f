// Sensitivity plans for scanner pyramids with 2x and 4x steps, missing levels, sizes rounded down and
// unknown spacings, against sizes, tile grids and tile counts computed by hand (and, for the 40x slide,
// with a few lines of Python: ceil-halving to one 256-pixel tile).
#include <gtest/gtest.h>

#include <vector>

#include "pipeline/base/error.hpp"
#include "pipeline/sensitivity_plan.hpp"
#include "error_code.hpp"

namespace scalestain {
namespace {

// A 40x slide, 0.25 um/px, with 2x steps; the 1562x1250 level was rounded down by the scanner.
std::vector<SourceLevel> dyadic_40x() {
    return {{100000, 80000, 0.25}, {50000, 40000, 0.5}, {25000, 20000, 1.0}, {12500, 10000, 2.0},
            {6250, 5000, 4.0},     {3125, 2500, 8.0},   {1562, 1250, 16.0},  {781, 625, 32.0}};
}

void expect_level(const PlannedLevel& l, int w, int h, int across, int down, std::optional<int> source) {
    EXPECT_EQ(l.width, w);
    EXPECT_EQ(l.height, h);
    EXPECT_EQ(l.tiles_across, across);
    EXPECT_EQ(l.tiles_down, down);
    EXPECT_EQ(l.source_level, source) << w << "x" << h;
}

void expect_invalid(std::vector<SourceLevel> levels, int tw, int th) {
    EXPECT_EQ(test::code_of([&] { plan_sensitivities(levels, tw, th); }), ErrorCode::InvalidArgument);
}

TEST(SensitivityPlan, DyadicFortyXSlide) {
    const auto source = dyadic_40x();
    const SensitivityPlan plan = plan_sensitivities(source, 256, 256);
    EXPECT_EQ(plan.tile_width, 256);
    ASSERT_EQ(plan.start_levels.size(), 8u);  // even 781x625 needs more than one tile

    const StartLevelPlan& full = plan.start_levels[0];
    EXPECT_EQ(full.source_level, 0);
    EXPECT_DOUBLE_EQ(*full.magnification, 40.0);
    EXPECT_DOUBLE_EQ(*full.nominal_magnification, 40.0);
    ASSERT_EQ(full.levels.size(), 10u);
    expect_level(full.levels[0], 100000, 80000, 391, 313, 0);
    expect_level(full.levels[1], 50000, 40000, 196, 157, 1);
    expect_level(full.levels[5], 3125, 2500, 13, 10, 5);
    expect_level(full.levels[6], 1563, 1250, 7, 5, 6);  // the scanner's 1562 still lines up
    expect_level(full.levels[7], 782, 625, 4, 3, 7);
    expect_level(full.levels[8], 391, 313, 2, 2, std::nullopt);
    expect_level(full.levels[9], 196, 157, 1, 1, std::nullopt);
    EXPECT_EQ(full.levels[9].downsample, 512);
    EXPECT_DOUBLE_EQ(*full.levels[9].spacing_um, 128.0);

    const double expected_magnification[] = {40, 20, 10, 5, 2.5, 1.25, 0.625, 0.3125};
    for (std::size_t s = 0; s < plan.start_levels.size(); ++s) {
        const StartLevelPlan& p = plan.start_levels[s];
        EXPECT_EQ(p.source_level, int(s));
        EXPECT_DOUBLE_EQ(*p.nominal_magnification, expected_magnification[s]);
        EXPECT_EQ(p.levels.back().width, 196);  // every pyramid ends at the one-tile overview
        EXPECT_EQ(p.levels.back().height, 157);
    }
    const StartLevelPlan& five_x = plan.start_levels[3];
    ASSERT_EQ(five_x.levels.size(), 7u);
    expect_level(five_x.levels[1], 6250, 5000, 25, 20, 4);
    expect_level(five_x.levels[3], 1563, 1250, 7, 5, 6);
    expect_level(five_x.levels[4], 782, 625, 4, 3, 7);

    EXPECT_EQ(tile_count(full), 163539u);
    EXPECT_EQ(tile_count(plan), 218654u);
    EXPECT_EQ(tile_count(plan, false), 55120u);
}

TEST(SensitivityPlan, FourXStepsLineUpEveryOtherLevel) {
    const std::vector<SourceLevel> source{
        {100000, 80000, 0.25}, {25000, 20000, 1.0}, {6250, 5000, 4.0}, {1562, 1250, 16.0}, {390, 312, 64.0}};
    const SensitivityPlan plan = plan_sensitivities(source, 256, 256);
    ASSERT_EQ(plan.start_levels.size(), 5u);
    const StartLevelPlan& ten_x = plan.start_levels[1];
    EXPECT_EQ(ten_x.source_level, 1);
    EXPECT_DOUBLE_EQ(*ten_x.nominal_magnification, 10.0);
    ASSERT_EQ(ten_x.levels.size(), 8u);
    const std::optional<int> expected[] = {1, std::nullopt, 2, std::nullopt, 3, std::nullopt, 4, std::nullopt};
    for (std::size_t k = 0; k < 8; ++k) EXPECT_EQ(ten_x.levels[k].source_level, expected[k]) << "level " << k;
    expect_level(ten_x.levels[6], 391, 313, 2, 2, 4);  // the scanner's 390x312
    expect_level(ten_x.levels[7], 196, 157, 1, 1, std::nullopt);
}

TEST(SensitivityPlan, MissingLevelsInAnyOrder) {
    // Indices refer to the caller's order; the 25000 and 12500 levels do not exist.
    const std::vector<SourceLevel> source{{6250, 5000, 4.0}, {100000, 80000, 0.25}, {50000, 40000, 0.5}};
    const SensitivityPlan plan = plan_sensitivities(source, 512, 512);
    ASSERT_EQ(plan.start_levels.size(), 3u);
    EXPECT_EQ(plan.start_levels[0].source_level, 1);
    EXPECT_EQ(plan.start_levels[1].source_level, 2);
    EXPECT_EQ(plan.start_levels[2].source_level, 0);
    const auto& levels = plan.start_levels[0].levels;
    ASSERT_EQ(levels.size(), 9u);  // 100000 ... 391x313 fits 512
    const std::optional<int> expected[] = {
        1, 2, std::nullopt, std::nullopt, 0, std::nullopt, std::nullopt, std::nullopt, std::nullopt};
    for (std::size_t k = 0; k < levels.size(); ++k) EXPECT_EQ(levels[k].source_level, expected[k]) << "level " << k;
    EXPECT_DOUBLE_EQ(*plan.start_levels[2].nominal_magnification, 2.5);
}

TEST(SensitivityPlan, UnknownSpacingGivesNoMagnification) {
    const std::vector<SourceLevel> source{{4096, 3000, std::nullopt}, {2048, 1500, std::nullopt}};
    const SensitivityPlan plan = plan_sensitivities(source, 256, 256);
    ASSERT_EQ(plan.start_levels.size(), 2u);
    for (const auto& p : plan.start_levels) {
        EXPECT_FALSE(p.magnification);
        EXPECT_FALSE(p.nominal_magnification);
        for (const auto& l : p.levels) EXPECT_FALSE(l.spacing_um);
    }
    EXPECT_EQ(plan.start_levels[0].levels[1].source_level, 1);
}

TEST(SensitivityPlan, SpacingOfOneLevelGivesTheOthersTheirs) {
    const std::vector<SourceLevel> source{{80000, 60000, std::nullopt}, {40000, 30000, 0.5034}, {10000, 7500, {}}};
    const SensitivityPlan plan = plan_sensitivities(source, 256, 256);
    ASSERT_EQ(plan.start_levels.size(), 3u);
    EXPECT_NEAR(*plan.start_levels[0].magnification, 10.0 / 0.2517, 1e-9);
    EXPECT_DOUBLE_EQ(*plan.start_levels[0].nominal_magnification, 40.0);
    EXPECT_NEAR(*plan.start_levels[1].magnification, 19.865, 1e-3);
    EXPECT_DOUBLE_EQ(*plan.start_levels[1].nominal_magnification, 20.0);
    EXPECT_NEAR(*plan.start_levels[2].levels[0].spacing_um, 2.0136, 1e-9);
    EXPECT_DOUBLE_EQ(*plan.start_levels[2].nominal_magnification, 5.0);
}

TEST(SensitivityPlan, OnlyLevelsLargerThanOneTileStartAPyramid) {
    // 1024: 16 + 4 + 1 tiles; 512: 4 + 1; 256 already fits in one tile.
    const std::vector<SourceLevel> source{{1024, 1024, {}}, {512, 512, {}}, {256, 256, {}}};
    const SensitivityPlan plan = plan_sensitivities(source, 256, 256);
    ASSERT_EQ(plan.start_levels.size(), 2u);
    EXPECT_EQ(tile_count(plan.start_levels[0]), 21u);
    EXPECT_EQ(tile_count(plan.start_levels[1]), 5u);
    EXPECT_EQ(tile_count(plan), 26u);
    EXPECT_EQ(tile_count(plan, false), 6u);
}

TEST(SensitivityPlan, NonSquareTiles) {
    const std::vector<SourceLevel> source{{1000, 300, {}}};
    const SensitivityPlan plan = plan_sensitivities(source, 512, 128);
    ASSERT_EQ(plan.start_levels.size(), 1u);
    const auto& levels = plan.start_levels[0].levels;
    ASSERT_EQ(levels.size(), 3u);  // 1000x300, 500x150, 250x75
    expect_level(levels[0], 1000, 300, 2, 3, 0);
    expect_level(levels[1], 500, 150, 1, 2, std::nullopt);
    expect_level(levels[2], 250, 75, 1, 1, std::nullopt);
}

TEST(PyramidLevelSizes, HalvesUpToOneTile) {
    const auto sizes = pyramid_level_sizes(1025, 3, 256, 256);
    ASSERT_EQ(sizes.size(), 4u);  // 1025, 513, 257, 129
    EXPECT_EQ(sizes[3].width, 129);
    EXPECT_EQ(sizes[3].height, 1);
    EXPECT_EQ(pyramid_level_sizes(256, 256, 256, 256).size(), 1u);
}

TEST(SensitivityPlan, RejectsInvalidInput) {
    expect_invalid({}, 256, 256);
    expect_invalid({{0, 10, {}}}, 256, 256);
    expect_invalid({{10, 10, -1.0}}, 256, 256);
    expect_invalid({{1000, 1000, {}}, {1000, 500, {}}}, 256, 256);
    expect_invalid({{1000, 1000, {}}}, 0, 256);
    EXPECT_THROW(pyramid_level_sizes(10, 10, 256, -2), Error);
}

}  // namespace
}  // namespace scalestain
