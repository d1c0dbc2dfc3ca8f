// The DICOM SCP against real peers: DCMTK's echoscu, storescu and dcmsend, and our own store SCU, over
// loopback to a server listening on an ephemeral port.
#include "dicom/net/dicom_server.hpp"

#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <condition_variable>
#include <filesystem>
#include <map>
#include <mutex>
#include <thread>

#include "dicom/net/dimse_status.hpp"
#include "dicom/core/instance_header.hpp"
#include "dicom/net/store_scu.hpp"
#include "net_test_support.hpp"
#include "pipeline/base/error.hpp"
#include "slide_files.hpp"

#include <dcmtk/dcmdata/dcmetinf.h>
#include <dcmtk/dcmnet/assoc.h>

namespace scalestain {
namespace {

namespace fs = std::filesystem;
using slide_files::data_file;

// Keeps a copy of every stored instance (named by SOP Instance UID) and records every callback.
class RecordingHandlers : public StoreHandler, public AssociationObserver {
public:
    explicit RecordingHandlers(std::string store_dir) : store_dir_(std::move(store_dir)) {}

    StoreReply on_store(const IncomingInstance& instance) override {
        if (before_store) before_store(instance);
        fs::copy_file(instance.temp_path, stored_path(instance.sop_instance_uid), fs::copy_options::overwrite_existing);
        std::lock_guard lock(mutex_);
        stored_.push_back(instance);
        return StoreReply::Stored;
    }
    void on_association_started(const AssociationInfo& info) override {
        std::lock_guard lock(mutex_);
        started_.push_back(info);
    }
    void on_association_ended(const AssociationInfo& info, const std::string& how) override {
        std::lock_guard lock(mutex_);
        ended_.emplace_back(info, how);
    }
    void on_handshake_ended(const AssociationInfo& info, HandshakeEnd end, const std::string& failure) override {
        std::lock_guard lock(mutex_);
        handshakes_.push_back({info, failure, end == HandshakeEnd::TimedOut});
    }
    void on_association_rejected(const AssociationInfo& info, const std::string& reason) override {
        std::lock_guard lock(mutex_);
        rejected_.emplace_back(info, reason);
    }
    void on_store_refused(const IncomingInstance& instance, std::uint16_t status, const std::string& why) override {
        std::lock_guard lock(mutex_);
        refused_.push_back({instance, status, why});
    }

    std::string stored_path(const std::string& uid) const { return store_dir_ + "/" + uid + ".dcm"; }
    std::vector<IncomingInstance> stored() const {
        std::lock_guard lock(mutex_);
        return stored_;
    }
    std::vector<std::pair<AssociationInfo, std::string>> rejected() const {
        std::lock_guard lock(mutex_);
        return rejected_;
    }
    std::vector<std::pair<AssociationInfo, std::string>> ended() const {
        std::lock_guard lock(mutex_);
        return ended_;
    }
    struct Handshake {
        AssociationInfo info;
        std::string failure;
        bool timed_out;
    };
    std::vector<Handshake> handshakes() const {
        std::lock_guard lock(mutex_);
        return handshakes_;
    }
    struct Refusal {
        IncomingInstance instance;
        std::uint16_t status;
        std::string why;
    };
    std::vector<Refusal> refused() const {
        std::lock_guard lock(mutex_);
        return refused_;
    }

    std::function<void(const IncomingInstance&)> before_store;
    // C-STORE and association events; no C-FIND, C-MOVE or C-GET.
    DicomServices services() { return DicomServices{this, nullptr, nullptr, this}; }

private:
    std::string store_dir_;
    mutable std::mutex mutex_;
    std::vector<IncomingInstance> stored_;
    std::vector<AssociationInfo> started_;
    std::vector<std::pair<AssociationInfo, std::string>> ended_, rejected_;
    std::vector<Refusal> refused_;
    std::vector<Handshake> handshakes_;
};

// A TCP connection to `address`:`port` that sends `bytes` and then holds; -1 when refused.
int hold_connection(const std::string& address, std::uint16_t port, const std::string& bytes = {}) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in peer{};
    peer.sin_family = AF_INET;
    peer.sin_port = htons(port);
    ::inet_pton(AF_INET, address.c_str(), &peer.sin_addr);
    if (::connect(fd, reinterpret_cast<sockaddr*>(&peer), sizeof(peer)) != 0) {
        ::close(fd);
        return -1;
    }
    if (!bytes.empty()) {
        EXPECT_EQ(::send(fd, bytes.data(), bytes.size(), 0), ssize_t(bytes.size()));
    }
    return fd;
}

// The first 40 bytes of an A-ASSOCIATE-RQ (PS3.8 9.3.2) announcing a 200-byte body.
std::string partial_request() {
    std::string pdu = {0x01, 0x00, 0x00, 0x00, 0x00, char(200), 0x00, 0x01, 0x00, 0x00};
    pdu += "SCALESTAIN      HOLDER";
    pdu.resize(40, ' ');
    return pdu;
}

class DicomServerTest : public ::testing::Test {
protected:
    void start(DicomServerConfig config = {}) {
        fs::create_directories(temp_.file("incoming"));
        fs::create_directories(temp_.file("store"));
        config.port = 0;
        config.temp_directory = temp_.file("incoming");
        config.stop_grace = std::chrono::seconds(2);
        server_ = std::make_unique<DicomServer>(config, handlers_.services());
        server_->start();
        ASSERT_NE(server_->bound_port(), 0);
    }
    std::string peer(const std::string& calling = "TESTSCU") const {
        return "-aet " + calling + " -aec SCALESTAIN 127.0.0.1 " + std::to_string(server_->bound_port());
    }
    StoreScuConfig scu() const {
        StoreScuConfig c;
        c.calling_ae = "TESTSCU";
        c.called_ae = "SCALESTAIN";
        c.host = "127.0.0.1";
        c.port = server_->bound_port();
        return c;
    }
    void expect_identical(const std::string& original) {
        const InstanceHeader header = read_instance_header(original);
        const std::string copy = handlers_.stored_path(header.sop_instance_uid);
        ASSERT_TRUE(fs::exists(copy)) << original;
        EXPECT_TRUE(net_test::dataset_bytes(copy) == net_test::dataset_bytes(original)) << original;
        EXPECT_EQ(read_instance_header(copy).transfer_syntax_uid, header.transfer_syntax_uid) << original;
    }
    std::size_t temp_files_left() const {
        return std::distance(fs::directory_iterator(temp_.file("incoming")), fs::directory_iterator{});
    }

    slide_files::TempDir temp_;
    RecordingHandlers handlers_{temp_.file("store")};
    std::unique_ptr<DicomServer> server_;
};

TEST_F(DicomServerTest, AnswersEcho) {
    start();
    const auto echo = net_test::run("echoscu " + peer());
    EXPECT_EQ(echo.exit_code, 0) << echo.output;
    ASSERT_TRUE(net_test::wait_until([&] { return handlers_.ended().size() == 1; }));
    EXPECT_EQ(handlers_.ended()[0].first.calling_ae, "TESTSCU");
    EXPECT_EQ(handlers_.ended()[0].second, "released");
}

TEST_F(DicomServerTest, StoresEveryTransferSyntaxBitPreserving) {
    start();
    const std::vector<std::string> files = {"hd_sm_image.dcm",      "w2d_raw.dicom",          "ezwsi_camelyon.dcm",
                                            "gmi_camelyon_j2k.dcm", "hd_sm_image_jpegls.dcm", "w2d_jpeg.dicom"};
    std::string args;
    for (const auto& f : files) args += " " + data_file(f);
    const auto sent = net_test::run("dcmsend --decompress-never " + peer() + args);
    ASSERT_EQ(sent.exit_code, 0) << sent.output;
    ASSERT_EQ(handlers_.stored().size(), files.size());
    for (const auto& f : files) expect_identical(data_file(f));
    for (const IncomingInstance& i : handlers_.stored()) {
        const InstanceHeader h = read_instance_header(handlers_.stored_path(i.sop_instance_uid));
        EXPECT_EQ(i.sop_class_uid, "1.2.840.10008.5.1.4.1.1.77.1.6");
        EXPECT_EQ(i.sop_instance_uid, h.sop_instance_uid);
        EXPECT_EQ(i.transfer_syntax_uid, h.transfer_syntax_uid);
        EXPECT_EQ(i.calling_ae, "TESTSCU");
        EXPECT_EQ(i.association_id, handlers_.stored()[0].association_id);  // one association for all
    }
    EXPECT_EQ(temp_files_left(), 0u);
}

TEST_F(DicomServerTest, StorescuWithRequiredContextsOnly) {
    start();
    const auto sent = net_test::run("storescu -R -xy " + peer() + " " + data_file("gmi_camelyon_jpeg.dcm") + " " +
                                    data_file("hd_sm_image.dcm"));
    ASSERT_EQ(sent.exit_code, 0) << sent.output;
    ASSERT_EQ(handlers_.stored().size(), 2u);
    expect_identical(data_file("gmi_camelyon_jpeg.dcm"));
    expect_identical(data_file("hd_sm_image.dcm"));
}

TEST_F(DicomServerTest, RefusesOtherSopClassesAtNegotiation) {
    start();
    const auto sent = net_test::run("storescu -R -nh " + peer() + " " + data_file("hd_sm_annotations.dcm") + " " +
                                    data_file("hd_sm_image.dcm"));
    EXPECT_NE(sent.output.find("No presentation context"), std::string::npos) << sent.output;
    const auto stored = handlers_.stored();
    ASSERT_EQ(stored.size(), 1u);
    EXPECT_EQ(stored[0].sop_instance_uid, read_instance_header(data_file("hd_sm_image.dcm")).sop_instance_uid);

    // Alone, the annotation class leaves nothing to negotiate: the association itself is rejected.
    const auto alone = net_test::run("storescu -R " + peer() + " " + data_file("hd_sm_annotations.dcm"));
    EXPECT_NE(alone.exit_code, 0) << alone.output;
    ASSERT_TRUE(net_test::wait_until([&] { return handlers_.rejected().size() == 1; }));
    EXPECT_EQ(handlers_.rejected()[0].second, "no acceptable presentation context");
    EXPECT_EQ(handlers_.stored().size(), 1u);
}

TEST_F(DicomServerTest, RejectsUnknownCallingAndCalledAe) {
    DicomServerConfig config;
    config.allowed_calling_aes = {"GOODSCU"};
    start(config);
    const auto bad = net_test::run("echoscu " + peer("BADSCU"));
    EXPECT_NE(bad.exit_code, 0);
    EXPECT_NE(bad.output.find("Calling AE Title Not Recognized"), std::string::npos) << bad.output;
    EXPECT_EQ(net_test::run("echoscu " + peer("GOODSCU")).exit_code, 0);
    const auto wrong_called =
        net_test::run("echoscu -aet GOODSCU -aec OTHER 127.0.0.1 " + std::to_string(server_->bound_port()));
    EXPECT_NE(wrong_called.exit_code, 0);
    EXPECT_NE(wrong_called.output.find("Called AE Title Not Recognized"), std::string::npos) << wrong_called.output;
    const auto rejected = handlers_.rejected();
    ASSERT_EQ(rejected.size(), 2u);
    EXPECT_EQ(rejected[0].first.calling_ae, "BADSCU");
    EXPECT_EQ(rejected[0].second, "calling AE title 'BADSCU' is not allowed");
    EXPECT_EQ(rejected[1].second, "called AE title 'OTHER' is not SCALESTAIN");
}

TEST_F(DicomServerTest, RejectsAssociationsBeyondTheLimit) {
    DicomServerConfig config;
    config.max_associations = 2;
    std::mutex m;
    std::condition_variable cv;
    int blocked = 0;
    bool release = false;
    handlers_.before_store = [&](const IncomingInstance&) {
        std::unique_lock lock(m);
        ++blocked;
        cv.notify_all();
        cv.wait(lock, [&] { return release; });
    };
    start(config);
    std::vector<net_test::ToolRun> holders(2);
    std::vector<std::thread> threads;
    const std::vector<std::string> files = {"hd_sm_image.dcm", "hd_sm_image_jpegls.dcm"};
    for (int i = 0; i < 2; ++i)
        threads.emplace_back([&, i] { holders[i] = net_test::run("dcmsend " + peer() + " " + data_file(files[i])); });
    {
        std::unique_lock lock(m);
        ASSERT_TRUE(cv.wait_for(lock, std::chrono::seconds(30), [&] { return blocked == 2; }));
    }
    EXPECT_EQ(server_->active_associations(), 2);
    const auto third = net_test::run("echoscu " + peer());
    EXPECT_NE(third.exit_code, 0) << third.output;
    EXPECT_NE(third.output.find("Local Limit Exceeded"), std::string::npos) << third.output;
    {
        std::lock_guard lock(m);
        release = true;
    }
    cv.notify_all();
    for (auto& t : threads) t.join();
    EXPECT_EQ(holders[0].exit_code, 0) << holders[0].output;
    EXPECT_EQ(holders[1].exit_code, 0) << holders[1].output;
    EXPECT_EQ(handlers_.stored().size(), 2u);
    const auto rejected = handlers_.rejected();
    ASSERT_EQ(rejected.size(), 1u);
    EXPECT_EQ(rejected[0].second, "too many associations (2 of 2)");
    // Once the two are done the limit frees up again.
    ASSERT_TRUE(net_test::wait_until([&] { return server_->active_associations() == 0; }));
    EXPECT_EQ(net_test::run("echoscu " + peer()).exit_code, 0);
}

// Each A-ASSOCIATE-RQ is awaited on its own thread: held partial requests and silent connections neither
// delay an echo nor outlive association_timeout (longer than the echo's bound, so that an echo served only
// after the held handshakes timed out fails it).
TEST_F(DicomServerTest, HeldHandshakesDelayNobodyAndTimeOut) {
    DicomServerConfig config;
    config.association_timeout = std::chrono::seconds(5);
    start(config);
    std::vector<int> held;
    for (int i = 0; i < 3; ++i) held.push_back(hold_connection("127.0.0.1", server_->bound_port(), partial_request()));
    for (int i = 0; i < 2; ++i) held.push_back(hold_connection("127.0.0.1", server_->bound_port()));
    const auto opened = std::chrono::steady_clock::now();
    ASSERT_TRUE(net_test::wait_until([&] { return server_->pending_handshakes() == 5; }, std::chrono::seconds(5)));
    const auto echo = net_test::run("echoscu " + peer());
    const auto echoed = std::chrono::steady_clock::now() - opened;
    EXPECT_EQ(echo.exit_code, 0) << echo.output;
    EXPECT_LT(echoed, std::chrono::seconds(4)) << "echoscu waited for the held handshakes";
    ASSERT_TRUE(net_test::wait_until([&] { return server_->pending_handshakes() == 0; }, std::chrono::seconds(9)));
    EXPECT_GE(std::chrono::steady_clock::now() - opened, std::chrono::milliseconds(4500));
    for (int fd : held) {
        char byte = 0;
        EXPECT_EQ(::recv(fd, &byte, 1, 0), 0) << "the server did not close a held connection";
        ::close(fd);
    }
    int timed_out = 0;
    for (const auto& h : handlers_.handshakes()) {
        if (!h.timed_out) continue;
        ++timed_out;
        EXPECT_EQ(h.failure, "no A-ASSOCIATE-RQ within 5 s");
        EXPECT_EQ(h.info.peer_address, "127.0.0.1");
    }
    EXPECT_EQ(timed_out, 5);
}

// Pending handshakes take slots: over the limit a connection is rejected at once, without its request read.
TEST_F(DicomServerTest, PendingHandshakesCountTowardsTheLimit) {
    DicomServerConfig config;
    config.max_associations = 2;
    config.association_timeout = std::chrono::seconds(3);
    start(config);
    const int first = hold_connection("127.0.0.1", server_->bound_port());
    const int second = hold_connection("127.0.0.1", server_->bound_port());
    ASSERT_TRUE(net_test::wait_until([&] { return server_->pending_handshakes() == 2; }, std::chrono::seconds(5)));
    const auto third = net_test::run("echoscu " + peer());
    EXPECT_NE(third.exit_code, 0) << third.output;
    EXPECT_NE(third.output.find("Local Limit Exceeded"), std::string::npos) << third.output;
    ::close(first);
    ::close(second);
    // Closed by their peer, the two handshakes end and free their slots at once.
    ASSERT_TRUE(net_test::wait_until([&] { return server_->pending_handshakes() == 0; }, std::chrono::seconds(2)));
    EXPECT_EQ(net_test::run("echoscu " + peer()).exit_code, 0);
}

TEST_F(DicomServerTest, ListensOnTheBindAddressOnly) {
    DicomServerConfig config;
    config.bind_address = "127.0.0.1";
    start(config);
    // 127.0.0.2 is loopback too, but another address: a socket bound to 127.0.0.1 does not take it.
    const int other = hold_connection("127.0.0.2", server_->bound_port());
    EXPECT_EQ(other, -1);
    if (other >= 0) ::close(other);
    EXPECT_EQ(net_test::run("echoscu " + peer()).exit_code, 0);
}

TEST_F(DicomServerTest, ListensOnEveryInterfaceByDefault) {
    start();
    const int other = hold_connection("127.0.0.2", server_->bound_port());
    EXPECT_GE(other, 0);
    if (other >= 0) ::close(other);
}

TEST(DicomServerConfigTest, RefusesABindAddressThatIsNoIpv4Literal) {
    slide_files::TempDir temp;
    DicomServerConfig config;
    config.temp_directory = temp.file("");
    for (const char* bad : {"localhost", "", "127.0.0", "::1"}) {
        config.bind_address = bad;
        EXPECT_THROW(DicomServer(config, DicomServices{}), Error) << bad;
    }
}

TEST_F(DicomServerTest, HandlerOutOfResourcesIsA700) {
    handlers_.before_store = [](const IncomingInstance&) {
        throw Error(ErrorCode::ResourceExhausted, "storage below min_free_bytes");
    };
    start();
    const auto sent = net_test::run("storescu -d -R " + peer() + " " + data_file("hd_sm_image.dcm"));
    EXPECT_NE(sent.output.find("DIMSE Status                  : 0xa700"), std::string::npos) << sent.output;
    EXPECT_NE(sent.output.find("storage below min_free_bytes"), std::string::npos) << sent.output;  // Error Comment

    const auto results = send_files(scu(), {data_file("hd_sm_image.dcm")});
    ASSERT_EQ(results.size(), 1u);
    EXPECT_FALSE(results[0].ok);
    EXPECT_EQ(results[0].dimse_status, 0xA700);
    EXPECT_EQ(results[0].message, "Refused: Out of Resources: storage below min_free_bytes");
    EXPECT_EQ(handlers_.refused().size(), 2u);
    EXPECT_EQ(temp_files_left(), 0u);
}

TEST_F(DicomServerTest, FullDiskWhileReceivingIsA700AndTheAssociationGoesOn) {
    // A 1 MiB tmpfs as the receive folder: the 2.3 MB instance runs out of space part-way through.
    fs::create_directories(temp_.file("incoming"));
    if (!slide_files::run_tool("mount -t tmpfs -o size=1m tmpfs " + temp_.file("incoming")))
        GTEST_SKIP() << "cannot mount a tmpfs here (needs root)";
    struct Unmount {
        std::string dir;
        ~Unmount() { slide_files::run_tool("umount " + dir) || slide_files::run_tool("umount -l " + dir); }
    } unmount{temp_.file("incoming")};
    start();
    const std::string big = data_file("w2d_raw.dicom"), small = data_file("hd_sm_image.dcm");
    const auto sent = net_test::run("storescu -d -R --no-halt " + peer() + " " + big + " " + small);
    EXPECT_NE(sent.output.find("DIMSE Status                  : 0xa700"), std::string::npos) << sent.output;
    EXPECT_NE(sent.output.find("no space left"), std::string::npos) << sent.output;  // Error Comment

    const std::vector<RecordingHandlers::Refusal> refused = handlers_.refused();
    ASSERT_EQ(refused.size(), 1u) << sent.output;
    EXPECT_EQ(refused[0].status, 0xA700);
    EXPECT_EQ(refused[0].instance.sop_instance_uid, read_instance_header(big).sop_instance_uid);
    // The next instance on the same association is stored, and the association ends normally.
    ASSERT_EQ(handlers_.stored().size(), 1u) << sent.output;
    expect_identical(small);
    ASSERT_TRUE(net_test::wait_until([&] { return handlers_.ended().size() == 1; }));
    EXPECT_EQ(handlers_.ended()[0].second, "released");
    EXPECT_EQ(temp_files_left(), 0u);  // the partial file is gone
    server_->stop();
}

// Answers every study query with two studies, echoing the query's Patient ID, an image query with one match
// of number attributes (a C-FIND asking for Rows, an AT return key: written as numbers, empty or not, never
// refused for not being strings), and refuses the series level.
class FindHandlers : public RecordingHandlers, public FindHandler {
public:
    using RecordingHandlers::RecordingHandlers;
    DicomServices services() { return DicomServices{this, this, nullptr, this}; }
    void on_find(const Query& query, const MatchSink& sink) override {
        {
            std::lock_guard lock(mutex);
            queries.push_back(query);
        }
        if (query.level == QueryLevel::Image) {
            sink({{{0x0008, 0x0018, "UI", "1.2.3.1.1"},
                   {0x0028, 0x0010, "US", ""},
                   {0x0028, 0x0011, "US", "512"},
                   {0x0028, 0x0009, "AT", ""},
                   {0x0018, 0x9219, "SS", ""},
                   {0x0040, 0xA132, "UL", ""},
                   {0x0018, 0x1318, "FD", ""},
                   {0x0028, 0x0030, "DS", ""}}});
            return;
        }
        if (query.level != QueryLevel::Study) throw Error(ErrorCode::Unsupported, "only STUDY and IMAGE levels");
        for (const char* uid : {"1.2.3.1", "1.2.3.2"})
            if (!sink({{{0x0020, 0x000D, "UI", uid}, {0x0010, 0x0020, "LO", "PAT-7"}}})) return;
    }
    std::mutex mutex;
    std::vector<Query> queries;
};

TEST(DicomServerFind, AnswersStudyRootFindWithPendingMatches) {
    slide_files::TempDir temp;
    fs::create_directories(temp.file("in"));
    FindHandlers handlers(temp.path());
    DicomServerConfig config;
    config.port = 0;
    config.temp_directory = temp.file("in");
    DicomServer server(config, handlers.services());
    server.start();
    const std::string peer = "-aet TESTSCU -aec SCALESTAIN 127.0.0.1 " + std::to_string(server.bound_port());
    const auto found =
        net_test::run("findscu -v -S -k QueryRetrieveLevel=STUDY -k PatientID=PAT-7 -k StudyInstanceUID " + peer);
    EXPECT_EQ(found.exit_code, 0) << found.output;
    EXPECT_NE(found.output.find("Find Response: 1 (Pending)"), std::string::npos) << found.output;
    EXPECT_NE(found.output.find("Find Response: 2 (Pending)"), std::string::npos) << found.output;
    EXPECT_EQ(found.output.find("Find Response: 3 (Pending)"), std::string::npos) << found.output;
    EXPECT_NE(found.output.find("Received Final Find Response (Success)"), std::string::npos) << found.output;
    {
        std::lock_guard lock(handlers.mutex);
        ASSERT_EQ(handlers.queries.size(), 1u);
        const Query& q = handlers.queries[0];
        EXPECT_EQ(q.level, QueryLevel::Study);
        EXPECT_EQ(q.calling_ae, "TESTSCU");
        const std::vector<QueryAttribute> keys = {{0x0010, 0x0020, "LO", "PAT-7"}, {0x0020, 0x000D, "UI", ""}};
        EXPECT_EQ(q.keys, keys);
    }
    const auto image =
        net_test::run("findscu -v -S -k QueryRetrieveLevel=IMAGE -k SOPInstanceUID -k Rows -k Columns " + peer);
    EXPECT_NE(image.output.find("(0028,0011) US 512"), std::string::npos) << image.output;
    EXPECT_NE(image.output.find("Received Final Find Response (Success)"), std::string::npos) << image.output;
    const auto series = net_test::run("findscu -v -S -k QueryRetrieveLevel=SERIES -k SeriesInstanceUID " + peer);
    EXPECT_NE(series.output.find("Received Final Find Response (Refused: SOPClassNotSupported)"), std::string::npos)
        << series.output;
}

TEST_F(DicomServerTest, StopAbortsAnAssociationThatDoesNotFinish) {
    DicomServerConfig config;
    config.dimse_timeout = std::chrono::seconds(600);
    start(config);
    // A peer that negotiates and then stays silent: only stop() can end its association.
    T_ASC_Network* network = nullptr;
    ASSERT_TRUE(ASC_initializeNetwork(NET_REQUESTOR, 0, 30, &network).good());
    T_ASC_Parameters* params = nullptr;
    ASSERT_TRUE(ASC_createAssociationParameters(&params, ASC_DEFAULTMAXPDU).good());
    ASC_setAPTitles(params, "IDLESCU", "SCALESTAIN", nullptr);
    const std::string address = "127.0.0.1:" + std::to_string(server_->bound_port());
    ASC_setPresentationAddresses(params, "localhost", address.c_str());
    const char* syntaxes[] = {UID_LittleEndianExplicitTransferSyntax};
    ASSERT_TRUE(ASC_addPresentationContext(params, 1, UID_VerificationSOPClass, syntaxes, 1).good());
    T_ASC_Association* assoc = nullptr;
    ASSERT_TRUE(ASC_requestAssociation(network, params, &assoc).good());
    ASSERT_TRUE(net_test::wait_until([&] { return server_->active_associations() == 1; }));

    server_->stop();  // grace of 2 s, then the association is aborted
    EXPECT_EQ(server_->active_associations(), 0);
    const auto ended = handlers_.ended();
    ASSERT_EQ(ended.size(), 1u);
    EXPECT_EQ(ended[0].first.calling_ae, "IDLESCU");
    EXPECT_NE(ended[0].second, "released");
    ASC_abortAssociation(assoc);
    ASC_destroyAssociation(&assoc);
    ASC_dropNetwork(&network);
}

// An observer that throws when an association starts, outside any DIMSE operation.
class ThrowingObserver : public AssociationObserver {
public:
    void on_association_started(const AssociationInfo&) override { throw std::runtime_error("observer broke"); }
    void on_association_failed(const AssociationInfo& info, const std::string& what) override {
        std::lock_guard lock(mutex);
        failures.emplace_back(info.calling_ae, what);
    }
    std::size_t count() {
        std::lock_guard lock(mutex);
        return failures.size();
    }
    std::mutex mutex;
    std::vector<std::pair<std::string, std::string>> failures;
};

TEST(DicomServerObserver, AnExceptionOutsideADimseOperationIsReportedAsAFailedAssociation) {
    slide_files::TempDir temp;
    fs::create_directories(temp.file("in"));
    ThrowingObserver observer;
    DicomServerConfig config;
    config.port = 0;
    config.temp_directory = temp.file("in");
    config.stop_grace = std::chrono::seconds(2);
    DicomServer server(config, DicomServices{nullptr, nullptr, nullptr, &observer});
    server.start();
    const std::string echo = "echoscu -aet TESTSCU -aec SCALESTAIN 127.0.0.1 " + std::to_string(server.bound_port());
    net_test::run(echo);
    ASSERT_TRUE(net_test::wait_until([&] { return observer.count() == 1; }));
    {
        std::lock_guard lock(observer.mutex);
        EXPECT_EQ(observer.failures[0], (std::pair<std::string, std::string>{"TESTSCU", "observer broke"}));
    }
    EXPECT_TRUE(net_test::wait_until([&] { return server.active_associations() == 0; }));
    net_test::run(echo);  // the server goes on serving
    EXPECT_TRUE(net_test::wait_until([&] { return observer.count() == 2; }));
    server.stop();
}

}  // namespace
}  // namespace scalestain
