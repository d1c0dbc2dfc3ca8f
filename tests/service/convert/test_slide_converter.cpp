// convert_series on a real slide (w2d_raw.dicom: 957x715 RGB, 256 px tiles, one level): the pyramid it
// plans, its tile count and progress, its refusals, and the Frame of Reference it gives a source without one.
// Pixel values and DICOM conformance are checked with independent tools in tests/scripts/test_convert_*.py.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "dicom/read/wsi_series_reader.hpp"
#include "pipeline/base/error.hpp"
#include "service/convert/slide_converter.hpp"
#include "temp_dir.hpp"
#include "error_code.hpp"

namespace scalestain {
namespace {

using test::TempDir;

const std::string kSlide = std::string(SCALESTAIN_TEST_DATA) + "/dicom/w2d_raw.dicom";

// H-DAB's DAB (the defaults), uncompressed so that the tests spend no time encoding.
ConversionParams uncompressed() {
    ConversionParams p;
    p.codec = FrameCodec::Uncompressed;
    return p;
}

ConversionOptions options_into(const std::string& folder) {
    ConversionOptions o;
    o.threads = 2;
    o.output_directory = folder;
    o.content_datetime = "20240229123456";
    return o;
}

TEST(SensitivityLabel, PrintsTheMagnificationWithoutTrailingZeros) {
    EXPECT_EQ(sensitivity_label(40.0), "40x");
    EXPECT_EQ(sensitivity_label(10.0), "10x");
    EXPECT_EQ(sensitivity_label(2.5), "2.5x");
    EXPECT_EQ(sensitivity_label(0.625), "0.625x");
    EXPECT_EQ(sensitivity_label(0.3125), "0.3125x");
}

WsiSeries series_of_sizes(const std::vector<std::pair<int, int>>& sizes) {
    WsiSeries series;
    for (const auto& [columns, rows] : sizes) {
        WsiLevel level;
        level.grid.total_columns = columns;
        level.grid.total_rows = rows;
        series.levels.push_back(level);
    }
    return series;
}

TEST(PyramidGaps, AStepTwiceTheOthersIsAMissingLevel) {
    EXPECT_TRUE(pyramid_gaps(series_of_sizes({{2048, 2048}, {1024, 1024}, {512, 512}, {256, 256}})).empty());
    // Odd sizes round up: still complete.
    EXPECT_TRUE(pyramid_gaps(series_of_sizes({{1101, 901}, {551, 451}, {276, 226}})).empty());
    // Uniform 4x steps (slides converted from SVS) are complete too.
    EXPECT_TRUE(pyramid_gaps(series_of_sizes({{16384, 16384}, {4096, 4096}, {1024, 1024}})).empty());
    EXPECT_TRUE(pyramid_gaps(series_of_sizes({{2048, 2048}})).empty());
    EXPECT_EQ(pyramid_gaps(series_of_sizes({{2048, 2048}, {512, 512}, {256, 256}})),
              std::vector<std::string>{"2048x2048 -> 512x512"});
    // The order the levels arrived in does not matter.
    EXPECT_EQ(pyramid_gaps(series_of_sizes({{256, 256}, {4096, 4096}, {2048, 2048}, {512, 512}})),
              std::vector<std::string>{"2048x2048 -> 512x512"});
}

TEST(ConvertSeries, WritesThePlannedPyramidAndReportsProgress) {
    const WsiSeries series = read_single_series({kSlide});
    TempDir dir;
    ConversionOptions o = options_into(dir.path());
    std::vector<ConversionProgress> seen;
    o.on_progress = [&seen](const ConversionProgress& p) { seen.push_back(p); };
    const ConversionResult r = convert_series(series, uncompressed(), o);

    // 957x715 halves (ceil) to 479x358 and 240x179, the first that fits in a 256 px tile: 12 + 4 + 1 tiles,
    // of which the start level's 12 are left out by default.
    ASSERT_EQ(r.pyramids.size(), 1u);
    const ConvertedPyramid& p = r.pyramids.front();
    EXPECT_EQ(p.start_level, 0);
    // 0.016783 mm/px is 0.596x, the nearest 40x * 2^k being 0.625x.
    EXPECT_EQ(p.sensitivity_label, "0.625x");
    ASSERT_EQ(p.instances.size(), 2u);
    EXPECT_EQ(r.tiles_written, 5u);
    EXPECT_EQ(r.base_pixels, 957u * 715u);
    EXPECT_EQ(r.pixels_deconvolved, 957u * 715u);
    EXPECT_EQ(r.broken_frames, 0);
    for (const WrittenInstance& inst : p.instances) {
        EXPECT_TRUE(std::filesystem::exists(inst.path)) << inst.path;
        EXPECT_EQ(std::filesystem::path(inst.path).parent_path().filename(), "sensitivity-0.625x");
    }
    // One strip per 256-row tile row of the start level: 3 strips, the last one reported as done.
    ASSERT_FALSE(seen.empty());
    EXPECT_EQ(seen.back().strips_total, 3u);
    EXPECT_EQ(seen.back().strips_done, 3u);
    EXPECT_EQ(seen.back().pyramids, 1);
}

TEST(ConvertSeries, RefusesAnUnknownChannelBeforeWritingAnything) {
    const WsiSeries series = read_single_series({kSlide});
    TempDir dir;
    ConversionParams p = uncompressed();
    p.channel = "eosin";  // H-DAB has hematoxylin, dab and residual
    {
        const test::ThrownError e = test::error_of([&] { convert_series(series, p, options_into(dir.path())); });
        EXPECT_EQ(e.code, ErrorCode::NotFound);
        EXPECT_NE(e.message.find("eosin"), std::string::npos) << e.message;
    }
    EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

TEST(ConvertSeries, RefusesASeriesWithoutLevels) {
    WsiSeries series = read_single_series({kSlide});
    series.levels.clear();
    TempDir dir;
    EXPECT_EQ(test::code_of([&] { convert_series(series, uncompressed(), options_into(dir.path())); }),
              ErrorCode::Unsupported);
}

TEST(ConvertSeries, GivesASourceWithoutFrameOfReferenceAStableOne) {
    // OrthancWSIDicomizer, for one, writes no Frame of Reference UID; the writer requires one.
    WsiSeries series = read_single_series({kSlide});
    for (WsiLevel& level : series.levels) level.frame_of_reference_uid.clear();
    series.frame_of_reference_uids.clear();
    TempDir a, b;
    std::vector<std::string> notes;
    ConversionOptions oa = options_into(a.path());
    oa.on_note = [&notes](const std::string& n) { notes.push_back(n); };
    const ConversionResult ra = convert_series(series, uncompressed(), oa);
    const ConversionResult rb = convert_series(series, uncompressed(), options_into(b.path()));
    ASSERT_EQ(ra.pyramids.size(), 1u);
    ASSERT_EQ(rb.pyramids.size(), 1u);
    EXPECT_EQ(ra.pyramids[0].series_instance_uid, rb.pyramids[0].series_instance_uid);
    bool noted = false;
    for (const std::string& n : notes) noted = noted || n.find("Frame of Reference") != std::string::npos;
    EXPECT_TRUE(noted) << "no note says the Frame of Reference was made up";
}

}  // namespace
}  // namespace scalestain
