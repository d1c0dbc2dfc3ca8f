// Decoded pixels of every supported encoding against an independent reference: the uncompressed file of
// the same slide (w2d_raw), the same slide re-encoded by DCMTK's command-line tools (RLE, JPEG-LS,
// deflate, implicit VR, fragmented JPEG), and DCMTK's own JPEG decoder (dcmdjpeg).
#include "dicom/read/frame_source.hpp"

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <dcmtk/dcmdata/dcpixel.h>
#include <dcmtk/dcmdata/dcpixseq.h>
#include <dcmtk/dcmdata/dcpxitem.h>
#include <dcmtk/dcmdata/dcvrov.h>
#include <gtest/gtest.h>

#include "dicom/read/instance_frames.hpp"
#include "dicom/read/wsi_series_reader.hpp"
#include "error_code.hpp"
#include "slide_files.hpp"

namespace scalestain {
namespace {

using slide_files::data_file;
using slide_files::run_tool;
using slide_files::TempDir;
using slide_files::write_variant;

WsiLevel base_level(const std::vector<std::string>& paths) {
    WsiSeries s = read_single_series(paths);
    return std::move(s.levels.front());
}

// The whole total pixel matrix of a level; counts broken frames into *broken when given.
RgbImage read_whole(const WsiLevel& level, int* broken = nullptr, FrameSource::ProblemHandler handler = {}) {
    FrameSource source(std::move(handler));
    RgbImage image(level.grid.total_columns, level.grid.total_rows);
    const int b = source.read_region(level, 0, 0, image.view());
    if (broken) *broken = b;
    return image;
}

struct Difference {
    double mean = 0;
    int max = 0;
};

Difference compare(const RgbImage& a, const RgbImage& b) {
    EXPECT_EQ(a.width(), b.width());
    EXPECT_EQ(a.height(), b.height());
    Difference d;
    if (a.width() != b.width() || a.height() != b.height() || a.empty()) return {1e9, 255};
    double sum = 0;
    for (int y = 0; y < a.height(); ++y)
        for (int x = 0; x < a.width(); ++x) {
            const Rgb8 p = a.at(x, y), q = b.at(x, y);
            for (int c : {std::abs(p.r - q.r), std::abs(p.g - q.g), std::abs(p.b - q.b)}) {
                sum += c;
                d.max = std::max(d.max, c);
            }
        }
    d.mean = sum / (3.0 * double(a.width()) * double(a.height()));
    return d;
}

struct MeanColour {
    double r = 0, g = 0, b = 0;
};

MeanColour mean_colour(const RgbImage& image) {
    MeanColour m;
    for (int y = 0; y < image.height(); ++y)
        for (int x = 0; x < image.width(); ++x) {
            m.r += image.at(x, y).r;
            m.g += image.at(x, y).g;
            m.b += image.at(x, y).b;
        }
    const double n = double(image.width()) * double(image.height());
    return {m.r / n, m.g / n, m.b / n};
}

bool dcmtk_tools_available() { return run_tool("dcmconv --version"); }

TEST(FrameSource, UncompressedPixelsSitWherePydicomPutsThem) {
    // Values from pydicom 2.3: pixel_array[frame, y % 256, x % 256] with frame = (y / 256) * 4 + x / 256.
    const RgbImage whole = read_whole(base_level({data_file("w2d_raw.dicom")}));
    EXPECT_EQ(whole.at(0, 0), (Rgb8{93, 121, 220}));
    EXPECT_EQ(whole.at(300, 260), (Rgb8{207, 207, 207}));
    EXPECT_EQ(whole.at(956, 714), (Rgb8{117, 158, 210}));
    EXPECT_EQ(whole.at(700, 100), (Rgb8{127, 179, 216}));
    EXPECT_EQ(whole.at(100, 600), (Rgb8{211, 209, 220}));
}

TEST(FrameSource, Jpeg2000LosslessEqualsUncompressed) {
    const WsiLevel raw = base_level({data_file("w2d_raw.dicom")});
    const WsiLevel j2k = base_level({data_file("w2d_jpeg2000.dicom")});
    const Difference d = compare(read_whole(raw), read_whole(j2k));
    EXPECT_EQ(d.max, 0);
    // Whole tiles too, the padding beyond the matrix included.
    FrameSource source;
    RgbImage a(256, 256), b(256, 256);
    EXPECT_EQ(source.read_tile(raw, 3, 2, a.view()), TileStatus::Decoded);
    EXPECT_EQ(source.read_tile(j2k, 3, 2, b.view()), TileStatus::Decoded);
    EXPECT_EQ(a, b);
}

// HTJ2K, unknown to DCMTK 3.6.7: a slide written by pydicom with frames coded by OpenJPH's ojph_compress
// (tests/dicom/read/htj2k_slide.py) reads as its uncompressed original, through FrameSource and through
// InstanceFrames, which names the file's transfer syntax.
TEST(FrameSource, Htj2kSlideOfOtherToolsEqualsUncompressed) {
    TempDir dir;
    const std::string raw_path = data_file("w2d_raw.dicom");
    const std::string script = std::string(SCALESTAIN_TEST_DATA) + "/../dicom/read/htj2k_slide.py";
    ASSERT_TRUE(
        run_tool("/usr/bin/python3 " + script + " " + raw_path + " " + dir.file("htj2k.dcm") + " " + dir.path()));
    const WsiLevel raw = base_level({raw_path});
    const WsiLevel htj2k = base_level({dir.file("htj2k.dcm")});
    EXPECT_EQ(htj2k.transfer_syntax_uid, "1.2.840.10008.1.2.4.201");
    int broken = -1;
    EXPECT_EQ(compare(read_whole(raw), read_whole(htj2k, &broken)).max, 0);
    EXPECT_EQ(broken, 0);

    InstanceFrames frames(dir.file("htj2k.dcm"));
    EXPECT_EQ(frames.transfer_syntax_uid(), "1.2.840.10008.1.2.4.201");
    EXPECT_TRUE(frames.encapsulated());
    InstanceFrames original(raw_path);
    EXPECT_EQ(frames.decoded_frame(5), original.decoded_frame(5));
}

TEST(FrameSource, OtherTransferSyntaxesEqualUncompressed) {
    if (!dcmtk_tools_available()) GTEST_SKIP() << "DCMTK command-line tools (dcmconv, dcmcrle, dcmcjpls) not found";
    TempDir dir;
    const std::string raw_path = data_file("w2d_raw.dicom");
    const std::pair<const char*, std::string> variants[] = {
        {"deflated.dcm", "dcmconv +td"},
        {"implicit.dcm", "dcmconv +ti"},
        {"rle.dcm", "dcmcrle"},
        {"jpegls.dcm", "dcmcjpls"},
    };
    const RgbImage reference = read_whole(base_level({raw_path}));
    for (const auto& [name, tool] : variants) {
        ASSERT_TRUE(run_tool(tool + " " + raw_path + " " + dir.file(name))) << tool;
        const WsiLevel level = base_level({dir.file(name)});
        int broken = -1;
        const Difference d = compare(reference, read_whole(level, &broken));
        EXPECT_EQ(broken, 0) << name;
        EXPECT_EQ(d.max, 0) << name;
    }
    // Near-lossless JPEG-LS keeps every sample within the requested deviation.
    ASSERT_TRUE(
        run_tool("dcmcjpls --encode-nearlossless --max-deviation 2 " + raw_path + " " + dir.file("jpegls_near.dcm")));
    const WsiLevel near = base_level({dir.file("jpegls_near.dcm")});
    EXPECT_EQ(near.transfer_syntax_uid, "1.2.840.10008.1.2.4.81");
    const Difference d = compare(reference, read_whole(near));
    EXPECT_LE(d.max, 2);
    EXPECT_GT(d.max, 0);  // it really is lossy: the comparison can tell
}

TEST(FrameSource, JpegLsFileOfTheProductEqualsItsUncompressedTwin) {
    const RgbImage raw = read_whole(base_level({data_file("hd_sm_image.dcm")}));
    const RgbImage jls = read_whole(base_level({data_file("hd_sm_image_jpegls.dcm")}));
    EXPECT_EQ(compare(raw, jls).max, 0);
}

TEST(FrameSource, JpegBaselineMatchesDcmtkDecoderAndUncompressedOriginal) {
    if (!dcmtk_tools_available()) GTEST_SKIP() << "DCMTK command-line tools (dcmdjpeg) not found";
    TempDir dir;
    ASSERT_TRUE(run_tool("dcmdjpeg " + data_file("w2d_jpeg.dicom") + " " + dir.file("dcmtk_decoded.dcm")));
    const RgbImage ours = read_whole(base_level({data_file("w2d_jpeg.dicom")}));
    const RgbImage dcmtk = read_whole(base_level({dir.file("dcmtk_decoded.dcm")}));
    const RgbImage original = read_whole(base_level({data_file("w2d_raw.dicom")}));
    // Two decoders of one stream differ only by IDCT and colour-conversion rounding.
    // (identical with Debian 12's libjpeg-turbo and DCMTK 3.6.7).
    const Difference decoders = compare(ours, dcmtk);
    EXPECT_LT(decoders.mean, 0.25);
    EXPECT_LE(decoders.max, 4);
    // Against the lossless original: JPEG's loss (mean 2.3), nothing like a colour-space mix-up (~60).
    const Difference loss = compare(ours, original);
    EXPECT_LT(loss.mean, 4.0);
}

TEST(FrameSource, UncompressedYbrFullIsConvertedToRgb) {
    if (!dcmtk_tools_available()) GTEST_SKIP() << "DCMTK command-line tools (dcmdjpeg) not found";
    TempDir dir;
    // +cn: decompress without colour conversion, giving Photometric Interpretation YBR_FULL.
    ASSERT_TRUE(run_tool("dcmdjpeg +cn " + data_file("w2d_jpeg.dicom") + " " + dir.file("ybr.dcm")));
    const WsiLevel ybr = base_level({dir.file("ybr.dcm")});
    ASSERT_EQ(ybr.photometric_interpretation, "YBR_FULL");
    // Same YCbCr samples, converted by libjpeg-turbo and by the reader: rounding apart, equal.
    const Difference d = compare(read_whole(base_level({data_file("w2d_jpeg.dicom")})), read_whole(ybr));
    EXPECT_LT(d.mean, 0.1);
    EXPECT_LE(d.max, 2);
}

// dcmcjpeg's fragment and offset-table options give the same codestreams split differently.
TEST(FrameSource, FragmentedJpegFramesWithAnyOffsetTable) {
    if (!dcmtk_tools_available()) GTEST_SKIP() << "DCMTK command-line tools (dcmcjpeg) not found";
    TempDir dir;
    const std::string raw = data_file("w2d_raw.dicom");
    ASSERT_TRUE(run_tool("dcmcjpeg +eb " + raw + " " + dir.file("one.dcm")));
    ASSERT_TRUE(run_tool("dcmcjpeg +eb +fs 4 +ot " + raw + " " + dir.file("bot.dcm")));
    ASSERT_TRUE(run_tool("dcmcjpeg +eb +fs 4 -ot " + raw + " " + dir.file("no_table.dcm")));
    // The same fragments with an Extended Offset Table and an empty Basic Offset Table.
    write_variant(dir.file("bot.dcm"), dir.file("eot.dcm"), [](DcmDataset& ds) {
        DcmElement* element = nullptr;
        slide_files::require(ds.findAndGetElement(DCM_PixelData, element).good());
        DcmPixelSequence* seq = nullptr;
        slide_files::require(
            static_cast<DcmPixelData*>(element)->getEncapsulatedRepresentation(EXS_JPEGProcess1, nullptr, seq).good());
        DcmPixelItem* table = nullptr;
        slide_files::require(seq->getItem(table, 0).good());
        Uint8* bytes = nullptr;
        slide_files::require(table->getUint8Array(bytes).good());
        std::vector<Uint64> offsets;
        for (Uint32 i = 0; i + 4 <= table->getLength(); i += 4)
            offsets.push_back(Uint64(bytes[i]) | Uint64(bytes[i + 1]) << 8 | Uint64(bytes[i + 2]) << 16 |
                              Uint64(bytes[i + 3]) << 24);
        auto* eot = new DcmOther64bitVeryLong(DcmTag(DCM_ExtendedOffsetTable, EVR_OV));
        eot->putUint64Array(offsets.data(), offsets.size());
        ds.insert(eot, true);
        table->putUint8Array(nullptr, 0);
    });
    const WsiLevel single = base_level({dir.file("one.dcm")});
    const RgbImage reference = read_whole(single);
    EXPECT_GT(mean_colour(reference).b, 100);  // decoded at all: w2d is a bluish stain
    for (const char* name : {"bot.dcm", "no_table.dcm", "eot.dcm"}) {
        int broken = -1;
        const RgbImage image = read_whole(base_level({dir.file(name)}), &broken);
        EXPECT_EQ(broken, 0) << name;
        EXPECT_EQ(compare(reference, image).max, 0) << name;
    }
    // The split is real: many more fragments than frames.
    DcmFileFormat file;
    ASSERT_TRUE(file.loadFile(dir.file("no_table.dcm").c_str()).good());
    DcmElement* element = nullptr;
    ASSERT_TRUE(file.getDataset()->findAndGetElement(DCM_PixelData, element).good());
    DcmPixelSequence* seq = nullptr;
    ASSERT_TRUE(
        static_cast<DcmPixelData*>(element)->getEncapsulatedRepresentation(EXS_JPEGProcess1, nullptr, seq).good());
    EXPECT_GT(seq->card(), 13ul);
}

TEST(FrameSource, JpegColourFollowsTheCodestreamNotTheLabel) {
    TempDir dir;
    // w2d_jpeg is JFIF (YCbCr); relabelled RGB it must decode the same.
    write_variant(data_file("w2d_jpeg.dicom"), dir.file("mislabelled.dcm"),
                  [](DcmDataset& ds) { ds.putAndInsertString(DCM_PhotometricInterpretation, "RGB"); });
    const RgbImage labelled = read_whole(base_level({data_file("w2d_jpeg.dicom")}));
    const RgbImage mislabelled = read_whole(base_level({dir.file("mislabelled.dcm")}));
    EXPECT_EQ(compare(labelled, mislabelled).max, 0);
    // H&E is pink/purple: red and blue above green.
    const MeanColour he = mean_colour(read_whole(base_level({data_file("gmi_camelyon_jpeg.dcm")})));
    EXPECT_GT(he.r, he.g);
    EXPECT_GT(he.b, he.g);
}

TEST(FrameSource, RealSeriesLabelledRgbButYCbCrCodedLooksLikeHe) {
    if (!slide_files::shared_exists("cmu1_small_region_series"))
        GTEST_SKIP() << "shared data folder " << slide_files::shared_path("cmu1_small_region_series") << " absent";
    const WsiSeries s = read_single_series({slide_files::shared_path("cmu1_small_region_series")});
    for (const WsiLevel& level : s.levels) {
        int broken = -1;
        const MeanColour m = mean_colour(read_whole(level, &broken));
        EXPECT_EQ(broken, 0) << level.grid.total_columns;
        // Read as RGB the YCbCr samples would give green (G far above R).
        EXPECT_GT(m.r, m.g) << "level " << level.grid.total_columns << " x " << level.grid.total_rows;
    }
}

TEST(FrameSource, NonStandardFileDecodesEveryFrame) {
    if (!slide_files::shared_exists("pathml_small_dicom.dcm"))
        GTEST_SKIP() << "shared file " << slide_files::shared_path("pathml_small_dicom.dcm") << " absent";
    int broken = -1;
    const MeanColour m =
        mean_colour(read_whole(base_level({slide_files::shared_path("pathml_small_dicom.dcm")}), &broken));
    EXPECT_EQ(broken, 0);
    EXPECT_GT(m.r, m.g);
}

TEST(FrameSource, SparseHolesAndConcatenationsReadLikeTheOriginal) {
    TempDir dir;
    write_variant(data_file("w2d_raw.dicom"), dir.file("sparse.dcm"),
                  [](DcmDataset& ds) { slide_files::make_sparse(ds, true); });
    const WsiLevel raw = base_level({data_file("w2d_raw.dicom")});
    const WsiLevel sparse = base_level({dir.file("sparse.dcm")});
    FrameSource source;
    RgbImage expected(256, 256), tile(256, 256);
    // Frame f sits at tile 11 - f: tile (0, 0) holds raw frame 11, i.e. raw tile (3, 2).
    ASSERT_EQ(source.read_tile(raw, 3, 2, expected.view()), TileStatus::Decoded);
    ASSERT_EQ(source.read_tile(sparse, 0, 0, tile.view()), TileStatus::Decoded);
    EXPECT_EQ(tile, expected);
    EXPECT_EQ(source.read_tile(sparse, 3, 2, tile.view()), TileStatus::Absent);
    EXPECT_EQ(tile, RgbImage(256, 256, FrameSource::kBackground));

    TempDir parts;
    slide_files::write_concatenation(parts);
    EXPECT_EQ(compare(read_whole(raw), read_whole(base_level({parts.path()}))).max, 0);
}

TEST(FrameSource, BrokenFrameIsReportedAndFilledWithBackground) {
    TempDir dir;
    const std::string path = dir.file("broken.dcm");
    // Frame 3 (tile (2, 0)) replaced by bytes that are no JPEG.
    write_variant(data_file("w2d_jpeg.dicom"), path, [](DcmDataset& ds) {
        DcmElement* element = nullptr;
        slide_files::require(ds.findAndGetElement(DCM_PixelData, element).good());
        DcmPixelSequence* seq = nullptr;
        slide_files::require(
            static_cast<DcmPixelData*>(element)->getEncapsulatedRepresentation(EXS_JPEGProcess1, nullptr, seq).good());
        DcmPixelItem* item = nullptr;
        slide_files::require(seq->getItem(item, 3).good());
        const std::vector<Uint8> junk(1000, 0x5A);
        item->putUint8Array(junk.data(), Uint32(junk.size()));
    });
    const WsiLevel level = base_level({path});
    std::vector<std::string> messages;
    FrameSource source([&](const std::string& m) { messages.push_back(m); });
    RgbImage tile(256, 256);
    EXPECT_EQ(source.read_tile(level, 2, 0, tile.view()), TileStatus::Broken);
    EXPECT_EQ(tile, RgbImage(256, 256, FrameSource::kBackground));
    ASSERT_EQ(messages.size(), 1u);
    EXPECT_EQ(messages[0].rfind("frame 3 of " + path + ": ", 0), 0u) << messages[0];
    EXPECT_EQ(source.read_tile(level, 1, 0, tile.view()), TileStatus::Decoded);
    EXPECT_EQ(source.read_tile(level, 3, 0, tile.view()), TileStatus::Decoded);
    EXPECT_EQ(messages.size(), 1u);
}

TEST(FrameSource, VanishedFileIsReportedPerFrame) {
    TempDir dir;
    std::filesystem::copy_file(data_file("w2d_raw.dicom"), dir.file("gone.dcm"));
    const WsiLevel level = base_level({dir.file("gone.dcm")});
    std::filesystem::remove(dir.file("gone.dcm"));
    int broken = -1;
    std::vector<std::string> messages;
    read_whole(level, &broken, [&](const std::string& m) { messages.push_back(m); });
    EXPECT_EQ(broken, 12);
    ASSERT_EQ(messages.size(), 12u);
    EXPECT_NE(messages[0].find("gone.dcm"), std::string::npos);
}

TEST(FrameSource, TruncatedPixelDataIsDescribedThenReportedBroken) {
    TempDir dir;
    // Cut in the middle of the Pixel Data: the description, which stops before it, is unaffected.
    std::filesystem::copy_file(data_file("w2d_raw.dicom"), dir.file("cut.dcm"));
    std::filesystem::resize_file(dir.file("cut.dcm"), 1'000'000);
    const WsiLevel level = base_level({dir.file("cut.dcm")});
    EXPECT_EQ(level.number_of_frames, 12);
    int broken = -1;
    std::vector<std::string> messages;
    const RgbImage image = read_whole(level, &broken, [&](const std::string& m) { messages.push_back(m); });
    EXPECT_EQ(broken, 12);
    EXPECT_EQ(messages.size(), 12u);
    EXPECT_EQ(image.at(0, 0), FrameSource::kBackground);
}

TEST(FrameSource, StripsAndRegionsCropToTheMatrix) {
    const WsiLevel level = base_level({data_file("w2d_raw.dicom")});
    const RgbImage whole = read_whole(level);
    FrameSource source;
    // Last tile row: 715 - 2 * 256 = 203 rows.
    RgbImage strip(957, 203);
    EXPECT_EQ(source.read_tile_row(level, 2, strip.view()), 0);
    for (int y = 0; y < 203; y += 50)
        for (int x = 0; x < 957; x += 77) ASSERT_EQ(strip.at(x, y), whole.at(x, 512 + y));
    // A region across a tile corner and past the matrix's right and bottom edges.
    RgbImage region(100, 40);
    source.read_region(level, 900, 700, region.view());
    EXPECT_EQ(region.at(0, 0), whole.at(900, 700));
    EXPECT_EQ(region.at(56, 14), whole.at(956, 714));
    EXPECT_EQ(region.at(57, 0), FrameSource::kBackground);
    EXPECT_EQ(region.at(0, 15), FrameSource::kBackground);
    // The tile read into a sub-view with a stride: same pixels as read into a tight buffer.
    RgbImage wide(300, 256);
    RgbImage tight(256, 256);
    source.read_tile(level, 1, 1, wide.view().sub(10, 0, 256, 256));
    source.read_tile(level, 1, 1, tight.view());
    EXPECT_EQ(wide.at(10, 0), tight.at(0, 0));
    EXPECT_EQ(wide.at(265, 255), tight.at(255, 255));
}

TEST(FrameSource, RefusesWrongArguments) {
    const WsiLevel level = base_level({data_file("w2d_raw.dicom")});
    FrameSource source;
    RgbImage tile(256, 256), small(10, 10);
    using test::code_of;
    EXPECT_EQ(code_of([&] { source.read_tile(level, 4, 0, tile.view()); }), ErrorCode::InvalidArgument);
    EXPECT_EQ(code_of([&] { source.read_tile(level, 0, -1, tile.view()); }), ErrorCode::InvalidArgument);
    EXPECT_EQ(code_of([&] { source.read_tile(level, 0, 0, small.view()); }), ErrorCode::InvalidArgument);
    EXPECT_EQ(code_of([&] { source.read_tile_row(level, 3, small.view()); }), ErrorCode::InvalidArgument);
    EXPECT_EQ(code_of([&] { source.read_tile_row(level, 0, small.view()); }), ErrorCode::InvalidArgument);
    EXPECT_EQ(code_of([&] { source.read_region(level, -1, 0, small.view()); }), ErrorCode::InvalidArgument);
}

}  // namespace
}  // namespace scalestain
