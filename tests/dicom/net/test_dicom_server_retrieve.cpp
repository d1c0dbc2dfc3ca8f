// C-MOVE and C-GET of the DICOM server (Study Root, and Patient Root as DCMTK's tools propose by default)
// against DCMTK's movescu and getscu, with storescp as the move destination: the exact files arrive (data
// set bytes identical), the counts and statuses are those of PS3.4 C.4.2 / C.4.3. C-GET in each stored
// syntax the peer leads its storage context with; a file the peer has no context for arrives transcoded to
// an uncompressed syntax it accepted, and a file that can go out in no accepted context is a failed
// sub-operation, named in the outcome, with an association that still ends cleanly.
#include <gtest/gtest.h>

#include <signal.h>

#include <filesystem>
#include <map>
#include <mutex>
#include <set>
#include <stdexcept>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>

#include "dicom/net/dicom_server.hpp"
#include "dicom/core/instance_header.hpp"
#include "net_test_support.hpp"
#include "pipeline/base/error.hpp"
#include "slide_files.hpp"
#include "storescp_process.hpp"

namespace scalestain {
namespace {

namespace fs = std::filesystem;
using slide_files::data_file;

// Study "A" of the highdicom files: three WSI series of one instance each (Explicit VR LE twice, JPEG-LS).
const std::vector<std::string> kStudyFiles = {"hd_sm_image.dcm", "hd_sm_image_grayscale.dcm", "hd_sm_image_jpegls.dcm"};

// Serves retrieves from a fixed set of files by their UIDs; resolves "DEST" to `destination_port`.
class RetrieveHandlers : public RetrieveHandler {
public:
    RetrieveHandlers() {
        for (const std::string& name : kStudyFiles) add_file(data_file(name));
        add_file(data_file("w2d_jpeg.dicom"));
        add_file(data_file("w2d_jpeg2000.dicom"));
    }
    void add_file(const std::string& path) {
        std::lock_guard lock(mutex_);
        files_.push_back({path, read_instance_header(path)});
    }
    std::vector<std::string> on_retrieve(const Query& query) override {
        {
            std::lock_guard lock(mutex_);
            queries_.push_back(query);
        }
        std::string uid_key;
        for (const QueryAttribute& k : query.keys) {
            const bool unique = (query.level == QueryLevel::Study && k.group == 0x0020 && k.element == 0x000D) ||
                                (query.level == QueryLevel::Series && k.group == 0x0020 && k.element == 0x000E) ||
                                (query.level == QueryLevel::Image && k.group == 0x0008 && k.element == 0x0018);
            if (unique) uid_key = k.value;
        }
        if (uid_key.empty()) throw Error(ErrorCode::InvalidArgument, "retrieve without its unique key");
        std::vector<std::string> out;
        std::lock_guard lock(mutex_);
        for (const auto& [path, h] : files_) {
            const std::string& uid = query.level == QueryLevel::Study    ? h.study_uid
                                     : query.level == QueryLevel::Series ? h.series_uid
                                                                         : h.sop_instance_uid;
            if (("\\" + uid_key + "\\").find("\\" + uid + "\\") != std::string::npos) out.push_back(path);
        }
        return out;
    }
    std::optional<MoveDestination> resolve_move_destination(const std::string& ae_title) override {
        // LSONLY: the same port, configured to take JPEG-LS Lossless only.
        if (ae_title == "LSONLY")
            return MoveDestination{"127.0.0.1", std::uint16_t(destination_port), {"1.2.840.10008.1.2.4.80"}};
        if (ae_title != "DEST") return std::nullopt;
        return MoveDestination{"127.0.0.1", std::uint16_t(destination_port), {}};
    }
    void on_retrieve_finished(const Query&, const RetrieveOutcome& outcome) override {
        std::lock_guard lock(mutex_);
        outcomes_.push_back(outcome);
    }
    std::vector<Query> queries() const {
        std::lock_guard lock(mutex_);
        return queries_;
    }
    std::vector<RetrieveOutcome> outcomes() const {
        std::lock_guard lock(mutex_);
        return outcomes_;
    }

    int destination_port = 0;

private:
    std::vector<std::pair<std::string, InstanceHeader>> files_;
    mutable std::mutex mutex_;
    std::vector<Query> queries_;
    std::vector<RetrieveOutcome> outcomes_;
};

class DicomServerRetrieveTest : public ::testing::Test {
protected:
    void SetUp() override {
        fs::create_directories(temp_.file("incoming"));
        handlers_.destination_port = net_test::free_port();
        DicomServerConfig config;
        config.port = 0;
        config.temp_directory = temp_.file("incoming");
        config.stop_grace = std::chrono::seconds(2);
        server_ = std::make_unique<DicomServer>(config, DicomServices{nullptr, nullptr, &handlers_, nullptr});
        server_->start();
    }
    std::string peer(const std::string& tool_options) const {
        return tool_options + " -S -aec SCALESTAIN 127.0.0.1 " + std::to_string(server_->bound_port());
    }
    // The tool on its default information model (Patient Root for getscu and movescu).
    std::string default_peer() const { return "-aec SCALESTAIN 127.0.0.1 " + std::to_string(server_->bound_port()); }
    // SOP Instance UID -> data set bytes of every file in `files`.
    static std::map<std::string, std::string> by_uid(const std::vector<std::string>& files) {
        std::map<std::string, std::string> out;
        for (const std::string& f : files) out[read_instance_header(f).sop_instance_uid] = net_test::dataset_bytes(f);
        return out;
    }
    static std::vector<std::string> data_files(const std::vector<std::string>& names) {
        std::vector<std::string> out;
        for (const std::string& n : names) out.push_back(data_file(n));
        return out;
    }
    static std::vector<std::string> files_in(const std::string& dir) {
        std::vector<std::string> out;
        for (const auto& e : fs::directory_iterator(dir))
            if (e.is_regular_file()) out.push_back(e.path().string());
        return out;
    }

    slide_files::TempDir temp_;
    RetrieveHandlers handlers_;
    std::unique_ptr<DicomServer> server_;
};

std::string uid_of(const std::string& name) { return read_instance_header(data_file(name)).sop_instance_uid; }

TEST_F(DicomServerRetrieveTest, MoveOfAStudySendsEveryFileUnchangedToTheDestination) {
    net_test::StoreScpProcess dest("DEST", handlers_.destination_port, temp_.file("dest"));
    const std::string study = read_instance_header(data_file("hd_sm_image.dcm")).study_uid;
    const auto moved = net_test::run("movescu -d " + peer("-aet MOVESCU -aem DEST") +
                                     " -k QueryRetrieveLevel=STUDY -k StudyInstanceUID=" + study);
    ASSERT_EQ(moved.exit_code, 0) << moved.output;
    EXPECT_EQ(by_uid(dest.received()), by_uid(data_files(kStudyFiles)));
    // The pending response announces three sub-operations, the final one reports three completed.
    EXPECT_NE(moved.output.find("Remaining Suboperations       : 3"), std::string::npos) << moved.output;
    EXPECT_NE(moved.output.find("Completed Suboperations       : 3"), std::string::npos) << moved.output;
    EXPECT_EQ(moved.output.find("Failed Suboperations          : 1"), std::string::npos) << moved.output;
    const std::size_t final_response = moved.output.find("Received Final Move Response");
    ASSERT_NE(final_response, std::string::npos) << moved.output;
    EXPECT_NE(moved.output.find("DIMSE Status                  : 0x0000: Success", final_response), std::string::npos)
        << moved.output;
    const auto queries = handlers_.queries();
    ASSERT_EQ(queries.size(), 1u);
    EXPECT_EQ(queries[0].level, QueryLevel::Study);
    EXPECT_EQ(queries[0].calling_ae, "MOVESCU");
}

TEST_F(DicomServerRetrieveTest, MoveOfImagesByUidList) {
    net_test::StoreScpProcess dest("DEST", handlers_.destination_port, temp_.file("dest"));
    const auto moved = net_test::run("movescu -v " + peer("-aet MOVESCU -aem DEST") +
                                     " -k QueryRetrieveLevel=IMAGE -k SOPInstanceUID=" + uid_of("w2d_jpeg.dicom") +
                                     "\\\\" + uid_of("hd_sm_image_jpegls.dcm"));
    ASSERT_EQ(moved.exit_code, 0) << moved.output;
    EXPECT_EQ(by_uid(dest.received()), by_uid(data_files({"w2d_jpeg.dicom", "hd_sm_image_jpegls.dcm"})));
}

TEST_F(DicomServerRetrieveTest, UnknownMoveDestinationIsA801) {
    const auto moved = net_test::run("movescu -d " + peer("-aet MOVESCU -aem NOWHERE") +
                                     " -k QueryRetrieveLevel=SERIES -k SeriesInstanceUID=1.2.3");
    EXPECT_NE(moved.output.find("0xa801"), std::string::npos) << moved.output;
    EXPECT_TRUE(handlers_.queries().empty());  // refused before any lookup
}

TEST_F(DicomServerRetrieveTest, DestinationDownFailsEverySubOperationWithA702) {
    // Nothing listens on the destination port.
    const std::string series = read_instance_header(data_file("hd_sm_image.dcm")).series_uid;
    const auto moved = net_test::run("movescu -d " + peer("-aet MOVESCU -aem DEST") +
                                     " -k QueryRetrieveLevel=SERIES -k SeriesInstanceUID=" + series);
    EXPECT_NE(moved.output.find("0xa702"), std::string::npos) << moved.output;
    EXPECT_NE(moved.output.find(uid_of("hd_sm_image.dcm")), std::string::npos) << moved.output;  // failed UID list
}

TEST_F(DicomServerRetrieveTest, RetrieveWithoutUniqueKeyIsRefusedWithTheHandlersStatus) {
    const auto moved =
        net_test::run("movescu -d " + peer("-aet MOVESCU -aem DEST") + " -k QueryRetrieveLevel=SERIES -k Modality=SM");
    EXPECT_NE(moved.output.find("0xa900"), std::string::npos) << moved.output;
}

TEST_F(DicomServerRetrieveTest, GetReturnsFilesOnTheSameAssociation) {
    const std::string out = temp_.file("got");
    fs::create_directories(out);
    const std::string series = read_instance_header(data_file("hd_sm_image.dcm")).series_uid;
    const auto got = net_test::run("getscu -v +B -od " + out + " " + peer("-aet GETSCU") +
                                   " -k QueryRetrieveLevel=SERIES -k SeriesInstanceUID=" + series);
    ASSERT_EQ(got.exit_code, 0) << got.output;
    EXPECT_EQ(by_uid(files_in(out)), by_uid(data_files({"hd_sm_image.dcm"})));
    EXPECT_NE(got.output.find("Received C-GET Response (Success)"), std::string::npos) << got.output;
    EXPECT_NE(got.output.find("Number of Completed Suboperations : 1"), std::string::npos) << got.output;
    EXPECT_NE(got.output.find("Number of Failed Suboperations    : 0"), std::string::npos) << got.output;
}

// The PixelData bytes of `path` (native pixel data only).
std::string native_pixels(const std::string& path) {
    DcmFileFormat file;
    if (file.loadFile(path.c_str()).bad()) throw std::runtime_error("cannot load " + path);
    const Uint8* pixels = nullptr;
    unsigned long size = 0;
    if (file.getDataset()->findAndGetUint8Array(DCM_PixelData, pixels, &size).bad() || pixels == nullptr)
        throw std::runtime_error(path + " has no native Pixel Data");
    return std::string(reinterpret_cast<const char*>(pixels), size);
}

TEST_F(DicomServerRetrieveTest, GetDeliversEachStoredSyntaxUnchangedWhenThePeerLeadsWithIt) {
    // An RLE variant of the highdicom image, made by DCMTK's encoder under a new SOP Instance UID. Explicit
    // item and sequence lengths, as DCMTK writes a data set on the wire.
    const std::string rle_tool_output = temp_.file("rle-tool.dcm"), rle = temp_.file("rle.dcm");
    ASSERT_TRUE(slide_files::run_tool("dcmcrle " + data_file("hd_sm_image.dcm") + " " + rle_tool_output));
    DcmFileFormat variant;
    ASSERT_TRUE(variant.loadFile(rle_tool_output.c_str()).good());
    slide_files::new_instance_uid(*variant.getDataset());
    ASSERT_TRUE(variant.saveFile(rle.c_str(), EXS_RLELossless, EET_ExplicitLength).good());
    ASSERT_EQ(read_instance_header(rle).transfer_syntax_uid, "1.2.840.10008.1.2.5");
    handlers_.add_file(rle);

    // getscu offers one storage context per SOP class, led by the syntax its option prefers.
    const std::vector<std::pair<std::string, std::string>> cases = {
        {data_file("w2d_jpeg.dicom"), "+xy"},          // JPEG baseline
        {data_file("w2d_jpeg2000.dicom"), "+xv"},      // JPEG 2000 lossless
        {data_file("hd_sm_image_jpegls.dcm"), "+xt"},  // JPEG-LS lossless
        {rle, "+xr"},                                  // RLE lossless
        {data_file("hd_sm_image.dcm"), ""},            // Explicit VR Little Endian (getscu's default)
    };
    for (std::size_t i = 0; i < cases.size(); ++i) {
        const auto& [file, option] = cases[i];
        SCOPED_TRACE(file);
        const std::string out = temp_.file("got-" + std::to_string(i));
        fs::create_directories(out);
        const auto got = net_test::run(
            "getscu -v +B " + option + " -od " + out + " " + peer("-aet GETSCU") +
            " -k QueryRetrieveLevel=IMAGE -k SOPInstanceUID=" + read_instance_header(file).sop_instance_uid);
        ASSERT_EQ(got.exit_code, 0) << got.output;
        EXPECT_EQ(by_uid(files_in(out)), by_uid({file})) << got.output;
        EXPECT_NE(got.output.find("Received C-GET Response (Success)"), std::string::npos) << got.output;
    }
}

TEST_F(DicomServerRetrieveTest, GetDecodesALosslessFileThePeerHasNoContextFor) {
    // getscu proposes only uncompressed syntaxes by default: the JPEG-LS lossless file goes out decoded.
    const std::string out = temp_.file("got");
    fs::create_directories(out);
    const std::string study = read_instance_header(data_file("hd_sm_image.dcm")).study_uid;
    const auto got = net_test::run("getscu -v +B -od " + out + " " + peer("-aet GETSCU") +
                                   " -k QueryRetrieveLevel=STUDY -k StudyInstanceUID=" + study);
    ASSERT_EQ(got.exit_code, 0) << got.output;
    EXPECT_NE(got.output.find("Received C-GET Response (Success)"), std::string::npos) << got.output;
    EXPECT_NE(got.output.find("Number of Completed Suboperations : 3"), std::string::npos) << got.output;
    std::map<std::string, std::string> received;
    for (const std::string& f : files_in(out)) received[read_instance_header(f).sop_instance_uid] = f;
    ASSERT_EQ(received.size(), 3u) << got.output;
    for (const char* name : {"hd_sm_image.dcm", "hd_sm_image_grayscale.dcm"})
        EXPECT_EQ(net_test::dataset_bytes(received.at(uid_of(name))), net_test::dataset_bytes(data_file(name))) << name;

    // The decoded instance: Explicit VR Little Endian, pixels as DCMTK's own dcmdjpls decodes the original.
    const std::string decoded = received.at(uid_of("hd_sm_image_jpegls.dcm"));
    EXPECT_EQ(read_instance_header(decoded).transfer_syntax_uid, "1.2.840.10008.1.2.1");
    const std::string reference = temp_.file("reference.dcm");
    ASSERT_TRUE(slide_files::run_tool("dcmdjpls " + data_file("hd_sm_image_jpegls.dcm") + " " + reference));
    EXPECT_EQ(native_pixels(decoded), native_pixels(reference));
}

// The value of attribute `tag` of the file at `path`, "" when absent.
std::string attribute(const std::string& path, const DcmTagKey& tag) {
    DcmFileFormat file;
    if (file.loadFile(path.c_str()).bad()) throw std::runtime_error("cannot load " + path);
    OFString value;
    file.getDataset()->findAndGetOFStringArray(tag, value);
    return value.c_str();
}

TEST_F(DicomServerRetrieveTest, DefaultGetscuReceivesJpegAndJpeg2000FilesTranscoded) {
    // getscu on its defaults: Patient Root, uncompressed storage contexts only (+B only keeps what arrives
    // bit for bit). The JPEG and JPEG 2000 files go out transcoded to Explicit VR Little Endian, the
    // uncompressed one unchanged.
    const std::string out = temp_.file("got");
    fs::create_directories(out);
    const auto got = net_test::run("getscu -v +B -od " + out + " " + default_peer() +
                                   " -k QueryRetrieveLevel=IMAGE -k SOPInstanceUID=" + uid_of("w2d_jpeg2000.dicom") +
                                   "\\\\" + uid_of("w2d_jpeg.dicom") + "\\\\" + uid_of("hd_sm_image.dcm"));
    ASSERT_EQ(got.exit_code, 0) << got.output;
    EXPECT_NE(got.output.find("Received C-GET Response (Success)"), std::string::npos) << got.output;
    EXPECT_NE(got.output.find("Number of Completed Suboperations : 3"), std::string::npos) << got.output;
    EXPECT_EQ(got.output.find("Release Failed"), std::string::npos) << got.output;
    std::map<std::string, std::string> received;
    for (const std::string& f : files_in(out)) received[read_instance_header(f).sop_instance_uid] = f;
    ASSERT_EQ(received.size(), 3u) << got.output;
    EXPECT_EQ(net_test::dataset_bytes(received.at(uid_of("hd_sm_image.dcm"))),
              net_test::dataset_bytes(data_file("hd_sm_image.dcm")));

    // JPEG 2000 lossless: the pixels of the uncompressed original of the same image.
    const std::string j2k = received.at(uid_of("w2d_jpeg2000.dicom"));
    EXPECT_EQ(read_instance_header(j2k).transfer_syntax_uid, "1.2.840.10008.1.2.1");
    EXPECT_EQ(native_pixels(j2k), native_pixels(data_file("w2d_raw.dicom")));
    // Lossy JPEG: the pixels DCMTK's own decoder makes of it, still marked lossy.
    const std::string jpeg = received.at(uid_of("w2d_jpeg.dicom"));
    const std::string reference = temp_.file("reference.dcm");
    ASSERT_TRUE(slide_files::run_tool("dcmdjpeg " + data_file("w2d_jpeg.dicom") + " " + reference));
    EXPECT_EQ(native_pixels(jpeg), native_pixels(reference));
    EXPECT_EQ(attribute(jpeg, DCM_LossyImageCompression), "01");
    EXPECT_EQ(attribute(jpeg, DCM_LossyImageCompressionMethod).rfind("ISO_10918_1", 0), 0u);

    const auto queries = handlers_.queries();
    ASSERT_EQ(queries.size(), 1u);
    EXPECT_EQ(queries[0].model, QueryModel::PatientRoot);
    const auto outcomes = handlers_.outcomes();
    ASSERT_EQ(outcomes.size(), 1u);
    EXPECT_EQ(outcomes[0].completed, 3u);
    EXPECT_EQ(outcomes[0].failed, 0u);
    EXPECT_TRUE(outcomes[0].move_destination.empty());
    // Nothing transcoded stays behind in the temporary folder.
    EXPECT_TRUE(files_in(temp_.file("incoming")).empty());
}

TEST_F(DicomServerRetrieveTest, GetThatThePeerCanTakeNothingOfFailsEverySubOperationAndEndsCleanly) {
    // getscu +xr leads its one storage context with RLE, which the server accepts: nothing stored here is RLE
    // and nothing is encoded to RLE, so every sub-operation fails, naming the class and the stored syntax.
    const std::string out = temp_.file("got");
    fs::create_directories(out);
    const auto got = net_test::run("getscu -d +xr -od " + out + " " + default_peer() +
                                   " -k QueryRetrieveLevel=IMAGE -k SOPInstanceUID=" + uid_of("w2d_jpeg2000.dicom") +
                                   "\\\\" + uid_of("w2d_jpeg.dicom") + "\\\\" + uid_of("hd_sm_image.dcm"));
    EXPECT_TRUE(files_in(out).empty());
    EXPECT_NE(got.output.find("0xa702"), std::string::npos) << got.output;
    EXPECT_NE(got.output.find("Number of Failed Suboperations    : 3"), std::string::npos) << got.output;
    // The Error Comment (64 characters at most) names the SOP class and the syntax of the first failure (the
    // handler lists the uncompressed file first).
    EXPECT_NE(got.output.find("[1.2.840.10008.5.1.4.1.1.77.1.6 1.2.840.10008.1.2.1 no context]"), std::string::npos)
        << got.output;
    // DCMTK's getscu never reads a C-GET response's data set: an identifier would break its release.
    EXPECT_EQ(got.output.find("Release Failed"), std::string::npos) << got.output;
    EXPECT_EQ(got.output.find("P-Data PDU arrived"), std::string::npos) << got.output;
    const auto outcomes = handlers_.outcomes();
    ASSERT_EQ(outcomes.size(), 1u);
    EXPECT_EQ(outcomes[0].failed, 3u);
    EXPECT_EQ(outcomes[0].completed, 0u);
    ASSERT_EQ(outcomes[0].failures.size(), 3u);
    std::map<std::string, std::string> reasons;
    for (const RetrieveOutcome::Failure& f : outcomes[0].failures) reasons[f.sop_instance_uid] = f.reason;
    ASSERT_EQ(reasons.count(uid_of("w2d_jpeg2000.dicom")), 1u);
    EXPECT_NE(reasons[uid_of("w2d_jpeg2000.dicom")].find("1.2.840.10008.1.2.4.90"), std::string::npos);
}

TEST_F(DicomServerRetrieveTest, DefaultMovescuSendsToADestinationTakingOnlyUncompressedSyntaxes) {
    // movescu as typed (Patient Root) to a storescp on its defaults (uncompressed syntaxes only).
    const std::string dir = temp_.file("dest");
    fs::create_directories(dir);
    const auto started = net_test::run("storescp -aet DEST -od " + dir + " " +
                                       std::to_string(handlers_.destination_port) + " >/dev/null 2>&1 & echo $!");
    const int pid = std::stoi(started.output);
    ASSERT_TRUE(net_test::wait_until([&] {
        return net_test::run("echoscu -aec DEST 127.0.0.1 " + std::to_string(handlers_.destination_port)).exit_code ==
               0;
    }));
    const auto moved = net_test::run("movescu -v -aem DEST " + default_peer() +
                                     " -k QueryRetrieveLevel=IMAGE -k SOPInstanceUID=" + uid_of("w2d_jpeg2000.dicom") +
                                     "\\\\" + uid_of("w2d_jpeg.dicom"));
    ::kill(pid, SIGTERM);
    ASSERT_EQ(moved.exit_code, 0) << moved.output;
    std::map<std::string, std::string> received;
    for (const std::string& f : files_in(dir)) received[read_instance_header(f).sop_instance_uid] = f;
    ASSERT_EQ(received.size(), 2u) << moved.output;
    EXPECT_EQ(native_pixels(received.at(uid_of("w2d_jpeg2000.dicom"))), native_pixels(data_file("w2d_raw.dicom")));
    EXPECT_EQ(attribute(received.at(uid_of("w2d_jpeg.dicom")), DCM_LossyImageCompression), "01");
    const auto queries = handlers_.queries();
    ASSERT_EQ(queries.size(), 1u);
    EXPECT_EQ(queries[0].model, QueryModel::PatientRoot);
    const auto outcomes = handlers_.outcomes();
    ASSERT_EQ(outcomes.size(), 1u);
    EXPECT_EQ(outcomes[0].completed, 2u);
    EXPECT_EQ(outcomes[0].move_destination, "DEST");
}

TEST_F(DicomServerRetrieveTest, MoveOfAFileTheDestinationCannotTakeNamesItsClassAndSyntax) {
    // The destination takes JPEG-LS only: the JPEG-LS file goes, the JPEG 2000 one cannot (nothing is
    // encoded to another compressed syntax): its Error Comment names its class and syntax.
    const std::string dir = temp_.file("dest");
    fs::create_directories(dir);
    const auto started = net_test::run("storescp +xt -aet LSONLY -od " + dir + " " +
                                       std::to_string(handlers_.destination_port) + " >/dev/null 2>&1 & echo $!");
    const int pid = std::stoi(started.output);
    ASSERT_TRUE(net_test::wait_until([&] {
        return net_test::run("echoscu -aec LSONLY 127.0.0.1 " + std::to_string(handlers_.destination_port)).exit_code ==
               0;
    }));
    const auto moved = net_test::run("movescu -d -aem LSONLY " + default_peer() +
                                     " -k QueryRetrieveLevel=IMAGE -k SOPInstanceUID=" + uid_of("w2d_jpeg2000.dicom") +
                                     "\\\\" + uid_of("hd_sm_image_jpegls.dcm"));
    ::kill(pid, SIGTERM);
    EXPECT_EQ(files_in(dir).size(), 1u) << moved.output;
    EXPECT_NE(moved.output.find("0xb000"), std::string::npos) << moved.output;
    EXPECT_NE(moved.output.find("[1.2.840.10008.5.1.4.1.1.77.1.6 1.2.840.10008.1.2.4.90 no codec]"), std::string::npos)
        << moved.output;
    EXPECT_NE(moved.output.find(uid_of("w2d_jpeg2000.dicom")), std::string::npos) << moved.output;  // failed UID list
    const auto outcomes = handlers_.outcomes();
    ASSERT_EQ(outcomes.size(), 1u);
    EXPECT_EQ(outcomes[0].completed, 1u);
    ASSERT_EQ(outcomes[0].failures.size(), 1u);
    EXPECT_EQ(outcomes[0].failures[0].sop_instance_uid, uid_of("w2d_jpeg2000.dicom"));
}

TEST_F(DicomServerRetrieveTest, StoreStillAcceptedWithoutRoleSelection) {
    // The storage contexts allow the SCP role for C-GET; a plain sender proposing no role still stores.
    const auto sent = net_test::run("storescu -R -d -aet SENDER -aec SCALESTAIN 127.0.0.1 " +
                                    std::to_string(server_->bound_port()) + " " + data_file("hd_sm_image.dcm"));
    // Without a store handler the store is refused (0x0122), which shows the context was accepted and the
    // C-STORE reached the server.
    EXPECT_NE(sent.output.find("0x0122"), std::string::npos) << sent.output;
}

}  // namespace
}  // namespace scalestain
