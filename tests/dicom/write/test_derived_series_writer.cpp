// Derived Scale Stain instances checked by tools that share no code with the writer: dciodvfy (dicom3tools)
// for IOD conformance, pydicom for attributes and native and RLE frames, DCMTK's dcmdjpls / dcmdjpeg /
// dcmdrle command-line decoders for JPEG-LS, JPEG and RLE frames, Pillow (OpenJPEG) for JPEG 2000 frames,
// OpenJPH's ojph_expand for HTJ2K frames.
// Expected frames are computed here from the tile formula, padded here.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

#include "dicom/write/derived_series_writer.hpp"
#include "dicom/write/frame_encoder.hpp"
#include "dicom/core/stain_metadata.hpp"
#include "pipeline/base/error.hpp"
#include "dciodvfy_support.hpp"
#include "error_code.hpp"
#include "slide_files.hpp"

namespace scalestain {
namespace {

namespace fs = std::filesystem;

const std::string kData = std::string(SCALESTAIN_TEST_DATA) + "/dicom/";

// UIDs of the test sources, as dcmdump prints them.
SourceInstanceRef camelyon_ref() {
    return {"1.2.840.10008.5.1.4.1.1.77.1.6", "1.3.6.1.4.1.11129.5.7.0.1.242370244205.33086331.1692289269644438",
            "1.3.6.1.4.1.11129.5.7.0.1.242370244205.33086331.1692288471396424",
            "1.3.6.1.4.1.11129.5.7.999.18649109954048068.909.1692287590758018"};
}
const char* kCamelyonFrameOfReference = "1.3.6.1.4.1.11129.5.7.0.1.242370244205.33086331.1692289067688425";

SourceInstanceRef w2d_ref() {
    return {"1.2.840.10008.5.1.4.1.1.77.1.6", "1.2.276.0.7230010.3.1.4.296485376.51.1646689308.999332",
            "1.2.276.0.7230010.3.1.3.296485376.51.1646689307.999331",
            "1.2.276.0.7230010.3.1.2.296485376.51.1646689307.999330"};
}

StainMetadata hdab_stain() {
    StainMetadata s;
    s.preset = "H-DAB";
    s.channel_names = {"Hematoxylin", "DAB", "residual"};
    s.od_vectors = {{{0.650, 0.704, 0.286}, {0.268, 0.570, 0.776}, {0.711, 0.424, 0.562}}};
    s.target_channel = 1;
    s.od_background = 0.15;
    s.od_full = 1.2;
    s.start_level = 0;
    s.start_pixel_spacing_row_mm = 0.028968;
    s.start_pixel_spacing_column_mm = 0.028969;
    s.nominal_magnification = 40.0;
    s.software_version = "0.1.0";
    s.sensitivity_label = "40x";
    return s;
}

// A start level of 600 x 300 pixels in 256-pixel tiles (3 x 2, with partial edge tiles) and its first
// max-2x2 reduction, 300 x 150 (2 x 1 tiles).
DerivedSeriesSpec camelyon_spec(const fs::path& out, FrameCodec codec) {
    DerivedSeriesSpec spec;
    spec.representative_source_path = kData + "gmi_camelyon_j2k.dcm";
    spec.source_instances = {camelyon_ref()};
    spec.study_instance_uid = camelyon_ref().study_instance_uid;
    spec.frame_of_reference_uid = kCamelyonFrameOfReference;
    spec.pixel_spacing_row_mm = 0.028968;
    spec.pixel_spacing_column_mm = 0.028969;
    spec.origin_x_mm = 20.5;
    spec.origin_y_mm = 10.25;
    spec.levels = {{600, 300, 1}, {300, 150, 2}};
    spec.tile_columns = 256;
    spec.tile_rows = 256;
    spec.stain = hdab_stain();
    spec.series_number = 7;
    spec.codec = codec;
    spec.output_directory = out.string();
    spec.content_datetime = "20240102030405";
    return spec;
}

std::uint8_t pixel_value(int level, int x, int y) { return std::uint8_t((x * 7 + y * 13 + level * 50) & 0xFF); }

// Feeds every level with edge tiles cut to the matrix, and returns the frames as stored: each tile
// padded with zeros to the full tile size, level after level, in TILED_FULL order.
std::vector<std::uint8_t> feed(DerivedSeriesWriter& writer, const DerivedSeriesSpec& spec) {
    std::vector<std::uint8_t> expected;
    for (std::size_t l = 0; l < spec.levels.size(); ++l) {
        const DerivedLevel& level = spec.levels[l];
        for (int ty = 0; ty * spec.tile_rows < level.rows; ++ty) {
            for (int tx = 0; tx * spec.tile_columns < level.columns; ++tx) {
                const int w = std::min(spec.tile_columns, level.columns - tx * spec.tile_columns);
                const int h = std::min(spec.tile_rows, level.rows - ty * spec.tile_rows);
                GrayImage tile(w, h);
                for (int y = 0; y < h; ++y)
                    for (int x = 0; x < w; ++x)
                        tile.at(x, y) = pixel_value(int(l), tx * spec.tile_columns + x, ty * spec.tile_rows + y);
                writer.add_tile(int(l), tile.view());
                for (int y = 0; y < spec.tile_rows; ++y)
                    for (int x = 0; x < spec.tile_columns; ++x) expected.push_back(x < w && y < h ? tile.at(x, y) : 0);
            }
        }
    }
    return expected;
}

int tiles(const DerivedSeriesSpec& spec, int level) {
    const DerivedLevel& l = spec.levels[std::size_t(level)];
    return ((l.columns + spec.tile_columns - 1) / spec.tile_columns) * ((l.rows + spec.tile_rows - 1) / spec.tile_rows);
}

void write_bytes(const fs::path& path, const std::vector<std::uint8_t>& bytes) {
    std::ofstream(path, std::ios::binary)
        .write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
}

std::vector<std::uint8_t> read_bytes(const fs::path& path) {
    std::ifstream in(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// Joins the parts of a concatenation (with pydicom) into the instance they stand for: the frames of all
// parts in In-concatenation Number order, under the SOP Instance UID of Concatenation Source, without the
// concatenation attributes. Writes it to `whole` and returns pydicom's output (empty on success).
std::string reassemble(const std::vector<std::string>& parts, const fs::path& whole) {
    std::string command =
        "/usr/bin/python3 -c 'import sys, pydicom\n"
        "from pydicom.encaps import generate_pixel_data_frame, encapsulate\n"
        "parts = sorted((pydicom.dcmread(f) for f in sys.argv[2:]), key=lambda d: int(d.InConcatenationNumber))\n"
        "d = parts[0]\n"
        "if d.file_meta.TransferSyntaxUID.is_compressed:\n"
        "  d.PixelData = encapsulate([f for p in parts for f in generate_pixel_data_frame(p.PixelData, "
        "int(p.NumberOfFrames))], has_bot=True)\n"
        "else:\n"
        "  d.PixelData = b\"\".join(p.PixelData for p in parts)\n"
        "d.NumberOfFrames = sum(int(p.NumberOfFrames) for p in parts)\n"
        "d.SOPInstanceUID = d.file_meta.MediaStorageSOPInstanceUID = d.SOPInstanceUIDOfConcatenationSource\n"
        "for k in (\"ConcatenationUID\", \"SOPInstanceUIDOfConcatenationSource\", \"InConcatenationNumber\",\n"
        "          \"InConcatenationTotalNumber\", \"ConcatenationFrameOffsetNumber\"):\n"
        "  delattr(d, k)\n"
        "d.save_as(sys.argv[1])' " +
        whole.string();
    for (const std::string& part : parts) command += " " + part;
    return test::run(command);
}

// Decodes the frames of `files` (in order) with pydicom and prints the largest absolute difference from
// the bytes of `expected`, or a reason it could not compare.
std::string pydicom_max_difference(const fs::path& expected, const std::vector<std::string>& files) {
    std::string command =
        "/usr/bin/python3 -c '"
        "import sys, numpy as np, pydicom\n"
        "want = np.fromfile(sys.argv[1], dtype=np.uint8).astype(int)\n"
        "got = np.concatenate([pydicom.dcmread(f).pixel_array.reshape(-1) for f in sys.argv[2:]])\n"
        "print(\"size\", got.size, want.size) if got.size != want.size else "
        "print(\"maxdiff\", int(np.abs(got.astype(int) - want).max()))' " +
        expected.string();
    for (const std::string& f : files) command += " " + f;
    return test::run(command);
}

std::vector<std::string> paths(const std::vector<WrittenInstance>& written) {
    std::vector<std::string> result;
    for (const WrittenInstance& w : written) result.push_back(w.path);
    return result;
}

// Checks with pydicom that the Basic Offset Table of each encapsulated file points at each frame's item;
// prints what differs, nothing when all match.
std::string offset_table_errors(const std::vector<std::string>& files) {
    std::string command =
        "/usr/bin/python3 -c 'import sys, numpy as np, pydicom\n"
        "for f in sys.argv[1:]:\n"
        "  d = pydicom.dcmread(f)\n"
        "  fp = pydicom.filebase.DicomBytesIO(d.PixelData)\n"
        "  fp.is_little_endian = True\n"
        "  has_table, offsets = pydicom.encaps.get_frame_offsets(fp)\n"
        "  ends = np.cumsum([8 + len(x) for x in pydicom.encaps.generate_pixel_data_fragment(fp)])\n"
        "  if not has_table or offsets != [0] + [int(e) for e in ends[:-1]] or len(offsets) != int(d.NumberOfFrames):\n"
        "    print(f, offsets, ends)'";
    for (const std::string& f : files) command += " " + f;
    return test::run(command);
}

// Decompresses each file with a DCMTK command-line tool into dir and returns the new paths.
std::vector<std::string> decompress(const std::string& tool, const std::vector<WrittenInstance>& written,
                                    const fs::path& dir) {
    std::vector<std::string> result;
    for (const WrittenInstance& w : written) {
        const std::string out = (dir / (w.sop_instance_uid + ".native")).string();
        const std::string log = test::run(tool + " " + w.path + " " + out);
        EXPECT_TRUE(fs::exists(out)) << tool << ": " << log;
        result.push_back(out);
    }
    return result;
}

std::string dump(const std::string& path) { return test::run("/usr/bin/dcmdump +L " + path); }

class DerivedSeriesWriterTest : public ::testing::Test {
protected:
    void SetUp() override {
        dir_ = fs::temp_directory_path() / ("scalestain_writer_" + std::to_string(::getpid()) + "_" +
                                            ::testing::UnitTest::GetInstance()->current_test_info()->name());
        fs::remove_all(dir_);
        fs::create_directories(dir_);
    }
    void TearDown() override {
        if (!HasFailure() && !std::getenv("KEEP")) fs::remove_all(dir_);
    }

    // Writes `spec` fully, checks each instance with dciodvfy (a concatenation as the instance its parts
    // form, and each part for dciodvfy's one known objection to parts) and returns the instances; the frames
    // as stored go to expected.raw.
    std::vector<WrittenInstance> write_checked(const DerivedSeriesSpec& spec) {
        DerivedSeriesWriter writer(spec);
        write_bytes(dir_ / "expected.raw", feed(writer, spec));
        std::vector<WrittenInstance> written = writer.finish();
        std::map<int, std::vector<std::string>> parts;
        for (const WrittenInstance& w : written) {
            if (w.frames == tiles(spec, w.level)) {
                EXPECT_EQ(test::dciodvfy_errors(w.path), "") << w.path;
                continue;
            }
            const DerivedLevel& level = spec.levels[std::size_t(w.level)];
            const int across = (level.columns + spec.tile_columns - 1) / spec.tile_columns;
            const int down = (level.rows + spec.tile_rows - 1) / spec.tile_rows;
            EXPECT_EQ(test::dciodvfy_errors(w.path), test::dciodvfy_tile_count_error(w.frames, across, down)) << w.path;
            parts[w.level].push_back(w.path);
        }
        for (const auto& [level, paths] : parts) {
            const fs::path whole = dir_ / ("whole_level_" + std::to_string(level) + ".dcm");
            EXPECT_EQ(reassemble(paths, whole), "");
            EXPECT_EQ(test::dciodvfy_errors(whole.string()), "") << whole;
        }
        return written;
    }
    fs::path dir_;
};

TEST_F(DerivedSeriesWriterTest, UncompressedLevelsPassDciodvfyAndDecodeToTheTiles) {
    const DerivedSeriesSpec spec = camelyon_spec(dir_, FrameCodec::Uncompressed);
    const std::vector<WrittenInstance> written = write_checked(spec);
    ASSERT_EQ(written.size(), 2u);
    EXPECT_EQ(written[0].frames, 6);
    EXPECT_EQ(written[1].frames, 2);
    EXPECT_EQ(pydicom_max_difference(dir_ / "expected.raw", paths(written)), "maxdiff 0\n");
    EXPECT_EQ(fs::path(written[0].path).filename().string(), written[0].sop_instance_uid + ".dcm");
}

TEST_F(DerivedSeriesWriterTest, AttributesDescribeTheDerivedLevels) {
    const DerivedSeriesSpec spec = camelyon_spec(dir_, FrameCodec::Uncompressed);
    const std::vector<WrittenInstance> written = write_checked(spec);
    ASSERT_EQ(written.size(), 2u);
    const std::string script =
        "/usr/bin/python3 -c 'import sys, pydicom\n"
        "for f in sys.argv[1:]:\n"
        "  d = pydicom.dcmread(f, stop_before_pixels=True)\n"
        "  sfg = d.SharedFunctionalGroupsSequence[0]\n"
        "  print(d.SOPClassUID, \"\\\\\".join(d.ImageType), d.PhotometricInterpretation, d.BitsStored,\n"
        "        d.TotalPixelMatrixColumns, d.TotalPixelMatrixRows, d.NumberOfFrames,\n"
        "        \"%.6f/%.6f\" % tuple(float(v) for v in sfg.PixelMeasuresSequence[0].PixelSpacing),\n"
        "        d.StudyInstanceUID, d.FrameOfReferenceUID[-6:],\n"
        "        d.DimensionOrganizationType, d.ContainerIdentifier, d.SeriesDescription.replace(\" \", \"_\"),\n"
        "        d[0x00080019].value == pydicom.dcmread(sys.argv[1], stop_before_pixels=True)[0x00080019].value,\n"
        "        d.SourceImageSequence[0].ReferencedSOPInstanceUID[-6:],\n"
        "        d.ReferencedSeriesSequence[0].ReferencedInstanceSequence[0].ReferencedSOPInstanceUID[-6:],\n"
        "        d.LossyImageCompression, d.InstanceNumber, d.SeriesNumber)' ";
    const std::string out = test::run(script + written[0].path + " " + written[1].path);
    EXPECT_EQ(out,
              "1.2.840.10008.5.1.4.1.1.77.1.6 DERIVED\\PRIMARY\\VOLUME\\NONE MONOCHROME2 8 600 300 6 "
              "0.028968/0.028969 " +
                  camelyon_ref().study_instance_uid +
                  " 688425 TILED_FULL GO-1692287590758-1-A-0 "
                  "Scale_Stain_DAB,_sensitivity_40x True 644438 644438 00 1 7\n"
                  "1.2.840.10008.5.1.4.1.1.77.1.6 DERIVED\\PRIMARY\\VOLUME\\RESAMPLED MONOCHROME2 8 300 150 2 "
                  "0.057936/0.057938 " +
                  camelyon_ref().study_instance_uid +
                  " 688425 TILED_FULL GO-1692287590758-1-A-0 "
                  "Scale_Stain_DAB,_sensitivity_40x True 644438 644438 00 2 7\n");
    const std::string text = dump(written[0].path);
    // The stain as a coded Staining step: hematoxylin has a CID 8112 code, DAB does not and is text.
    EXPECT_NE(text.find("(0008,0100) SH [127790008]"), std::string::npos);
    EXPECT_NE(text.find("(0008,0100) SH [12710003]"), std::string::npos);
    EXPECT_NE(text.find("(0040,a160) UT [DAB]"), std::string::npos);
    EXPECT_EQ(text.find("[residual]  "), std::string::npos);
    // No palette unless asked (Orthanc's DICOMweb would make dicom-microscopy-viewer refuse it), so no profile.
    EXPECT_EQ(text.find("PaletteColorLookupTable"), std::string::npos);
    EXPECT_EQ(text.find("ICCProfile"), std::string::npos);
}

TEST(DerivedLevelGeometry, OddLevelsCoverTheStartLevelsExtent) {
    DerivedSeriesSpec spec = camelyon_spec("/nonexistent", FrameCodec::Uncompressed);
    spec.levels = {{601, 301, 1}, {301, 151, 2}, {151, 76, 4}};
    // No extent given: the start level's pixels times its spacing, on every level.
    for (int l = 0; l < 3; ++l) {
        const LevelGeometry g = derived_level_geometry(spec, l);
        EXPECT_DOUBLE_EQ(g.imaged_volume_width_mm, 601 * 0.028969) << l;
        EXPECT_DOUBLE_EQ(g.imaged_volume_height_mm, 301 * 0.028968) << l;
        EXPECT_DOUBLE_EQ(g.spacing_column_mm, 601 * 0.028969 / spec.levels[std::size_t(l)].columns) << l;
        EXPECT_DOUBLE_EQ(g.spacing_row_mm, 301 * 0.028968 / spec.levels[std::size_t(l)].rows) << l;
        EXPECT_EQ(g.origin_x_mm, 20.5);
        EXPECT_EQ(g.origin_y_mm, 10.25);
    }
    // A stated extent wins, the start level keeps its spacing, a level's own geometry is taken as it is.
    spec.imaged_volume_width_mm = 17.5;
    spec.imaged_volume_height_mm = 8.75;
    spec.levels[2].geometry = LevelGeometry{0.1, 0.2, 1.0, 2.0, 15.0, 7.5};
    EXPECT_EQ(derived_level_geometry(spec, 0).spacing_column_mm, 0.028969);
    EXPECT_EQ(derived_level_geometry(spec, 0).imaged_volume_width_mm, 17.5);
    EXPECT_DOUBLE_EQ(derived_level_geometry(spec, 1).spacing_column_mm, 17.5 / 301);
    EXPECT_DOUBLE_EQ(derived_level_geometry(spec, 1).spacing_row_mm, 8.75 / 151);
    EXPECT_EQ(derived_level_geometry(spec, 2).spacing_row_mm, 0.1);
    EXPECT_EQ(derived_level_geometry(spec, 2).imaged_volume_height_mm, 7.5);
}

TEST_F(DerivedSeriesWriterTest, OddLevelsKeepTheExtentAndCarryTheStainPalette) {
    DerivedSeriesSpec spec = camelyon_spec(dir_, FrameCodec::Uncompressed);
    spec.levels = {{601, 301, 1}, {301, 151, 2}};
    spec.imaged_volume_width_mm = 17.5;
    spec.imaged_volume_height_mm = 8.75;
    spec.levels[0].geometry = LevelGeometry{0.028968, 0.028969, 20.5, 10.25, 17.5, 8.75};
    spec.display_colour = {155, 102, 50};
    spec.palette = true;
    const std::vector<WrittenInstance> written = write_checked(spec);
    ASSERT_EQ(written.size(), 2u);
    const std::string script =
        "/usr/bin/python3 -c 'import sys, pydicom, numpy as np\n"
        "for f in sys.argv[1:]:\n"
        "  d = pydicom.dcmread(f, stop_before_pixels=True)\n"
        "  s = [float(v) for v in d.SharedFunctionalGroupsSequence[0].PixelMeasuresSequence[0].PixelSpacing]\n"
        "  o = d.TotalPixelMatrixOriginSequence[0]\n"
        "  p = d.OpticalPathSequence[0].PaletteColorLookupTableSequence[0]\n"
        "  lut = [np.frombuffer(p[t].value, \"<u2\") for t in (0x00281201, 0x00281202, 0x00281203)]\n"
        "  print(\"%.9g %.9g %s %s %.6g %.6g\" % (s[0] * d.TotalPixelMatrixRows, "
        "s[1] * d.TotalPixelMatrixColumns, o.XOffsetInSlideCoordinateSystem, o.YOffsetInSlideCoordinateSystem, "
        "d.ImagedVolumeWidth, d.ImagedVolumeHeight),\n"
        "        list(p.RedPaletteColorLookupTableDescriptor), [int(l[0]) for l in lut], [int(l[255]) for l in lut])' ";
    const std::string out = test::run(script + written[0].path + " " + written[1].path);
    EXPECT_EQ(out,
              "8.719368 17.410369 20.5 10.25 17.5 8.75 [256, 0, 16] [0, 0, 0] [39835, 26214, 12850]\n"
              "8.75 17.5 20.5 10.25 17.5 8.75 [256, 0, 16] [0, 0, 0] [39835, 26214, 12850]\n");
}

TEST_F(DerivedSeriesWriterTest, StainMetadataReadsBackFromTheFile) {
    const DerivedSeriesSpec spec = camelyon_spec(dir_, FrameCodec::Uncompressed);
    const std::vector<WrittenInstance> written = write_checked(spec);
    for (const WrittenInstance& w : written) EXPECT_EQ(read_stain_metadata(w.path), spec.stain);
    StainMetadata no_magnification = spec.stain;
    no_magnification.nominal_magnification.reset();
    DerivedSeriesSpec other = spec;
    other.stain = no_magnification;
    other.output_directory = (dir_ / "other").string();
    fs::create_directories(other.output_directory);
    const std::vector<WrittenInstance> second = write_checked(other);
    EXPECT_EQ(read_stain_metadata(second[0].path), no_magnification);
}

TEST_F(DerivedSeriesWriterTest, EstimateSourcesReadBackFromTheFile) {
    DerivedSeriesSpec spec = camelyon_spec(dir_, FrameCodec::Uncompressed);
    spec.stain.vector_source = "estimated";
    spec.stain.angles_to_preset = {8.25, 12.5};
    spec.stain.floor_source = "estimated";
    const std::vector<WrittenInstance> written = write_checked(spec);
    EXPECT_EQ(read_stain_metadata(written[0].path), spec.stain);
    // The sources go together, and are named.
    DerivedSeriesSpec lone = spec;
    lone.stain.floor_source.clear();
    EXPECT_EQ(test::code_of([&] { validate_stain_metadata(lone.stain); }), ErrorCode::InvalidArgument);
    lone.stain.floor_source = "guessed";
    EXPECT_EQ(test::code_of([&] { validate_stain_metadata(lone.stain); }), ErrorCode::InvalidArgument);
}

TEST_F(DerivedSeriesWriterTest, ReadingStainMetadataFailsWithoutTheBlock) {
    EXPECT_EQ(test::code_of([&] { read_stain_metadata(kData + "w2d_raw.dicom"); }), ErrorCode::NotFound);
    EXPECT_EQ(test::code_of([&] { read_stain_metadata((dir_ / "missing.dcm").string()); }), ErrorCode::NotFound);
    write_bytes(dir_ / "not.dcm", {1, 2, 3});
    EXPECT_EQ(test::code_of([&] { read_stain_metadata((dir_ / "not.dcm").string()); }), ErrorCode::CorruptData);
}

TEST_F(DerivedSeriesWriterTest, JpegLsFramesAreLossless) {
    const DerivedSeriesSpec spec = camelyon_spec(dir_, FrameCodec::JpegLsLossless);
    const std::vector<WrittenInstance> written = write_checked(spec);
    ASSERT_EQ(written.size(), 2u);
    EXPECT_NE(dump(written[0].path).find("JPEGLSLossless"), std::string::npos);
    EXPECT_EQ(pydicom_max_difference(dir_ / "expected.raw", decompress("/usr/bin/dcmdjpls", written, dir_)),
              "maxdiff 0\n");
}

// pydicom decodes RLE natively (numpy), DCMTK's dcmdrle independently; both must give the tiles back.
TEST_F(DerivedSeriesWriterTest, RleFramesAreLosslessAndIndexedByTheOffsetTable) {
    const DerivedSeriesSpec spec = camelyon_spec(dir_, FrameCodec::RleLossless);
    const std::vector<WrittenInstance> written = write_checked(spec);
    ASSERT_EQ(written.size(), 2u);
    const std::string text = dump(written[0].path);
    EXPECT_NE(text.find("RLELossless"), std::string::npos);
    EXPECT_NE(text.find("(0028,2110) CS [00]"), std::string::npos);
    EXPECT_EQ(pydicom_max_difference(dir_ / "expected.raw", paths(written)), "maxdiff 0\n");
    EXPECT_EQ(pydicom_max_difference(dir_ / "expected.raw", decompress("/usr/bin/dcmdrle", written, dir_)),
              "maxdiff 0\n");
    EXPECT_EQ(offset_table_errors(paths(written)), "");
}

TEST(FrameCodecNames, Htj2kIsNamedAndStoredInHtj2kLossless) {
    EXPECT_EQ(frame_codec_from_string("htj2k"), FrameCodec::Htj2kLossless);
    EXPECT_EQ(to_string(FrameCodec::Htj2kLossless), "htj2k");
    EXPECT_EQ(transfer_syntax_uid(FrameCodec::Htj2kLossless), "1.2.840.10008.1.2.4.201");
    EXPECT_TRUE(is_encapsulated(FrameCodec::Htj2kLossless));
    EXPECT_FALSE(is_lossy(FrameCodec::Htj2kLossless));
    EXPECT_TRUE(encodes_16_bits(FrameCodec::Htj2kLossless));
    const test::ThrownError e = test::error_of([] { frame_codec_from_string("jph"); });
    EXPECT_EQ(e.code, ErrorCode::InvalidArgument);
    EXPECT_NE(e.message.find("htj2k"), std::string::npos) << e.message;
}

// HTJ2K, which neither DCMTK 3.6.7 nor this dciodvfy knows: the file meta names its UID with a group length
// that DCMTK reads back, OpenJPH's own ojph_expand decodes every frame (taken out by pydicom) to the tiles,
// and dciodvfy finds nothing wrong with the instance once its meta names JPEG 2000 (the one difference).
TEST_F(DerivedSeriesWriterTest, Htj2kFramesAreLosslessAndTheRestConforms) {
    const DerivedSeriesSpec spec = camelyon_spec(dir_, FrameCodec::Htj2kLossless);
    DerivedSeriesWriter writer(spec);
    write_bytes(dir_ / "expected.raw", feed(writer, spec));
    const std::vector<WrittenInstance> written = writer.finish();
    ASSERT_EQ(written.size(), 2u);
    const std::string text = test::run("/usr/bin/dcmdump -M +P 0002,0010 +P 0002,0000 " + written[0].path);
    EXPECT_NE(text.find("[1.2.840.10008.1.2.4.201]"), std::string::npos) << text;
    std::string command =
        "/usr/bin/python3 -c 'import sys, subprocess, numpy as np, pydicom\n"
        "from pydicom.encaps import generate_pixel_data_frame\n"
        "want = np.fromfile(sys.argv[1], dtype=np.uint8).astype(int)\n"
        "work = sys.argv[2]\n"
        "frames = []\n"
        "for f in sys.argv[3:]:\n"
        "  d = pydicom.dcmread(f)\n"
        "  assert d.file_meta.TransferSyntaxUID == \"1.2.840.10008.1.2.4.201\"\n"
        "  for b in generate_pixel_data_frame(d.PixelData, int(d.NumberOfFrames)):\n"
        "    open(work + \"/f.j2c\", \"wb\").write(b)\n"
        "    subprocess.run([\"ojph_expand\", \"-i\", work + \"/f.j2c\", \"-o\", work + \"/f.pgm\"], check=True,\n"
        "                   capture_output=True)\n"
        "    pgm = open(work + \"/f.pgm\", \"rb\").read()\n"
        "    frames.append(np.frombuffer(pgm[-int(d.Rows) * int(d.Columns):], dtype=np.uint8))\n"
        "  d.file_meta.TransferSyntaxUID = \"1.2.840.10008.1.2.4.90\"\n"
        "  d.save_as(f + \".as-j2k.dcm\")\n"
        "got = np.concatenate(frames).astype(int)\n"
        "print(\"size\", got.size, want.size) if got.size != want.size else "
        "print(\"maxdiff\", int(np.abs(got - want).max()))' " +
        (dir_ / "expected.raw").string() + " " + dir_.string();
    for (const WrittenInstance& w : written) command += " " + w.path;
    EXPECT_EQ(test::run(command), "maxdiff 0\n");
    for (const WrittenInstance& w : written) EXPECT_EQ(test::dciodvfy_errors(w.path + ".as-j2k.dcm"), "") << w.path;
    EXPECT_EQ(offset_table_errors(paths(written)), "");
}

// A concatenation of encapsulated parts: each part's offset table indexes its own items, and the parts
// joined in order give the level.
TEST_F(DerivedSeriesWriterTest, RleLevelsBecomeConcatenations) {
    DerivedSeriesSpec spec = camelyon_spec(dir_, FrameCodec::RleLossless);
    spec.max_instance_bytes = 5 * 256 * 256;  // worst-case RLE frames are a little larger than raw: 4 a part
    const std::vector<WrittenInstance> written = write_checked(spec);
    ASSERT_EQ(written.size(), 3u);
    EXPECT_EQ(written[0].frames, 4);
    EXPECT_EQ(written[1].frames, 2);
    EXPECT_EQ(pydicom_max_difference(dir_ / "expected.raw", decompress("/usr/bin/dcmdrle", written, dir_)),
              "maxdiff 0\n");
    EXPECT_EQ(offset_table_errors(paths(written)), "");
}

TEST_F(DerivedSeriesWriterTest, JpegBaselineFramesAreCloseAndMarkedLossy) {
    DerivedSeriesSpec spec = camelyon_spec(dir_, FrameCodec::JpegBaseline);
    spec.jpeg_quality = 95;
    const std::vector<WrittenInstance> written = write_checked(spec);
    ASSERT_EQ(written.size(), 2u);
    const std::string text = dump(written[0].path);
    EXPECT_NE(text.find("(0028,2110) CS [01]"), std::string::npos);
    EXPECT_NE(text.find("(0028,2114) CS [ISO_10918_1]"), std::string::npos);
    const std::string diff =
        pydicom_max_difference(dir_ / "expected.raw", decompress("/usr/bin/dcmdjpeg", written, dir_));
    ASSERT_EQ(diff.rfind("maxdiff ", 0), 0u) << diff;
    EXPECT_LE(std::stoi(diff.substr(8)), 16) << diff;
}

// The values of a multi-valued string attribute as dcmdump prints it ("(0028,2112) DS [a\\b]").
std::vector<std::string> dumped_values(const std::string& text, const std::string& tag_and_vr) {
    std::vector<std::string> values;
    const std::size_t at = text.find(tag_and_vr + " [");
    if (at == std::string::npos) return values;
    const std::size_t start = at + tag_and_vr.size() + 2;
    std::istringstream list(text.substr(start, text.find(']', start) - start));
    for (std::string v; std::getline(list, v, '\\');) values.push_back(v);
    return values;
}

// A lossy source that states neither Lossy Image Compression Method nor Ratio: the derived instances name
// the method its transfer syntax implies and a ratio estimated from its size, then their own step if lossy,
// methods and ratios in corresponding order (PS3.3 C.7.6.1.1.5). dciodvfy checks the Type 1C conditions.
TEST_F(DerivedSeriesWriterTest, LossySourceWithoutRatioGetsMethodAndEstimatedRatio) {
    const std::string source = (dir_ / "jpeg_source.dcm").string();
    slide_files::write_variant(kData + "w2d_jpeg.dicom", source, [](DcmDataset& ds) {
        delete ds.remove(DCM_LossyImageCompressionRatio);
        delete ds.remove(DCM_LossyImageCompressionMethod);
    });
    const double ratio = 256.0 * 256.0 * 3 * 12 / double(fs::file_size(source));  // 12 frames of 256x256 RGB
    for (FrameCodec codec : {FrameCodec::RleLossless, FrameCodec::JpegBaseline}) {
        SCOPED_TRACE(std::string(to_string(codec)));
        DerivedSeriesSpec spec = camelyon_spec(dir_ / std::string(to_string(codec)), codec);
        fs::create_directories(spec.output_directory);
        spec.representative_source_path = source;
        spec.source_instances = {w2d_ref()};
        spec.study_instance_uid = w2d_ref().study_instance_uid;
        spec.frame_of_reference_uid = "1.2.276.0.7230010.3.1.3.296485376.51.1646689307.999331.1";
        const std::vector<WrittenInstance> written = write_checked(spec);
        ASSERT_EQ(written.size(), 2u);
        const std::string text = dump(written[1].path);
        EXPECT_NE(text.find("(0028,2110) CS [01]"), std::string::npos);
        const std::vector<std::string> methods = dumped_values(text, "(0028,2114) CS");
        const std::vector<std::string> ratios = dumped_values(text, "(0028,2112) DS");
        const bool ours = codec == FrameCodec::JpegBaseline;
        const std::vector<std::string> expected_methods(ours ? 2 : 1, "ISO_10918_1");
        EXPECT_EQ(methods, expected_methods);
        ASSERT_EQ(ratios.size(), ours ? 2u : 1u);
        EXPECT_NEAR(std::stod(ratios[0]), ratio, 1e-3 * ratio);
        if (ours) {
            EXPECT_GT(std::stod(ratios[1]), 1.0);
        }
    }
}

// The case that showed the problem: a real JPEG series whose instances state Lossy Image Compression 01 only.
TEST_F(DerivedSeriesWriterTest, RealJpegSeriesWithoutRatioPassesDciodvfy) {
    const std::string source = slide_files::shared_path("cmu1_small_region_series/level-0-frames-0-30.dcm");
    if (!fs::exists(source)) GTEST_SKIP() << "shared data not found: " << source;
    DerivedSeriesSpec spec = camelyon_spec(dir_, FrameCodec::RleLossless);
    spec.representative_source_path = source;
    const std::vector<WrittenInstance> written = write_checked(spec);
    ASSERT_EQ(written.size(), 2u);
    const std::string text = dump(written[0].path);
    EXPECT_EQ(dumped_values(text, "(0028,2114) CS"), std::vector<std::string>(1, "ISO_10918_1"));
    const std::vector<std::string> ratios = dumped_values(text, "(0028,2112) DS");
    ASSERT_EQ(ratios.size(), 1u);
    const double ratio = 500.0 * 500.0 * 3 * 30 / double(fs::file_size(source));  // 30 frames of 500x500 RGB
    EXPECT_NEAR(std::stod(ratios[0]), ratio, 1e-3 * ratio);
}

// Frames are taken out of the encapsulated pixel data by pydicom and decoded by Pillow's OpenJPEG binding;
// the Basic Offset Table must point at each frame's item.
TEST_F(DerivedSeriesWriterTest, Jpeg2000FramesAreLossless) {
    const DerivedSeriesSpec spec = camelyon_spec(dir_, FrameCodec::Jpeg2000Lossless);
    const std::vector<WrittenInstance> written = write_checked(spec);
    ASSERT_EQ(written.size(), 2u);
    EXPECT_NE(dump(written[0].path).find("JPEG2000LosslessOnly"), std::string::npos);
    std::string command =
        "/usr/bin/python3 -c 'import sys, io, numpy as np, pydicom\n"
        "from pydicom.encaps import generate_pixel_data_frame\n"
        "from PIL import Image\n"
        "want = np.fromfile(sys.argv[1], dtype=np.uint8).astype(int)\n"
        "frames = []\n"
        "for f in sys.argv[2:]:\n"
        "  d = pydicom.dcmread(f)\n"
        "  for b in generate_pixel_data_frame(d.PixelData, int(d.NumberOfFrames)):\n"
        "    frames.append(np.asarray(Image.open(io.BytesIO(b))).reshape(-1))\n"
        "got = np.concatenate(frames).astype(int)\n"
        "print(\"size\", got.size, want.size) if got.size != want.size else "
        "print(\"maxdiff\", int(np.abs(got - want).max()))' " +
        (dir_ / "expected.raw").string();
    for (const WrittenInstance& w : written) command += " " + w.path;
    EXPECT_EQ(test::run(command), "maxdiff 0\n");
    EXPECT_EQ(offset_table_errors(paths(written)), "");
}

TEST_F(DerivedSeriesWriterTest, LargeLevelsBecomeConcatenations) {
    DerivedSeriesSpec spec = camelyon_spec(dir_, FrameCodec::Uncompressed);
    spec.max_instance_bytes = 4 * 256 * 256;  // four frames per instance: the start level's 6 need two
    const std::vector<WrittenInstance> written = write_checked(spec);
    ASSERT_EQ(written.size(), 3u);
    EXPECT_EQ(written[0].frames, 4);
    EXPECT_EQ(written[1].frames, 2);
    EXPECT_EQ(written[2].frames, 2);
    EXPECT_EQ(pydicom_max_difference(dir_ / "expected.raw", paths(written)), "maxdiff 0\n");
    const std::string first = dump(written[0].path);
    const std::string second = dump(written[1].path);
    EXPECT_NE(second.find("(0020,9228) UL 4 "), std::string::npos);  // Concatenation Frame Offset Number
    EXPECT_NE(second.find("(0020,9162) US 2 "), std::string::npos);  // In-concatenation Number
    EXPECT_NE(first.find("(0020,9163) US 2 "), std::string::npos);   // In-concatenation Total Number
    const auto concatenation_uid = [](const std::string& text) {
        const std::size_t at = text.find("(0020,9161) UI [");
        return at == std::string::npos ? std::string() : text.substr(at + 16, text.find(']', at) - at - 16);
    };
    EXPECT_FALSE(concatenation_uid(first).empty());
    EXPECT_EQ(concatenation_uid(first), concatenation_uid(second));
    EXPECT_EQ(dump(written[2].path).find("(0020,9161)"), std::string::npos);  // level 1 fits one instance
}

TEST_F(DerivedSeriesWriterTest, SameInputGivesSameUidsAndBytes) {
    const DerivedSeriesSpec spec = camelyon_spec(dir_, FrameCodec::Uncompressed);
    const std::vector<WrittenInstance> first = write_checked(spec);
    DerivedSeriesSpec again = spec;
    again.output_directory = (dir_ / "again").string();
    fs::create_directories(again.output_directory);
    const std::vector<WrittenInstance> second = write_checked(again);
    ASSERT_EQ(first.size(), second.size());
    for (std::size_t i = 0; i < first.size(); ++i) {
        EXPECT_EQ(first[i].sop_instance_uid, second[i].sop_instance_uid);
        EXPECT_EQ(read_bytes(first[i].path), read_bytes(second[i].path));
    }
    DerivedSeriesSpec other = spec;
    other.stain.od_full = 1.5;
    EXPECT_NE(derived_series_uids(other).series_instance_uid, derived_series_uids(spec).series_instance_uid);
    EXPECT_NE(derived_series_uids(other).instance_uids[0][0], first[0].sop_instance_uid);
}

TEST_F(DerivedSeriesWriterTest, ThinSourceGetsSpecimenDefaults) {
    DerivedSeriesSpec spec = camelyon_spec(dir_, FrameCodec::Uncompressed);
    spec.representative_source_path = kData + "w2d_raw.dicom";
    spec.source_instances = {w2d_ref()};
    spec.study_instance_uid = w2d_ref().study_instance_uid;
    spec.frame_of_reference_uid = "1.2.276.0.7230010.3.1.3.296485376.51.1646689307.999331.1";
    const std::vector<WrittenInstance> written = write_checked(spec);
    ASSERT_EQ(written.size(), 2u);
    const std::string text = dump(written[0].path);
    EXPECT_NE(text.find("(0040,0512) LO [UNKNOWN]"), std::string::npos);
    EXPECT_NE(text.find("(0040,0551) LO [UNKNOWN]"), std::string::npos);
    EXPECT_NE(text.find("(0040,0554) UI [2.25."), std::string::npos);
    EXPECT_NE(text.find("(0010,0010) PN (no value available)"), std::string::npos);
    // Both instances name the same specimen.
    const auto specimen_uid = [](const std::string& t) { return t.substr(t.find("(0040,0554) UI ["), 60); };
    EXPECT_EQ(specimen_uid(text), specimen_uid(dump(written[1].path)));
}

TEST_F(DerivedSeriesWriterTest, RejectsWrongTilesAndIncompleteLevels) {
    const DerivedSeriesSpec spec = camelyon_spec(dir_, FrameCodec::Uncompressed);
    {
        DerivedSeriesWriter writer(spec);
        GrayImage wrong(100, 100);
        EXPECT_THROW(writer.add_tile(0, wrong.view()), Error);
        EXPECT_THROW(writer.add_tile(2, GrayImage(256, 256).view()), Error);
        writer.add_tile(0, GrayImage(256, 256).view());
        EXPECT_EQ(writer.remaining_tiles(0), 5);
        EXPECT_EQ(test::code_of([&] { writer.finish(); }), ErrorCode::InvalidArgument);
        // The unfinished instance is a .part file until the writer goes away.
        int part_files = 0;
        for (const auto& entry : fs::directory_iterator(dir_)) part_files += entry.path().extension() == ".part";
        EXPECT_EQ(part_files, 1);
    }
    for (const auto& entry : fs::directory_iterator(dir_)) ADD_FAILURE() << "left behind: " << entry.path();
}

TEST_F(DerivedSeriesWriterTest, RejectsInvalidSpecs) {
    const DerivedSeriesSpec good = camelyon_spec(dir_, FrameCodec::Uncompressed);
    const auto code_of = [](const DerivedSeriesSpec& spec) {
        return test::code_of([&] { DerivedSeriesWriter writer(spec); });
    };
    DerivedSeriesSpec s = good;
    s.levels[1].columns = 299;  // not ceil(600 / 2)
    EXPECT_EQ(code_of(s), ErrorCode::InvalidArgument);
    s = good;
    s.source_instances.clear();
    EXPECT_EQ(code_of(s), ErrorCode::InvalidArgument);
    s = good;
    s.stain.target_channel = 3;
    EXPECT_EQ(code_of(s), ErrorCode::InvalidArgument);
    s = good;
    s.max_instance_bytes = 1000;  // less than one frame
    EXPECT_EQ(code_of(s), ErrorCode::InvalidArgument);
    s = good;
    s.representative_source_path = (dir_ / "missing.dcm").string();
    EXPECT_EQ(code_of(s), ErrorCode::NotFound);
    s = good;
    s.output_directory = (dir_ / "missing").string();
    EXPECT_EQ(code_of(s), ErrorCode::NotFound);
}

}  // namespace
}  // namespace scalestain
