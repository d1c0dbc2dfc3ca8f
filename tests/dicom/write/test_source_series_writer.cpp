// Scanner-side RGB series written by SourceSeriesWriter, checked by code that shares nothing with it:
// dciodvfy (dicom3tools) for IOD conformance, the project's series reader and frame decoder for geometry,
// UIDs and pixels (tiles built here from a formula), and Pillow's ImageCms (Little CMS) for the ICC profile.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

#include "dciodvfy_support.hpp"
#include "dicom/read/frame_source.hpp"
#include "dicom/write/source_series_writer.hpp"
#include "dicom/write/srgb_profile.hpp"
#include "dicom/read/wsi_series_reader.hpp"
#include "pipeline/base/error.hpp"
#include "error_code.hpp"
#include "temp_dir.hpp"

namespace scalestain {
namespace {

namespace fs = std::filesystem;

using test::TempDir;

// Pixel (x, y) of level `level`: smooth ramps (JPEG keeps them within a few levels) that differ between
// tiles and levels, so a swapped or misplaced tile shows.
Rgb8 expected_pixel(int level, int x, int y) {
    return {std::uint8_t(20 + x * 2 / 3), std::uint8_t(20 + y), std::uint8_t(60 + 40 * level + (x + y) / 8)};
}

// A tile "is glass" in these tests when column + row is odd; such tiles are skipped in sparse mode.
bool skipped(int col, int row) { return (col + row) % 2 == 1; }

SourceSeriesSpec small_spec(const fs::path& dir, FrameCodec codec, bool sparse) {
    SourceSeriesSpec spec;
    spec.output_directory = dir.string();
    spec.identity = std::string("test;") + std::string(to_string(codec)) + (sparse ? ";sparse" : "");
    spec.levels = {{300, 170, 1}, {150, 85, 2}, {75, 43, 4}};
    spec.tile_columns = 128;
    spec.tile_rows = 64;
    spec.origin_x_mm = 10.0;
    spec.origin_y_mm = 20.0;
    spec.codec = codec;
    spec.sparse = sparse;
    spec.icc_profile = srgb_icc_profile();
    spec.software_version = "test";
    spec.content_datetime = "20240102030405";
    return spec;
}

// Writes every level, tile by tile, in TILED_FULL order, skipping the "glass" tiles when sparse.
std::vector<SourceInstance> write_series(const SourceSeriesSpec& spec) {
    SourceSeriesWriter writer(spec);
    RgbImage tile(spec.tile_columns, spec.tile_rows);
    std::vector<std::uint8_t> frame;
    for (std::size_t l = 0; l < spec.levels.size(); ++l) {
        const SourceSeriesLevel& level = spec.levels[l];
        const int across = (level.columns + spec.tile_columns - 1) / spec.tile_columns;
        const int down = (level.rows + spec.tile_rows - 1) / spec.tile_rows;
        for (int row = 0; row < down; ++row)
            for (int col = 0; col < across; ++col) {
                if (spec.sparse && skipped(col, row)) {
                    writer.skip_frame(int(l));
                    continue;
                }
                for (int y = 0; y < spec.tile_rows; ++y)
                    for (int x = 0; x < spec.tile_columns; ++x)
                        tile.at(x, y) = expected_pixel(int(l), col * spec.tile_columns + x, row * spec.tile_rows + y);
                encode_source_frame(tile.view(), spec.codec, spec.jpeg_quality, frame);
                writer.add_frame(int(l), frame);
            }
    }
    return writer.finish();
}

void check_series(const SourceSeriesSpec& spec, const std::vector<SourceInstance>& written, int tolerance) {
    ASSERT_EQ(written.size(), spec.levels.size());
    for (const SourceInstance& instance : written) {
        EXPECT_TRUE(fs::exists(instance.path));
        const SourceSeriesLevel& level = spec.levels[std::size_t(instance.level)];
        const int across = (level.columns + spec.tile_columns - 1) / spec.tile_columns;
        const int down = (level.rows + spec.tile_rows - 1) / spec.tile_rows;
        const bool holes = instance.frames < across * down;
        EXPECT_EQ(holes, spec.sparse && across * down > 1);
        EXPECT_EQ(test::dciodvfy_errors(instance.path),
                  holes ? test::dciodvfy_tile_count_error(instance.frames, across, down) : "")
            << instance.path;
    }
    for (const auto& entry : fs::directory_iterator(spec.output_directory))
        EXPECT_EQ(entry.path().extension(), ".dcm") << "left over: " << entry.path();

    const WsiSeries series = read_single_series({spec.output_directory});
    const SourceSeriesUids uids = source_series_uids(spec);
    EXPECT_EQ(series.series_instance_uid, uids.series_instance_uid);
    EXPECT_EQ(series.study_instance_uid, uids.study_instance_uid);
    EXPECT_EQ(series.container_identifier, spec.container_identifier);
    EXPECT_TRUE(series.has_specimen_description);
    ASSERT_EQ(series.levels.size(), spec.levels.size());
    FrameSource source;
    RgbImage tile(spec.tile_columns, spec.tile_rows);
    for (std::size_t l = 0; l < spec.levels.size(); ++l) {
        const WsiLevel& level = series.levels[l];
        SCOPED_TRACE("level " + std::to_string(l));
        EXPECT_EQ(level.grid.total_columns, spec.levels[l].columns);
        EXPECT_EQ(level.grid.total_rows, spec.levels[l].rows);
        ASSERT_TRUE(level.pixel_spacing_row_mm.has_value());
        // Every level covers the base level's extent: spacing = extent / pixels (not base spacing x downsample,
        // which makes odd-sized levels cover more than the slide).
        EXPECT_NEAR(*level.pixel_spacing_row_mm,
                    spec.pixel_spacing_mm * spec.levels[0].rows / double(spec.levels[l].rows), 1e-12);
        ASSERT_TRUE(level.pixel_spacing_column_mm.has_value());
        EXPECT_NEAR(*level.pixel_spacing_column_mm,
                    spec.pixel_spacing_mm * spec.levels[0].columns / double(spec.levels[l].columns), 1e-12);
        ASSERT_TRUE(level.imaged_volume_width_mm.has_value());
        EXPECT_EQ(*level.imaged_volume_width_mm, double(float(spec.pixel_spacing_mm * spec.levels[0].columns)));
        EXPECT_EQ(level.frame_of_reference_uid, uids.frame_of_reference_uid);
        EXPECT_EQ(level.organization, spec.sparse ? TileOrganization::TiledSparse : TileOrganization::TiledFull);
        int max_error = 0;
        for (int row = 0; row < level.grid.tiles_down(); ++row)
            for (int col = 0; col < level.grid.tiles_across(); ++col) {
                const bool present = !(spec.sparse && skipped(col, row));
                ASSERT_EQ(level.tile(col, row).present(), present) << "tile " << col << "," << row;
                if (!present) continue;
                source.read_tile(level, col, row, tile.view());
                // Pixels past the matrix are padding, whatever the frame holds there.
                const int inside_w = std::min(spec.tile_columns, level.grid.total_columns - col * spec.tile_columns);
                const int inside_h = std::min(spec.tile_rows, level.grid.total_rows - row * spec.tile_rows);
                for (int y = 0; y < inside_h; ++y)
                    for (int x = 0; x < inside_w; ++x) {
                        const Rgb8 e = expected_pixel(int(l), col * spec.tile_columns + x, row * spec.tile_rows + y);
                        const Rgb8 a = tile.at(x, y);
                        max_error =
                            std::max({max_error, std::abs(a.r - e.r), std::abs(a.g - e.g), std::abs(a.b - e.b)});
                    }
            }
        EXPECT_LE(max_error, tolerance);
    }
}

TEST(SourceSeriesWriter, UncompressedTiledFull) {
    TempDir dir;
    const SourceSeriesSpec spec = small_spec(dir.path(), FrameCodec::Uncompressed, false);
    check_series(spec, write_series(spec), 0);
}

TEST(SourceSeriesWriter, UncompressedTiledSparseOmitsSkippedTiles) {
    TempDir dir;
    const SourceSeriesSpec spec = small_spec(dir.path(), FrameCodec::Uncompressed, true);
    const auto written = write_series(spec);
    EXPECT_EQ(written[0].frames, 5);  // 3 x 3 tiles, 4 of them with odd col + row
    check_series(spec, written, 0);
}

TEST(SourceSeriesWriter, JpegTiledFull) {
    TempDir dir;
    const SourceSeriesSpec spec = small_spec(dir.path(), FrameCodec::JpegBaseline, false);
    check_series(spec, write_series(spec), 6);
}

TEST(SourceSeriesWriter, Jpeg2000LosslessTiledSparse) {
    TempDir dir;
    const SourceSeriesSpec spec = small_spec(dir.path(), FrameCodec::Jpeg2000Lossless, true);
    check_series(spec, write_series(spec), 0);
}

TEST(SourceSeriesWriter, SameSpecSameUids) {
    TempDir dir;
    const SourceSeriesSpec a = small_spec(dir.path(), FrameCodec::JpegBaseline, false);
    SourceSeriesSpec b = a;
    EXPECT_EQ(source_series_uids(a).series_instance_uid, source_series_uids(b).series_instance_uid);
    b.identity += ";seed=2";
    const SourceSeriesUids ua = source_series_uids(a), ub = source_series_uids(b);
    EXPECT_NE(ua.series_instance_uid, ub.series_instance_uid);
    EXPECT_NE(ua.study_instance_uid, ub.study_instance_uid);
    EXPECT_NE(ua.instance_uids[0], ua.instance_uids[1]);
}

TEST(SourceSeriesWriter, RejectsBadSpecsAndMisuse) {
    TempDir dir;
    using test::code_of;
    SourceSeriesSpec spec = small_spec(dir.path(), FrameCodec::Uncompressed, false);
    spec.levels[1].columns = 151;
    EXPECT_EQ(code_of([&] { SourceSeriesWriter w(spec); }), ErrorCode::InvalidArgument);
    spec = small_spec(dir.path(), FrameCodec::RleLossless, false);
    EXPECT_EQ(code_of([&] { SourceSeriesWriter w(spec); }), ErrorCode::InvalidArgument);
    spec = small_spec(dir.path(), FrameCodec::Uncompressed, false);
    spec.icc_profile.clear();
    EXPECT_EQ(code_of([&] { SourceSeriesWriter w(spec); }), ErrorCode::InvalidArgument);
    spec = small_spec(dir / "missing", FrameCodec::Uncompressed, false);
    EXPECT_EQ(code_of([&] { SourceSeriesWriter w(spec); }), ErrorCode::NotFound);

    spec = small_spec(dir.path(), FrameCodec::Uncompressed, false);
    {
        SourceSeriesWriter writer(spec);
        EXPECT_EQ(code_of([&] { writer.skip_frame(0); }), ErrorCode::InvalidArgument);  // TILED_FULL
        EXPECT_EQ(code_of([&] { writer.finish(); }), ErrorCode::InvalidArgument);       // tiles missing
        std::vector<std::uint8_t> frame(std::size_t(spec.tile_columns) * spec.tile_rows * 3);
        writer.add_frame(2, frame);
        EXPECT_EQ(code_of([&] { writer.add_frame(2, frame); }), ErrorCode::InvalidArgument);  // one tile only
    }
    // The completed level stays; the unfinished ones leave nothing behind.
    int files = 0;
    for (const auto& entry : fs::directory_iterator(dir.path())) {
        EXPECT_EQ(entry.path().extension(), ".dcm") << entry.path();
        ++files;
    }
    EXPECT_EQ(files, 1);
    fs::remove_all(dir.path());
    fs::create_directory(dir.path());

    spec = small_spec(dir.path(), FrameCodec::Uncompressed, true);
    SourceSeriesWriter sparse(spec);
    EXPECT_EQ(code_of([&] { sparse.skip_frame(2); }), ErrorCode::InvalidArgument);  // its only tile
}

TEST(SrgbProfile, LittleCmsReadsItAsAnRgbDisplayProfile) {
    TempDir dir;
    const std::vector<std::uint8_t> icc = srgb_icc_profile();
    const fs::path file = dir / "srgb.icc";
    std::ofstream(file, std::ios::binary).write(reinterpret_cast<const char*>(icc.data()), std::streamsize(icc.size()));
    const std::string out = test::run(
        "/usr/bin/python3 -c 'import sys\nfrom PIL import ImageCms\n"
        "p = ImageCms.ImageCmsProfile(sys.argv[1])\n"
        "t = ImageCms.buildTransform(p, ImageCms.createProfile(\"sRGB\"), \"RGB\", \"RGB\")\n"
        "from PIL import Image\n"
        "im = ImageCms.applyTransform(Image.new(\"RGB\", (1, 1), (200, 120, 40)), t)\n"
        "print(ImageCms.getProfileDescription(p).strip(), p.profile.xcolor_space, p.profile.device_class, "
        "im.getpixel((0, 0)))' " +
        file.string());
    // Identical to Little CMS's built-in sRGB: a colour maps to itself within rounding.
    EXPECT_NE(out.find("sRGB IEC61966-2.1 RGB  mntr"), std::string::npos) << out;
    int r = 0, g = 0, b = 0;
    ASSERT_EQ(std::sscanf(out.c_str() + out.find('('), "(%d, %d, %d)", &r, &g, &b), 3) << out;
    EXPECT_NEAR(r, 200, 1);
    EXPECT_NEAR(g, 120, 1);
    EXPECT_NEAR(b, 40, 1);
}

}  // namespace
}  // namespace scalestain
