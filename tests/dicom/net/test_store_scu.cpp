// The C-STORE SCU against DCMTK's storescp, started by the test on a free loopback port.
#include "dicom/net/store_scu.hpp"

#include <gtest/gtest.h>

#include <signal.h>

#include <filesystem>
#include <fstream>
#include <map>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>

#include "dicom/core/instance_header.hpp"
#include "dicom/net/transfer_syntax_plan.hpp"
#include "net_test_support.hpp"
#include "pipeline/base/error.hpp"
#include "slide_files.hpp"
#include "error_code.hpp"

namespace scalestain {
namespace {

namespace fs = std::filesystem;
using slide_files::data_file;

// storescp in the background; killed (by its process id) on destruction.
class StoreScp {
public:
    StoreScp(const std::string& options, const std::string& folder) : port_(net_test::free_port()) {
        const auto started = net_test::run("storescp -aet DEST " + options + " -od " + folder + " " +
                                           std::to_string(port_) + " >/dev/null 2>&1 & echo $!");
        pid_ = std::stoi(started.output);
        const std::string echo = "echoscu -aec DEST 127.0.0.1 " + std::to_string(port_);
        ready_ = net_test::wait_until([&] { return net_test::run(echo).exit_code == 0; });
    }
    ~StoreScp() {
        if (pid_ > 0) ::kill(pid_, SIGTERM);
    }
    bool ready() const { return ready_; }
    StoreScuConfig scu() const {
        StoreScuConfig c;
        c.calling_ae = "SCALESTAIN";
        c.called_ae = "DEST";
        c.host = "127.0.0.1";
        c.port = std::uint16_t(port_);
        return c;
    }

private:
    int port_;
    int pid_ = -1;
    bool ready_ = false;
};

// The files storescp wrote, by SOP Instance UID.
std::map<std::string, std::string> received(const std::string& folder) {
    std::map<std::string, std::string> files;
    for (const auto& entry : fs::directory_iterator(folder))
        files[read_instance_header(entry.path().string()).sop_instance_uid] = entry.path().string();
    return files;
}

TEST(StoreScu, SendsFilesBitPreservingInTheirOwnTransferSyntax) {
    slide_files::TempDir dir;
    StoreScp peer("+B +xa", dir.path());
    ASSERT_TRUE(peer.ready());
    const std::vector<std::string> files = {data_file("hd_sm_image.dcm"), data_file("w2d_jpeg.dicom"),
                                            data_file("gmi_camelyon_j2k.dcm"), data_file("hd_sm_image_jpegls.dcm"),
                                            data_file("hd_sm_annotations.dcm")};
    const auto results = send_files(peer.scu(), files);
    ASSERT_EQ(results.size(), files.size());
    for (const SendResult& r : results) {
        EXPECT_TRUE(r.ok) << r.path << ": " << r.message;
        EXPECT_EQ(r.dimse_status, 0) << r.path;
        EXPECT_EQ(r.message, "Success");
    }
    const auto arrived = received(dir.path());
    ASSERT_EQ(arrived.size(), files.size());
    for (const std::string& f : files) {
        const InstanceHeader h = read_instance_header(f);
        ASSERT_TRUE(arrived.count(h.sop_instance_uid)) << f;
        const std::string& copy = arrived.at(h.sop_instance_uid);
        EXPECT_EQ(read_instance_header(copy).transfer_syntax_uid, h.transfer_syntax_uid) << f;
        EXPECT_TRUE(net_test::dataset_bytes(copy) == net_test::dataset_bytes(f)) << f;
    }
}

TEST(StoreScu, ReportsUnreadableFilesAndSendsTheRestDecodedWhereThePeerNeedsIt) {
    slide_files::TempDir dir;
    fs::create_directories(dir.file("in"));
    StoreScp peer("", dir.file("in"));  // storescp's default: uncompressed transfer syntaxes only
    ASSERT_TRUE(peer.ready());
    const std::string garbage = dir.file("garbage.dcm");
    std::ofstream(garbage) << "not a DICOM file";
    const auto results = send_files(peer.scu(), {garbage, data_file("w2d_jpeg.dicom"), data_file("hd_sm_image.dcm")});
    ASSERT_EQ(results.size(), 3u);
    EXPECT_FALSE(results[0].ok);
    EXPECT_EQ(results[0].dimse_status, 0);
    EXPECT_EQ(results[0].failure, SendFailure::Unreadable);
    EXPECT_TRUE(is_permanent(results[0].failure));
    EXPECT_NE(results[0].message.find("not a DICOM file"), std::string::npos) << results[0].message;
    // JPEG baseline, which the peer does not take, goes out decoded by DCMTK's JPEG decoder.
    EXPECT_TRUE(results[1].ok) << results[1].message;
    EXPECT_TRUE(results[1].transcoded);
    EXPECT_EQ(results[1].transfer_syntax, kExplicitVrLittleEndianUid);
    EXPECT_TRUE(results[2].ok) << results[2].message;
    EXPECT_FALSE(results[2].transcoded);
    const auto arrived = received(dir.file("in"));
    ASSERT_EQ(arrived.size(), 2u);
    for (const char* name : {"w2d_jpeg.dicom", "hd_sm_image.dcm"}) {
        const std::string uid = read_instance_header(data_file(name)).sop_instance_uid;
        ASSERT_TRUE(arrived.count(uid)) << name;
        EXPECT_EQ(read_instance_header(arrived.at(uid)).transfer_syntax_uid, kExplicitVrLittleEndianUid) << name;
    }
}

// Pixel Data of the file at `path` decoded to Explicit VR Little Endian, as bytes.
std::string decoded_pixels(const std::string& path) {
    DcmFileFormat file;
    EXPECT_TRUE(file.loadFile(path.c_str()).good()) << path;
    DcmDataset& ds = *file.getDataset();
    EXPECT_TRUE(ds.chooseRepresentation(EXS_LittleEndianExplicit, nullptr).good()) << path;
    DcmElement* element = nullptr;
    Uint8* bytes = nullptr;
    if (ds.findAndGetElement(DCM_PixelData, element).bad() || element->getUint8Array(bytes).bad() || !bytes) return {};
    return std::string(reinterpret_cast<const char*>(bytes), element->getLength());
}

TEST(StoreScu, DecodesRleJpegLsAndJpeg2000LosslesslyForAnUncompressedOnlyPeer) {
    slide_files::TempDir dir;
    fs::create_directories(dir.file("in"));
    const std::string rle = dir.file("rle.dcm");
    const auto encoded = net_test::run("dcmcrle " + data_file("hd_sm_image.dcm") + " " + rle);
    ASSERT_EQ(encoded.exit_code, 0) << encoded.output;
    ASSERT_EQ(read_instance_header(rle).transfer_syntax_uid, "1.2.840.10008.1.2.5");
    StoreScp peer("", dir.file("in"));
    ASSERT_TRUE(peer.ready());
    const std::vector<std::string> files = {rle, data_file("hd_sm_image_jpegls.dcm"), data_file("w2d_jpeg2000.dicom")};
    const auto results = send_files(peer.scu(), files);
    ASSERT_EQ(results.size(), files.size());
    for (const SendResult& r : results) {
        EXPECT_TRUE(r.ok) << r.path << ": " << r.message;
        EXPECT_TRUE(r.transcoded) << r.path;
        EXPECT_EQ(r.transfer_syntax, kExplicitVrLittleEndianUid) << r.path;
    }
    const auto arrived = received(dir.file("in"));
    // The lossless files decode to the pixels of their uncompressed originals.
    const std::map<std::string, std::string> reference = {{rle, data_file("hd_sm_image.dcm")},
                                                          {files[1], data_file("hd_sm_image.dcm")},
                                                          {files[2], data_file("w2d_raw.dicom")}};
    for (const std::string& f : files) {
        const std::string uid = read_instance_header(f).sop_instance_uid;
        ASSERT_TRUE(arrived.count(uid)) << f;
        const std::string& copy = arrived.at(uid);
        EXPECT_EQ(read_instance_header(copy).transfer_syntax_uid, kExplicitVrLittleEndianUid) << f;
        const std::string pixels = decoded_pixels(copy);
        EXPECT_FALSE(pixels.empty()) << f;
        EXPECT_TRUE(pixels == decoded_pixels(reference.at(f))) << f;
    }
}

TEST(StoreScu, APeerAcceptingNoProposedContextIsAPermanentFailure) {
    slide_files::TempDir dir;
    fs::create_directories(dir.file("in"));
    // A peer that takes CT images only.
    std::ofstream(dir.file("ct_only.cfg"))
        << "[[TransferSyntaxes]]\n[Uncompressed]\nTransferSyntax1 = LocalEndianExplicit\n"
           "TransferSyntax2 = LittleEndianImplicit\n[[PresentationContexts]]\n[CT]\n"
           "PresentationContext1 = CTImageStorage\\Uncompressed\n"
           "PresentationContext2 = VerificationSOPClass\\Uncompressed\n[[Profiles]]\n[Default]\n"
           "PresentationContexts = CT\n";
    StoreScp peer("-xf " + dir.file("ct_only.cfg") + " Default", dir.file("in"));
    ASSERT_TRUE(peer.ready());
    const auto results = send_files(peer.scu(), {data_file("hd_sm_image.dcm")});
    ASSERT_EQ(results.size(), 1u);
    EXPECT_FALSE(results[0].ok);
    EXPECT_EQ(results[0].failure, SendFailure::NoPresentationContext);
    EXPECT_TRUE(is_permanent(results[0].failure));
    EXPECT_EQ(results[0].message, "DEST@127.0.0.1:" + std::to_string(peer.scu().port) +
                                      " accepted no presentation context for SOP class 1.2.840.10008.5.1.4.1.1.77.1.6"
                                      " in any proposed transfer syntax (1.2.840.10008.1.2.1, 1.2.840.10008.1.2)");
    EXPECT_TRUE(received(dir.file("in")).empty());
}

TEST(StoreScu, TheConfiguredTransferSyntaxesOrderAndLimitTheProposal) {
    slide_files::TempDir dir;
    fs::create_directories(dir.file("in"));
    StoreScp peer("+B +xa", dir.file("in"));
    ASSERT_TRUE(peer.ready());
    StoreScuConfig config = peer.scu();
    config.transfer_syntaxes = transfer_syntaxes_from_names({"implicit", "uncompressed"});
    const auto results = send_files(config, {data_file("hd_sm_image_jpegls.dcm")});
    ASSERT_EQ(results.size(), 1u);
    EXPECT_TRUE(results[0].ok) << results[0].message;
    EXPECT_EQ(results[0].transfer_syntax, kImplicitVrLittleEndianUid);
    const auto arrived = received(dir.file("in"));
    ASSERT_EQ(arrived.size(), 1u);
    EXPECT_EQ(read_instance_header(arrived.begin()->second).transfer_syntax_uid, kImplicitVrLittleEndianUid);

    // A destination that takes JPEG 2000 only: an uncompressed file cannot go there, and is not even sent.
    config.transfer_syntaxes = transfer_syntaxes_from_names({"j2k"});
    const auto refused = send_files(config, {data_file("hd_sm_image.dcm")});
    ASSERT_EQ(refused.size(), 1u);
    EXPECT_FALSE(refused[0].ok);
    EXPECT_EQ(refused[0].failure, SendFailure::CannotTranscode);
    EXPECT_NE(refused[0].message.find("cannot be sent in any of the transfer syntaxes configured"), std::string::npos)
        << refused[0].message;
}

TEST(StoreScu, UnreachablePeerThrowsIoNamingIt) {
    StoreScuConfig c;
    c.called_ae = "NOBODY";
    c.host = "127.0.0.1";
    c.port = std::uint16_t(net_test::free_port());
    {
        const test::ThrownError e = test::error_of([&] { send_files(c, {data_file("hd_sm_image.dcm")}); });
        EXPECT_EQ(e.code, ErrorCode::Io);
        EXPECT_NE(e.message.find("NOBODY@127.0.0.1:" + std::to_string(c.port)), std::string::npos) << e.message;
    }
}

TEST(StoreScu, RefusesBadConfiguration) {
    StoreScuConfig c;
    c.called_ae = "AN_AE_TITLE_TOO_LONG";
    c.host = "127.0.0.1";
    EXPECT_THROW(send_files(c, {}), Error);
    c.called_ae = "DEST";
    c.host = "";
    EXPECT_THROW(send_files(c, {}), Error);
}

}  // namespace
}  // namespace scalestain
