// The instance transcoder that C-GET and C-MOVE send through when a peer does not take an instance as stored:
// its native Pixel Data is checked against the pixels of the same slide decoded independently (the
// uncompressed original for lossless syntaxes, DCMTK's own JPEG decoder for lossy JPEG), and a lossy source
// keeps its lossy history.
#include "dicom/read/instance_transcoder.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcxfer.h>

#include "error_code.hpp"
#include "pipeline/base/error.hpp"
#include "slide_files.hpp"

namespace scalestain {
namespace {

using slide_files::data_file;
using slide_files::run_tool;
using slide_files::TempDir;

constexpr const char* kExplicit = "1.2.840.10008.1.2.1";
constexpr const char* kImplicit = "1.2.840.10008.1.2";

struct Native {
    std::string syntax, photometric, lossy, methods, ratios, sop_instance_uid;
    long planar = -1;
    std::vector<std::uint8_t> pixels;
};

// What DCMTK reads from a file in a native syntax.
Native read_native(const std::string& path) {
    DcmFileFormat file;
    EXPECT_TRUE(file.loadFile(path.c_str()).good()) << path;
    DcmDataset& ds = *file.getDataset();
    Native n;
    n.syntax = DcmXfer(ds.getOriginalXfer()).getXferID();
    OFString value;
    auto get = [&](const DcmTagKey& tag) {
        value.clear();
        ds.findAndGetOFStringArray(tag, value);
        return std::string(value.c_str());
    };
    n.photometric = get(DCM_PhotometricInterpretation);
    n.lossy = get(DCM_LossyImageCompression);
    n.methods = get(DCM_LossyImageCompressionMethod);
    n.ratios = get(DCM_LossyImageCompressionRatio);
    n.sop_instance_uid = get(DCM_SOPInstanceUID);
    Uint16 planar = 0;
    if (ds.findAndGetUint16(DCM_PlanarConfiguration, planar).good()) n.planar = planar;
    const Uint8* bytes = nullptr;
    unsigned long count = 0;
    EXPECT_TRUE(ds.findAndGetUint8Array(DCM_PixelData, bytes, &count).good()) << path;
    if (bytes) n.pixels.assign(bytes, bytes + count);
    return n;
}

std::string bytes_of(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), {}};
}

TEST(InstanceTranscoder, Jpeg2000LosslessDecodesToTheOriginalPixels) {
    TempDir dir;
    const std::string out = dir.file("j2k.dcm");
    transcode_instance(data_file("w2d_jpeg2000.dicom"), kExplicit, out);
    const Native got = read_native(out), original = read_native(data_file("w2d_raw.dicom"));
    EXPECT_EQ(got.syntax, kExplicit);
    EXPECT_EQ(got.photometric, "RGB");
    EXPECT_EQ(got.planar, 0);
    ASSERT_EQ(got.pixels.size(), original.pixels.size());
    EXPECT_TRUE(got.pixels == original.pixels);
    EXPECT_EQ(got.lossy, "00");  // a lossless source stays lossless
}

TEST(InstanceTranscoder, RleDecodesToTheOriginalPixelsInImplicitVr) {
    TempDir dir;
    const std::string rle = dir.file("rle.dcm"), out = dir.file("out.dcm");
    ASSERT_TRUE(run_tool("dcmcrle " + data_file("w2d_raw.dicom") + " " + rle));
    transcode_instance(rle, kImplicit, out);
    const Native got = read_native(out), original = read_native(data_file("w2d_raw.dicom"));
    EXPECT_EQ(got.syntax, kImplicit);
    ASSERT_EQ(got.pixels.size(), original.pixels.size());
    EXPECT_TRUE(got.pixels == original.pixels);
}

TEST(InstanceTranscoder, LossyJpegMatchesDcmtksDecoderAndKeepsItsLossyHistory) {
    TempDir dir;
    const std::string source = dir.file("jpeg.dcm"), reference = dir.file("dcmdjpeg.dcm"), out = dir.file("out.dcm");
    // A JPEG source that does not record its compression itself: the transcoder must say it was lossy.
    slide_files::write_variant(data_file("w2d_jpeg.dicom"), source, [](DcmDataset& ds) {
        delete ds.remove(DCM_LossyImageCompression);
        delete ds.remove(DCM_LossyImageCompressionMethod);
        delete ds.remove(DCM_LossyImageCompressionRatio);
    });
    ASSERT_TRUE(run_tool("dcmdjpeg +te " + source + " " + reference));  // DCMTK's IJG decoder, YCbCr to RGB
    transcode_instance(source, kExplicit, out);
    const Native got = read_native(out), want = read_native(reference);
    EXPECT_EQ(got.photometric, "RGB");
    EXPECT_EQ(want.photometric, "RGB");
    ASSERT_EQ(got.pixels.size(), want.pixels.size());
    std::size_t differing = 0;
    int worst = 0;
    for (std::size_t i = 0; i < got.pixels.size(); ++i) {
        const int d = std::abs(int(got.pixels[i]) - int(want.pixels[i]));
        differing += d != 0;
        worst = std::max(worst, d);
    }
    EXPECT_EQ(differing, 0u) << "worst difference " << worst;
    EXPECT_EQ(got.lossy, "01");
    EXPECT_EQ(got.methods, "ISO_10918_1");
    EXPECT_FALSE(got.ratios.empty());
    EXPECT_EQ(got.sop_instance_uid, read_native(reference).sop_instance_uid);
}

TEST(InstanceTranscoder, LossyJpegKeepsTheRecordedHistory) {
    TempDir dir;
    const std::string out = dir.file("out.dcm");
    transcode_instance(data_file("w2d_jpeg.dicom"), kExplicit, out);
    DcmFileFormat source;
    ASSERT_TRUE(source.loadFile(data_file("w2d_jpeg.dicom").c_str()).good());
    OFString methods, ratios;
    source.getDataset()->findAndGetOFStringArray(DCM_LossyImageCompressionMethod, methods);
    source.getDataset()->findAndGetOFStringArray(DCM_LossyImageCompressionRatio, ratios);
    const Native got = read_native(out);
    EXPECT_EQ(got.lossy, "01");
    if (!methods.empty()) {
        EXPECT_EQ(got.methods, methods.c_str());
    }
    if (!ratios.empty()) {
        EXPECT_EQ(got.ratios, ratios.c_str());
    }
}

TEST(InstanceTranscoder, TheSinkGetsTheFileBytesAndTheStoredSyntaxPassesUnchanged) {
    TempDir dir;
    const std::string out = dir.file("out.dcm");
    const std::uint64_t size = transcode_instance(data_file("hd_sm_image_jpegls.dcm"), kExplicit, out);
    std::string streamed;
    transcode_instance(data_file("hd_sm_image_jpegls.dcm"), kExplicit, [&](std::span<const std::uint8_t> bytes) {
        streamed.append(reinterpret_cast<const char*>(bytes.data()), bytes.size());
    });
    EXPECT_EQ(streamed.size(), size);
    EXPECT_TRUE(streamed == bytes_of(out));
    EXPECT_EQ(read_native(out).pixels.size(), 10u * 10u * 3u * 25u);

    std::string same;
    transcode_instance(data_file("w2d_jpeg.dicom"), "1.2.840.10008.1.2.4.50",
                       [&](std::span<const std::uint8_t> bytes) { same.append(bytes.begin(), bytes.end()); });
    EXPECT_TRUE(same == bytes_of(data_file("w2d_jpeg.dicom")));
}

TEST(InstanceTranscoder, RefusesATargetItCannotWriteAndLeavesNoFile) {
    TempDir dir;
    const std::string out = dir.file("out.dcm");
    EXPECT_EQ(test::code_of([&] { transcode_instance(data_file("w2d_raw.dicom"), "1.2.840.10008.1.2.4.50", out); }),
              ErrorCode::Unsupported);
    EXPECT_FALSE(std::filesystem::exists(out));
    EXPECT_TRUE(is_transcode_target(kExplicit));
    EXPECT_FALSE(is_transcode_target("1.2.840.10008.1.2.4.90"));
}

}  // namespace
}  // namespace scalestain
