// The intake check on real files and on variants of them with one attribute broken: each variant must be
// refused with its fault and the attribute named first in the message; every real VL WSI file in
// tests/data passes.
#include <gtest/gtest.h>

#include <fstream>
#include <iterator>

#include <dcmtk/dcmdata/dcpixel.h>
#include <dcmtk/dcmdata/dcpixseq.h>
#include <dcmtk/dcmdata/dcpxitem.h>

#include "dicom/read/instance_validator.hpp"
#include "slide_files.hpp"

namespace scalestain {
namespace {

using slide_files::data_file;
using slide_files::TempDir;
using slide_files::write_variant;

struct Expected {
    InstanceFault fault;
    std::string attribute;
};

// The problem of `source` after `edit`, written to a scratch file.
std::optional<InstanceProblem> problem_of(const std::string& source, const std::function<void(DcmDataset&)>& edit) {
    slide_files::TempDir dir;
    const std::string path = dir.file("variant.dcm");
    write_variant(data_file(source), path, edit);
    return validate_instance_file(path);
}

void expect_refused(const std::optional<InstanceProblem>& p, InstanceFault fault, const std::string& attribute) {
    ASSERT_TRUE(p.has_value()) << "accepted, expected a refusal naming " << attribute;
    EXPECT_EQ(int(p->fault), int(fault)) << p->message();
    EXPECT_EQ(p->attribute, attribute) << p->message();
    EXPECT_EQ(p->message().rfind(attribute + ": ", 0), 0u) << p->message();
}

TEST(InstanceValidator, RealWsiFilesPass) {
    for (const char* name :
         {"w2d_raw.dicom", "w2d_jpeg.dicom", "w2d_jpeg2000.dicom", "ezwsi_camelyon.dcm", "gmi_camelyon_j2k.dcm",
          "gmi_camelyon_jpeg.dcm", "hd_sm_image.dcm", "hd_sm_image_jpegls.dcm"}) {
        const auto p = validate_instance_file(data_file(name));
        EXPECT_FALSE(p.has_value()) << name << ": " << (p ? p->message() : "");
    }
}

TEST(InstanceValidator, SixteenBitsAreUnsupported) {
    expect_refused(validate_instance_file(data_file("hd_sm_image_grayscale.dcm")), InstanceFault::Unsupported,
                   "Bits Allocated (0028,0100)");
}

TEST(InstanceValidator, OtherSopClassesAreUnsupported) {
    for (const char* name : {"hd_seg_image_sm_dots_tiled_full.dcm", "hd_sm_annotations.dcm"})
        expect_refused(validate_instance_file(data_file(name)), InstanceFault::Unsupported,
                       "SOP Class UID (0008,0016)");
}

// HTJ2K files are read by `scalestain convert`, but not taken in from peers (their decoder aborts on some
// damaged codestreams). The file: pydicom and ojph_compress (tests/dicom/read/htj2k_slide.py).
TEST(InstanceValidator, Htj2kIsUnsupportedAtIntake) {
    TempDir dir;
    const std::string script = std::string(SCALESTAIN_TEST_DATA) + "/../dicom/read/htj2k_slide.py";
    ASSERT_TRUE(slide_files::run_tool("/usr/bin/python3 " + script + " " + data_file("w2d_raw.dicom") + " " +
                                      dir.file("htj2k.dcm") + " " + dir.path()));
    expect_refused(validate_instance_file(dir.file("htj2k.dcm")), InstanceFault::Unsupported,
                   "Transfer Syntax UID (0002,0010)");
}

TEST(InstanceValidator, FrameDimensions) {
    for (const char* value : {"0", "65535"}) {
        const InstanceFault fault =
            std::string(value) == "0" ? InstanceFault::IodViolation : InstanceFault::Unsupported;
        expect_refused(problem_of("w2d_raw.dicom", [&](DcmDataset& ds) { ds.putAndInsertString(DCM_Rows, value); }),
                       fault, "Rows (0028,0010)");
        expect_refused(problem_of("w2d_raw.dicom", [&](DcmDataset& ds) { ds.putAndInsertString(DCM_Columns, value); }),
                       fault, "Columns (0028,0011)");
    }
}

TEST(InstanceValidator, NumberOfFramesAgainstTiledFull) {
    // 957 x 715 in 256 x 256 tiles: 4 x 3 = 12 frames, nothing else.
    for (const char* value : {"0", "2147483647", "17", "7"}) {
        expect_refused(
            problem_of("w2d_raw.dicom", [&](DcmDataset& ds) { ds.putAndInsertString(DCM_NumberOfFrames, value); }),
            InstanceFault::IodViolation, "Number of Frames (0028,0008)");
    }
}

TEST(InstanceValidator, TotalPixelMatrix) {
    expect_refused(
        problem_of("w2d_raw.dicom", [](DcmDataset& ds) { ds.putAndInsertUint32(DCM_TotalPixelMatrixColumns, 0); }),
        InstanceFault::IodViolation, "Total Pixel Matrix Columns (0048,0006)");
    expect_refused(problem_of("w2d_raw.dicom",
                              [](DcmDataset& ds) { ds.putAndInsertUint32(DCM_TotalPixelMatrixRows, 1000000000); }),
                   InstanceFault::Unsupported, "Total Pixel Matrix Rows (0048,0007)");
    const auto size = check_image_size(256, 256, 1000000000, 1000000000);
    ASSERT_TRUE(size.has_value());
    EXPECT_EQ(size->fault, InstanceFault::Unsupported);
    EXPECT_FALSE(check_image_size(256, 256, kMaxTotalPixelMatrixSide, kMaxTotalPixelMatrixSide).has_value());
}

TEST(InstanceValidator, PixelFormat) {
    expect_refused(problem_of("w2d_raw.dicom", [](DcmDataset& ds) { ds.putAndInsertUint16(DCM_SamplesPerPixel, 0); }),
                   InstanceFault::IodViolation, "Samples per Pixel (0028,0002)");
    expect_refused(problem_of("w2d_raw.dicom", [](DcmDataset& ds) { ds.putAndInsertUint16(DCM_BitsAllocated, 7); }),
                   InstanceFault::IodViolation, "Bits Allocated (0028,0100)");
    expect_refused(problem_of("w2d_raw.dicom", [](DcmDataset& ds) { ds.putAndInsertUint16(DCM_BitsAllocated, 16); }),
                   InstanceFault::Unsupported, "Bits Allocated (0028,0100)");
    expect_refused(
        problem_of("w2d_raw.dicom",
                   [](DcmDataset& ds) { ds.putAndInsertString(DCM_PhotometricInterpretation, "PALETTE COLOR"); }),
        InstanceFault::Unsupported, "Photometric Interpretation (0028,0004)");
    expect_refused(
        problem_of("w2d_raw.dicom",
                   [](DcmDataset& ds) { ds.putAndInsertString(DCM_PhotometricInterpretation, "MONOCHROME2"); }),
        InstanceFault::IodViolation, "Samples per Pixel (0028,0002)");
}

TEST(InstanceValidator, PixelData) {
    expect_refused(problem_of("w2d_raw.dicom", [](DcmDataset& ds) { delete ds.remove(DCM_PixelData); }),
                   InstanceFault::IodViolation, "Pixel Data (7FE0,0010)");
    // Native: one frame's bytes short.
    expect_refused(problem_of("w2d_raw.dicom",
                              [](DcmDataset& ds) {
                                  const Uint8* pixels = nullptr;
                                  unsigned long size = 0;
                                  slide_files::require(ds.findAndGetUint8Array(DCM_PixelData, pixels, &size).good());
                                  const std::vector<Uint8> cut(pixels, pixels + size - 256 * 256 * 3);
                                  ds.putAndInsertUint8Array(DCM_PixelData, cut.data(), cut.size());
                              }),
                   InstanceFault::CannotUnderstand, "Pixel Data (7FE0,0010)");
    // Encapsulated: a fragment short of the 12 frames.
    expect_refused(problem_of("w2d_jpeg.dicom",
                              [](DcmDataset& ds) {
                                  DcmElement* element = nullptr;
                                  slide_files::require(ds.findAndGetElement(DCM_PixelData, element).good());
                                  DcmPixelSequence* fragments = nullptr;
                                  slide_files::require(
                                      static_cast<DcmPixelData*>(element)
                                          ->getEncapsulatedRepresentation(ds.getOriginalXfer(), nullptr, fragments)
                                          .good());
                                  DcmPixelItem* last = nullptr;
                                  slide_files::require(fragments->remove(last, fragments->card() - 1).good());
                                  delete last;
                                  // Keep the Basic Offset Table consistent: clear it.
                                  DcmPixelItem* table = nullptr;
                                  slide_files::require(fragments->getItem(table, 0).good());
                                  table->putUint8Array(nullptr, 0);
                              }),
                   InstanceFault::CannotUnderstand, "Pixel Data (7FE0,0010)");
}

// The encapsulated bytes of w2d_jpeg with its File Meta Information claiming Explicit VR Little Endian:
// what a peer sends when it puts a JPEG data set on a native presentation context.
TEST(InstanceValidator, EncodingAgainstTransferSyntax) {
    slide_files::TempDir dir;
    const std::string path = dir.file("mismatch.dcm");
    DcmFileFormat file;
    ASSERT_TRUE(file.loadFile(data_file("w2d_jpeg.dicom").c_str()).good());
    ASSERT_TRUE(file.loadAllDataIntoMemory().good());
    // Written as Explicit VR Little Endian while the pixel data stays encapsulated: DCMTK writes the
    // encapsulated representation it holds, so the header and the encoding disagree.
    ASSERT_TRUE(file.saveFile(path.c_str(), EXS_JPEGProcess1).good());
    // Patch the meta header's syntax in place (same length: both UIDs padded to 22 bytes).
    std::ifstream in(path, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    in.close();
    const std::string jpeg = std::string("1.2.840.10008.1.2.4.50");
    const std::string explicit_le = std::string("1.2.840.10008.1.2.1\0\0\0", 22);
    const auto at = bytes.find(jpeg);
    ASSERT_NE(at, std::string::npos);
    bytes.replace(at, jpeg.size(), explicit_le);
    std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
    expect_refused(validate_instance_file(path), InstanceFault::CannotUnderstand, "Pixel Data (7FE0,0010)");
}

TEST(InstanceValidator, TiledSparseNeedsPlanePositions) {
    expect_refused(
        problem_of("w2d_raw.dicom",
                   [](DcmDataset& ds) { ds.putAndInsertString(DCM_DimensionOrganizationType, "TILED_SPARSE"); }),
        InstanceFault::IodViolation, "Per-Frame Functional Groups Sequence (5200,9230)");
    expect_refused(
        problem_of("w2d_raw.dicom",
                   [](DcmDataset& ds) {
                       slide_files::make_sparse(ds, true);
                       DcmItem* groups = nullptr;
                       slide_files::require(
                           ds.findOrCreateSequenceItem(DCM_PerFrameFunctionalGroupsSequence, groups, 5).good());
                       delete groups->remove(DCM_PlanePositionSlideSequence);
                   }),
        InstanceFault::IodViolation, "Plane Position (Slide) Sequence (0048,021A)");
    EXPECT_FALSE(problem_of("w2d_raw.dicom", [](DcmDataset& ds) { slide_files::make_sparse(ds, true); }).has_value());
}

// w2d_raw with the value of UI element `tag` replaced by `raw`, byte for byte: DCMTK would normalise a value
// it writes, so the file is patched after writing a placeholder of the same length.
std::string with_raw_uid(const slide_files::TempDir& dir, const DcmTagKey& tag, const std::string& raw) {
    const std::string path = dir.file("uid.dcm");
    const std::string padded = raw.size() % 2 ? raw + std::string(1, '\0') : raw;
    const std::string placeholder = std::string(padded.size(), '7');
    write_variant(data_file("w2d_raw.dicom"), path,
                  [&](DcmDataset& ds) { ds.putAndInsertString(tag, placeholder.c_str()); });
    std::ifstream in(path, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    in.close();
    std::string element = {char(tag.getGroup() & 0xFF),
                           char(tag.getGroup() >> 8),
                           char(tag.getElement() & 0xFF),
                           char(tag.getElement() >> 8),
                           'U',
                           'I',
                           char(padded.size()),
                           0};
    const auto at = bytes.find(element + placeholder);
    if (at == std::string::npos) throw std::runtime_error("placeholder UID not found");
    bytes.replace(at + element.size(), padded.size(), padded);
    std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
    return path;
}

TEST(InstanceValidator, UidsAreCheckedAsSent) {
    slide_files::TempDir dir;
    for (const std::string& uid :
         std::vector<std::string>{"1.2 3", "1.2\n3", "1.02.3", "1.2.3.", std::string(65, '1')}) {
        expect_refused(validate_instance_file(with_raw_uid(dir, DCM_SOPInstanceUID, uid)), InstanceFault::IodViolation,
                       "SOP Instance UID (0008,0018)");
    }
    expect_refused(validate_instance_file(with_raw_uid(dir, DCM_SeriesInstanceUID, std::string("1.2.3\0/../../X", 14))),
                   InstanceFault::IodViolation, "Series Instance UID (0020,000E)");
    expect_refused(validate_instance_file(with_raw_uid(dir, DCM_StudyInstanceUID, "1.2 3")),
                   InstanceFault::IodViolation, "Study Instance UID (0020,000D)");
    // The patching itself keeps a valid UID valid.
    EXPECT_FALSE(validate_instance_file(with_raw_uid(dir, DCM_SOPInstanceUID, "1.2.3")).has_value());
}

TEST(InstanceValidator, BytesEntryPointAgreesWithFiles) {
    std::ifstream in(data_file("w2d_jpeg.dicom"), std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_FALSE(
        validate_instance_bytes(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()).has_value());
    const auto cut = validate_instance_bytes(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size() / 2);
    ASSERT_TRUE(cut.has_value());
    EXPECT_EQ(cut->fault, InstanceFault::CannotUnderstand);
}

}  // namespace
}  // namespace scalestain
