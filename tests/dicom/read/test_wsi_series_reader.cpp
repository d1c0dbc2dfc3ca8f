// Description of VL WSI series: geometry, tile maps and metadata against values read off the files with
// dcmdump, and refusals of files the product cannot process.
#include "dicom/read/wsi_series_reader.hpp"

#include <fstream>

#include <dcmtk/dcmdata/dcitem.h>
#include <dcmtk/dcmdata/dcpixel.h>
#include <gtest/gtest.h>

#include "slide_files.hpp"
#include "error_code.hpp"

namespace scalestain {
namespace {

using slide_files::data_file;
using slide_files::TempDir;
using slide_files::write_variant;

bool has_note_containing(const std::vector<std::string>& notes, const std::string& text) {
    for (const std::string& n : notes)
        if (n.find(text) != std::string::npos) return true;
    return false;
}

const ScanProblem& only_problem(const ScanResult& r) {
    EXPECT_TRUE(r.series.empty());
    EXPECT_EQ(r.problems.size(), 1u);
    static const ScanProblem none{};
    return r.problems.empty() ? none : r.problems.front();
}

TEST(WsiSeriesReader, DescribesUncompressedLevel) {
    const WsiSeries s = read_single_series({data_file("w2d_raw.dicom")});
    EXPECT_EQ(s.series_instance_uid, "1.2.276.0.7230010.3.1.3.296485376.51.1646689307.999331");
    EXPECT_EQ(s.study_instance_uid, "1.2.276.0.7230010.3.1.2.296485376.51.1646689307.999330");
    EXPECT_EQ(s.series_description, "test12");
    EXPECT_EQ(s.representative_path, data_file("w2d_raw.dicom"));
    EXPECT_EQ(s.total_source_bytes, 2360740u);
    EXPECT_FALSE(s.has_specimen_description);
    ASSERT_EQ(s.levels.size(), 1u);
    const WsiLevel& l = s.levels[0];
    EXPECT_EQ(l.grid.total_columns, 957);
    EXPECT_EQ(l.grid.total_rows, 715);
    EXPECT_EQ(l.grid.tile_columns, 256);
    EXPECT_EQ(l.grid.tile_rows, 256);
    EXPECT_EQ(l.grid.tiles_across(), 4);  // ceil(957 / 256)
    EXPECT_EQ(l.grid.tiles_down(), 3);    // ceil(715 / 256)
    EXPECT_EQ(l.number_of_frames, 12);
    EXPECT_EQ(l.transfer_syntax_uid, "1.2.840.10008.1.2.1");
    EXPECT_EQ(l.photometric_interpretation, "RGB");
    EXPECT_EQ(l.organization, TileOrganization::TiledFull);
    ASSERT_TRUE(l.pixel_spacing_row_mm && l.pixel_spacing_column_mm);
    EXPECT_DOUBLE_EQ(*l.pixel_spacing_row_mm, 0.016783);
    ASSERT_EQ(l.instances.size(), 1u);
    EXPECT_EQ(l.instances[0].sop_instance_uid, "1.2.276.0.7230010.3.1.4.296485376.51.1646689308.999332");
    EXPECT_EQ(l.instances[0].sop_class_uid, kVlWholeSlideMicroscopySopClass);
    // TILED_FULL: frame = row * 4 + col.
    EXPECT_EQ(l.tile(0, 0).frame, 0);
    EXPECT_EQ(l.tile(3, 0).frame, 3);
    EXPECT_EQ(l.tile(1, 2).frame, 9);
    EXPECT_EQ(l.tile(3, 2).frame, 11);
    EXPECT_FALSE(l.tile(4, 0).present());
}

TEST(WsiSeriesReader, ReadsSlideMetadataOfCompleteFile) {
    const WsiSeries s = read_single_series({data_file("hd_sm_image.dcm")});
    EXPECT_EQ(s.container_identifier, "S19-1_A_1_1");
    EXPECT_TRUE(s.has_specimen_description);
    EXPECT_EQ(s.patient_name, "Test^Patient");
    EXPECT_EQ(s.patient_id, "AA01");
    ASSERT_EQ(s.levels.size(), 1u);
    const WsiLevel& l = s.levels[0];
    ASSERT_TRUE(l.origin_x_mm && l.origin_y_mm);
    EXPECT_DOUBLE_EQ(*l.origin_x_mm, 23.449873);
    EXPECT_DOUBLE_EQ(*l.origin_y_mm, 25.691574);
    EXPECT_EQ(l.optical_paths, std::vector<std::string>{"1"});
    EXPECT_EQ(l.chosen_optical_path, "1");
    EXPECT_EQ(l.focal_planes, 1);
    EXPECT_EQ(l.frame_of_reference_uid, "1.2.826.0.1.3680043.9.7433.2.1");
    EXPECT_EQ(s.frame_of_reference_uids, std::vector<std::string>{"1.2.826.0.1.3680043.9.7433.2.1"});
}

TEST(WsiSeriesReader, RefusesGrayscaleSlide) {
    const ScanProblem& p = only_problem(scan_paths({data_file("hd_sm_image_grayscale.dcm")}));
    EXPECT_EQ(p.code, ErrorCode::Unsupported);
    EXPECT_NE(p.message.find("hd_sm_image_grayscale.dcm is MONOCHROME2 16-bit"), std::string::npos) << p.message;
    EXPECT_NE(p.message.find("only RGB slides"), std::string::npos) << p.message;
    EXPECT_EQ(test::code_of([&] { read_single_series({data_file("hd_sm_image_grayscale.dcm")}); }),
              ErrorCode::Unsupported);
}

TEST(WsiSeriesReader, RefusesOtherSopClassesNamingThem) {
    const std::pair<const char*, const char*> cases[] = {
        {"gmi_test_slide_coordinates.dcm", "1.2.840.10008.5.1.4.1.1.77.1.3"},
        {"hd_sm_annotations.dcm", "1.2.840.10008.5.1.4.1.1.91.1"},
        {"hd_seg_image_sm_dots_tiled_full.dcm", "1.2.840.10008.5.1.4.1.1.66.4"},
    };
    for (const auto& [name, uid] : cases) {
        const ScanProblem& p = only_problem(scan_paths({data_file(name)}));
        EXPECT_EQ(p.code, ErrorCode::Unsupported) << name;
        EXPECT_NE(p.message.find(name), std::string::npos) << p.message;
        EXPECT_NE(p.message.find(uid), std::string::npos) << p.message;
    }
}

TEST(WsiSeriesReader, RefusesNonDicomAsCorrupt) {
    TempDir dir;
    std::ofstream(dir.file("notes.txt")) << "not a DICOM file at all\n";
    const ScanProblem& p = only_problem(scan_paths({dir.file("notes.txt")}));
    EXPECT_EQ(p.code, ErrorCode::CorruptData);
    EXPECT_NE(p.message.find("notes.txt"), std::string::npos) << p.message;
}

TEST(WsiSeriesReader, MissingPathIsNotFound) {
    {
        const test::ThrownError e = test::error_of([&] { scan_paths({data_file("no_such_file.dcm")}); });
        EXPECT_EQ(e.code, ErrorCode::NotFound);
        EXPECT_NE(e.message.find("no_such_file.dcm"), std::string::npos);
    }
}

TEST(WsiSeriesReader, FolderScanReportsBadFilesAndKeepsTheRest) {
    const ScanResult r = scan_paths({std::string(SCALESTAIN_TEST_DATA) + "/dicom"});
    // 12 files: 4 refused (3 other classes, 1 grayscale), 1 re-send of a SOP Instance UID, and 7 series
    // (the two Camelyon JPEG files share one series).
    EXPECT_EQ(r.series.size(), 7u);
    ASSERT_EQ(r.problems.size(), 5u);
    int duplicates = 0;
    for (const ScanProblem& p : r.problems)
        if (p.message.find("already read from another file") != std::string::npos) ++duplicates;
    EXPECT_EQ(duplicates, 1);
}

TEST(WsiSeriesReader, RefusesNonsenseGeometry) {
    TempDir dir;
    // 12 frames cannot fit a 957 x 256 matrix of 4 tiles.
    write_variant(data_file("w2d_raw.dicom"), dir.file("overfull.dcm"),
                  [](DcmDataset& ds) { ds.putAndInsertUint32(DCM_TotalPixelMatrixRows, 256); });
    write_variant(data_file("w2d_raw.dicom"), dir.file("zero.dcm"),
                  [](DcmDataset& ds) { ds.putAndInsertUint32(DCM_TotalPixelMatrixColumns, 0); });
    for (const char* name : {"overfull.dcm", "zero.dcm"}) {
        const ScanProblem& p = only_problem(scan_paths({dir.file(name)}));
        EXPECT_EQ(p.code, ErrorCode::CorruptData) << name;
        EXPECT_NE(p.message.find(name), std::string::npos) << p.message;
    }
}

TEST(WsiSeriesReader, AbsentOrganizationWithoutPositionsIsTiledFull) {
    TempDir dir;
    write_variant(data_file("w2d_raw.dicom"), dir.file("no_dot.dcm"),
                  [](DcmDataset& ds) { delete ds.remove(DCM_DimensionOrganizationType); });
    const WsiSeries s = read_single_series({dir.file("no_dot.dcm")});
    ASSERT_EQ(s.levels.size(), 1u);
    EXPECT_EQ(s.levels[0].organization, TileOrganization::TiledFull);
    EXPECT_EQ(s.levels[0].tile(2, 1).frame, 6);
    EXPECT_TRUE(has_note_containing(s.levels[0].notes, "assumed TILED_FULL"));
    EXPECT_TRUE(s.levels[0].frame_order_assumed);
}

TEST(WsiSeriesReader, SparseLevelMapsPerFramePositionsAndLeavesHoles) {
    TempDir dir;
    for (bool declare : {true, false}) {
        const std::string path = dir.file(declare ? "sparse.dcm" : "sparse_undeclared.dcm");
        write_variant(data_file("w2d_raw.dicom"), path, [&](DcmDataset& ds) { slide_files::make_sparse(ds, declare); });
        const WsiSeries s = read_single_series({path});
        ASSERT_EQ(s.levels.size(), 1u);
        const WsiLevel& l = s.levels[0];
        EXPECT_EQ(l.organization, TileOrganization::TiledSparse);
        EXPECT_EQ(l.tile(0, 0).frame, 11);
        EXPECT_EQ(l.tile(1, 1).frame, 6);  // tile 5 = 11 - 6
        EXPECT_EQ(l.tile(2, 2).frame, 1);
        EXPECT_FALSE(l.tile(3, 2).present());  // frame 0 lies outside the matrix
        EXPECT_TRUE(has_note_containing(l.notes, "1 tiles absent"));
    }
}

TEST(WsiSeriesReader, ConcatenationMergesIntoOneLevel) {
    TempDir dir;
    slide_files::write_concatenation(dir);
    const WsiSeries s = read_single_series({dir.path()});
    ASSERT_EQ(s.levels.size(), 1u);
    const WsiLevel& l = s.levels[0];
    ASSERT_EQ(l.instances.size(), 2u);
    EXPECT_EQ(l.number_of_frames, 12);
    EXPECT_EQ(l.instances[0].path, dir.file("part0.dcm"));
    EXPECT_EQ(l.tile(2, 1).instance, 0);  // global frame 6
    EXPECT_EQ(l.tile(2, 1).frame, 6);
    EXPECT_EQ(l.tile(3, 1).instance, 1);  // global frame 7
    EXPECT_EQ(l.tile(3, 1).frame, 0);
    EXPECT_EQ(l.tile(3, 2).frame, 4);  // global frame 11
}

// The 12 frames of w2d_raw as one row of 4 tiles (957 x 256) seen through 3 optical paths or 3 planes.
TEST(WsiSeriesReader, SeveralOpticalPathsKeepTheChosenOne) {
    TempDir dir;
    write_variant(data_file("w2d_raw.dicom"), dir.file("paths.dcm"), [](DcmDataset& ds) {
        ds.putAndInsertUint32(DCM_TotalPixelMatrixRows, 256);
        ds.putAndInsertUint32(DCM_NumberOfOpticalPaths, 3);
        delete ds.remove(DCM_OpticalPathSequence);
        for (int i = 0; i < 3; ++i) {
            DcmItem* path = nullptr;
            ASSERT_TRUE(ds.findOrCreateSequenceItem(DCM_OpticalPathSequence, path, i).good());
            path->putAndInsertString(DCM_OpticalPathIdentifier, std::string(1, char('A' + i)).c_str());
        }
    });
    const WsiSeries first = read_single_series({dir.file("paths.dcm")});
    ASSERT_EQ(first.levels.size(), 1u);
    EXPECT_EQ(first.levels[0].optical_paths, (std::vector<std::string>{"A", "B", "C"}));
    EXPECT_EQ(first.levels[0].chosen_optical_path, "A");
    EXPECT_EQ(first.levels[0].tile(1, 0).frame, 1);
    EXPECT_TRUE(has_note_containing(first.levels[0].notes, "3 optical paths"));

    ScanOptions options;
    options.optical_path = "C";
    const WsiSeries third = read_single_series({dir.file("paths.dcm")}, options);
    EXPECT_EQ(third.levels[0].chosen_optical_path, "C");
    EXPECT_EQ(third.levels[0].tile(1, 0).frame, 9);  // 2 paths x 4 tiles before it
}

TEST(WsiSeriesReader, SeveralFocalPlanesKeepTheChosenOne) {
    TempDir dir;
    write_variant(data_file("w2d_raw.dicom"), dir.file("planes.dcm"), [](DcmDataset& ds) {
        ds.putAndInsertUint32(DCM_TotalPixelMatrixRows, 256);
        ds.putAndInsertUint32(DCM_TotalPixelMatrixFocalPlanes, 3);
    });
    ScanOptions options;
    options.focal_plane = 1;
    const WsiSeries s = read_single_series({dir.file("planes.dcm")}, options);
    ASSERT_EQ(s.levels.size(), 1u);
    EXPECT_EQ(s.levels[0].focal_planes, 3);
    EXPECT_EQ(s.levels[0].chosen_focal_plane, 1);
    EXPECT_EQ(s.levels[0].tile(0, 0).frame, 4);
    EXPECT_TRUE(has_note_containing(s.levels[0].notes, "3 focal planes"));
}

TEST(WsiSeriesReader, ListsLabelsWithoutProcessingThem) {
    TempDir dir;
    write_variant(data_file("w2d_raw.dicom"), dir.file("label.dcm"), [](DcmDataset& ds) {
        ds.putAndInsertString(DCM_ImageType, "ORIGINAL\\PRIMARY\\LABEL\\NONE");
        slide_files::new_instance_uid(ds);
    });
    const WsiSeries s = read_single_series({data_file("w2d_raw.dicom"), dir.file("label.dcm")});
    EXPECT_EQ(s.levels.size(), 1u);
    ASSERT_EQ(s.associated_images.size(), 1u);
    EXPECT_EQ(s.associated_images[0].flavor, ImageFlavor::Label);
    EXPECT_EQ(s.associated_images[0].path, dir.file("label.dcm"));
    EXPECT_EQ(s.representative_path, data_file("w2d_raw.dicom"));
}

TEST(WsiSeriesReader, RealSeriesOfTwelveLevels) {
    if (!slide_files::shared_exists("cmu1_small_region_series"))
        GTEST_SKIP() << "shared data folder " << slide_files::shared_path("cmu1_small_region_series") << " absent";
    const WsiSeries s = read_single_series({slide_files::shared_path("cmu1_small_region_series")});
    ASSERT_EQ(s.levels.size(), 12u);
    EXPECT_EQ(s.levels[0].grid.total_columns, 2220);
    EXPECT_EQ(s.levels[0].grid.total_rows, 2967);
    EXPECT_EQ(s.levels[0].grid.tiles_across() * s.levels[0].grid.tiles_down(), 30);
    EXPECT_EQ(s.levels[1].grid.total_columns, 1110);
    EXPECT_EQ(s.levels[11].grid.total_columns, 1);
    EXPECT_EQ(s.frame_of_reference_uids.size(), 12u);  // every level has its own
    EXPECT_TRUE(has_note_containing(s.notes, "Frame of Reference"));
    EXPECT_EQ(s.representative_path, slide_files::shared_path("cmu1_small_region_series/level-0-frames-0-30.dcm"));
    for (const WsiLevel& l : s.levels)
        for (const FrameRef& t : l.tiles) EXPECT_TRUE(t.present());
}

TEST(WsiSeriesReader, NonStandardFileIsReadLeniently) {
    if (!slide_files::shared_exists("pathml_small_dicom.dcm"))
        GTEST_SKIP() << "shared file " << slide_files::shared_path("pathml_small_dicom.dcm") << " absent";
    const WsiSeries s = read_single_series({slide_files::shared_path("pathml_small_dicom.dcm")});
    ASSERT_EQ(s.levels.size(), 1u);
    const WsiLevel& l = s.levels[0];
    EXPECT_EQ(l.grid.total_columns, 3236);
    EXPECT_EQ(l.grid.total_rows, 2638);
    EXPECT_EQ(l.number_of_frames, 42);  // 7 x 6 tiles of 500
    EXPECT_EQ(l.organization, TileOrganization::TiledFull);
    EXPECT_TRUE(has_note_containing(l.notes, "no Image Type value 3"));
    EXPECT_TRUE(l.frame_order_assumed);
    // Imaged Volume Width 15 mm over 3236 columns.
    ASSERT_TRUE(l.pixel_spacing_column_mm);
    EXPECT_NEAR(*l.pixel_spacing_column_mm, 15.0 / 3236, 1e-9);
    EXPECT_GT(s.series_instance_uid.size(), 64u);
}

}  // namespace
}  // namespace scalestain
