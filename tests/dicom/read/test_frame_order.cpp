// Recovering column-by-column frame order of files that do not declare their layout.
#include "dicom/read/frame_order.hpp"

#include <gtest/gtest.h>

#include "dicom/read/wsi_series_reader.hpp"
#include "slide_files.hpp"

namespace scalestain {
namespace {

using slide_files::data_file;
using slide_files::TempDir;
using slide_files::write_variant;

WsiLevel base_level(const std::string& path) { return read_single_series({path}).levels.front(); }

RgbImage read_whole(const WsiLevel& level) {
    FrameSource source;
    RgbImage image(level.grid.total_columns, level.grid.total_rows);
    source.read_region(level, 0, 0, image.view());
    return image;
}

// w2d_raw without Dimension Organization Type, its 4 x 3 tiles stored column by column when asked.
void write_undeclared(const std::string& target, bool by_columns) {
    write_variant(data_file("w2d_raw.dicom"), target, [&](DcmDataset& ds) {
        delete ds.remove(DCM_DimensionOrganizationType);
        if (!by_columns) return;
        const Uint8* pixels = nullptr;
        unsigned long size = 0;
        slide_files::require(ds.findAndGetUint8Array(DCM_PixelData, pixels, &size).good());
        const std::size_t frame_bytes = 256 * 256 * 3;
        std::vector<Uint8> reordered(size);
        for (int c = 0; c < 4; ++c)
            for (int r = 0; r < 3; ++r)
                std::copy_n(pixels + std::size_t(r * 4 + c) * frame_bytes, frame_bytes,
                            reordered.begin() + std::ptrdiff_t(std::size_t(c * 3 + r) * frame_bytes));
        ds.putAndInsertUint8Array(DCM_PixelData, reordered.data(), reordered.size());
    });
}

TEST(FrameOrder, ColumnOrderedFramesAreRecovered) {
    TempDir dir;
    write_undeclared(dir.file("columns.dcm"), true);
    WsiLevel level = base_level(dir.file("columns.dcm"));
    ASSERT_TRUE(level.frame_order_assumed);
    FrameSource source;
    EXPECT_TRUE(resolve_assumed_frame_order(level, source));
    EXPECT_FALSE(level.frame_order_assumed);
    EXPECT_EQ(level.tile(1, 0).frame, 3);
    const RgbImage original = read_whole(base_level(data_file("w2d_raw.dicom")));
    EXPECT_EQ(read_whole(level), original);
}

TEST(FrameOrder, RowOrderedFramesAreLeftAlone) {
    TempDir dir;
    write_undeclared(dir.file("rows.dcm"), false);
    WsiLevel level = base_level(dir.file("rows.dcm"));
    ASSERT_TRUE(level.frame_order_assumed);
    FrameSource source;
    EXPECT_FALSE(resolve_assumed_frame_order(level, source));
    EXPECT_EQ(level.tile(1, 0).frame, 1);
}

TEST(FrameOrder, DeclaredLayoutIsNeverQuestioned) {
    WsiLevel level = base_level(data_file("w2d_raw.dicom"));
    EXPECT_FALSE(level.frame_order_assumed);
    FrameSource source;
    EXPECT_FALSE(resolve_assumed_frame_order(level, source));
}

TEST(FrameOrder, RealColumnOrderedFile) {
    if (!slide_files::shared_exists("pathml_small_dicom.dcm"))
        GTEST_SKIP() << "shared file " << slide_files::shared_path("pathml_small_dicom.dcm") << " absent";
    WsiLevel level = base_level(slide_files::shared_path("pathml_small_dicom.dcm"));
    FrameSource source;
    EXPECT_TRUE(resolve_assumed_frame_order(level, source));
    EXPECT_EQ(level.tile(1, 0).frame, 6);  // 6 tiles down each column
    EXPECT_EQ(level.tile(0, 1).frame, 1);
}

}  // namespace
}  // namespace scalestain
