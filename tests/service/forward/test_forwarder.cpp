// The outbox forwarder against a real C-STORE destination (DCMTK's storescp): everything queued arrives
// unchanged, a destination that is down is retried with the outbox's backoff until it comes up, and
// entries left pending by a previous run are sent after a restart.
#include "service/forward/forwarder.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <map>

#include "../dicom/storescp_process.hpp"
#include "catalog_test_support.hpp"
#include "service/common/log.hpp"
#include "service/common/metrics.hpp"
#include "log_capture.hpp"
#include "store_test_support.hpp"

namespace scalestain {
namespace {

using test::LogCapture;

using namespace std::chrono_literals;

const std::vector<std::string> kFiles = {"hd_sm_image.dcm", "w2d_jpeg.dicom", "gmi_camelyon_j2k.dcm"};

OutboxPolicy fast_policy() {
    OutboxPolicy p;
    p.retry_initial = 1s;
    p.retry_max = 2s;
    p.lease = 600s;
    return p;
}

class ForwarderTest : public ::testing::Test {
protected:
    void SetUp() override {
        store_ = std::make_unique<InstanceStore>(dir_ / "store");
        for (const std::string& name : kFiles) uids_.push_back(test::store_data_file(*store_, name).sop_instance_uid);
        outbox_ = std::make_unique<Outbox>(dir_ / "store", fast_policy());
        port_ = net_test::free_port();
        destinations_["pacs"] = {"DEST", "127.0.0.1", port_, {}};
    }
    std::unique_ptr<Forwarder> forwarder() {
        ForwarderOptions options;
        options.calling_ae = "SCALESTAIN";
        options.idle_poll = 100ms;
        options.connect_timeout = 5s;
        return std::make_unique<Forwarder>(*outbox_, destinations_, metrics_, options);
    }
    void enqueue_all(const std::string& destination = "pacs") {
        for (const std::string& uid : uids_) outbox_->enqueue(uid, destination, WallClock::now());
    }
    // SOP Instance UID -> data set bytes.
    static std::map<std::string, std::string> by_uid(const std::vector<std::string>& files) {
        std::map<std::string, std::string> out;
        for (const std::string& f : files) out[read_instance_header(f).sop_instance_uid] = net_test::dataset_bytes(f);
        return out;
    }
    static std::map<std::string, std::string> originals() {
        std::vector<std::string> paths;
        for (const std::string& name : kFiles) paths.push_back(test::data_file(name));
        return by_uid(paths);
    }

    test::TempDir dir_;
    std::unique_ptr<InstanceStore> store_;
    std::unique_ptr<Outbox> outbox_;
    std::vector<std::string> uids_;
    int port_ = 0;
    std::map<std::string, Destination> destinations_;
    MetricsRegistry registry_;
    DaemonMetrics metrics_{registry_};
    LogCapture log_;
};

TEST_F(ForwarderTest, EverythingQueuedArrivesUnchanged) {
    net_test::StoreScpProcess dest("DEST", port_, dir_ / "dest");
    auto f = forwarder();
    f->start();
    enqueue_all();
    f->wake();
    ASSERT_TRUE(net_test::wait_until([&] { return outbox_->depth() == 0; }));
    f->stop();
    EXPECT_EQ(by_uid(dest.received()), originals());
    EXPECT_EQ(metrics_.outbox_depth.value(), 0.0);
    EXPECT_EQ(metrics_.send_failures.value(), 0.0);
    const auto ok = log_.with("event=send_ok");
    EXPECT_EQ(ok.size(), kFiles.size());
    for (const std::string& line : ok) EXPECT_NE(line.find("destination=pacs"), std::string::npos) << line;
}

TEST_F(ForwarderTest, DestinationDownIsRetriedWithBackoffUntilItComesUp) {
    auto f = forwarder();
    enqueue_all();
    f->start();
    // Nothing listens: each pass fails all three; the second failure comes one backoff (1 s) later.
    ASSERT_TRUE(net_test::wait_until([&] { return metrics_.send_failures.value() >= 6; }));
    const OutboxEntry entry = outbox_->get(1);
    EXPECT_EQ(entry.state, OutboxState::Pending);
    EXPECT_GE(entry.attempts, 2);
    EXPECT_NE(entry.last_error.find("DEST@127.0.0.1:" + std::to_string(port_)), std::string::npos) << entry.last_error;
    const auto failed = log_.with("event=send_failed");
    ASSERT_FALSE(failed.empty());
    EXPECT_NE(failed[0].find("destination=pacs"), std::string::npos) << failed[0];
    EXPECT_NE(failed[0].find("reason="), std::string::npos) << failed[0];
    EXPECT_EQ(metrics_.outbox_depth.value(), 3.0);

    net_test::StoreScpProcess dest("DEST", port_, dir_ / "dest");
    ASSERT_TRUE(net_test::wait_until([&] { return outbox_->depth() == 0; }));
    f->stop();
    EXPECT_EQ(by_uid(dest.received()), originals());
}

TEST_F(ForwarderTest, EntriesLeftByAStoppedRunAreSentAfterARestart) {
    enqueue_all();
    // A previous run took the entries (leased for 10 minutes) and died before sending them.
    ASSERT_EQ(outbox_->due(WallClock::now(), 10).size(), kFiles.size());
    outbox_.reset();

    outbox_ = std::make_unique<Outbox>(dir_ / "store", fast_policy());
    EXPECT_EQ(outbox_->recover_at_startup(), kFiles.size());
    net_test::StoreScpProcess dest("DEST", port_, dir_ / "dest");
    auto f = forwarder();
    f->start();
    ASSERT_TRUE(net_test::wait_until([&] { return outbox_->depth() == 0; }));
    f->stop();
    EXPECT_EQ(by_uid(dest.received()), originals());
}

TEST_F(ForwarderTest, UnconfiguredDestinationIsAFailureWithItsReason) {
    outbox_->enqueue(uids_[0], "gone", WallClock::now());
    auto f = forwarder();
    const WallTime now = WallClock::now() + 1s;
    const ForwardPass pass = f->run_once(now);
    EXPECT_EQ(pass.sent, 0u);
    EXPECT_EQ(pass.failed, 1u);
    const OutboxEntry entry = outbox_->get(1);
    EXPECT_EQ(entry.attempts, 1);
    EXPECT_EQ(entry.last_error, "destination 'gone' is not configured");
    EXPECT_EQ(to_index_time(entry.next_attempt_at), to_index_time(now + 1s));  // retry_initial
    EXPECT_EQ(f->run_once(now).failed, 0u);                                    // not due again before the backoff
}

TEST_F(ForwarderTest, AnUncompressedOnlyPeerReceivesEverythingDecoded) {
    net_test::StoreScpProcess dest("DEST", port_, dir_ / "dest", {});  // storescp's default
    auto f = forwarder();
    enqueue_all();
    const ForwardPass pass = f->run_once(WallClock::now());
    EXPECT_EQ(pass.sent, kFiles.size());
    EXPECT_EQ(pass.failed, 0u);
    const auto arrived = by_uid(dest.received());
    ASSERT_EQ(arrived.size(), kFiles.size());
    for (const std::string& uid : uids_) EXPECT_TRUE(arrived.count(uid)) << uid;
    for (const std::string& file : dest.received())
        EXPECT_EQ(read_instance_header(file).transfer_syntax_uid, "1.2.840.10008.1.2.1") << file;
    EXPECT_EQ(log_.with("transcoded=true").size(), 2u);  // the JPEG and the JPEG 2000 files
}

TEST_F(ForwarderTest, APeerAcceptingNoContextEndsTheEntriesFailedAtOnceWithTheReason) {
    // A peer that takes CT images only.
    const std::string config = dir_ / "ct_only.cfg";
    std::ofstream(config) << "[[TransferSyntaxes]]\n[Uncompressed]\nTransferSyntax1 = LocalEndianExplicit\n"
                             "TransferSyntax2 = LittleEndianImplicit\n"
                             "[[PresentationContexts]]\n[CT]\nPresentationContext1 = CTImageStorage\\Uncompressed\n"
                             "PresentationContext2 = VerificationSOPClass\\Uncompressed\n"
                             "[[Profiles]]\n[Default]\nPresentationContexts = CT\n";
    net_test::StoreScpProcess dest("DEST", port_, dir_ / "dest", {"-xf", config, "Default"});
    auto f = forwarder();
    enqueue_all();
    const WallTime now = WallClock::now();
    const ForwardPass pass = f->run_once(now);
    EXPECT_EQ(pass.sent, 0u);
    EXPECT_EQ(pass.failed, kFiles.size());
    for (std::int64_t id = 1; id <= std::int64_t(kFiles.size()); ++id) {
        const OutboxEntry entry = outbox_->get(id);
        EXPECT_EQ(entry.state, OutboxState::Failed);
        EXPECT_EQ(entry.attempts, 1);
        EXPECT_NE(entry.last_error.find("accepted no presentation context"), std::string::npos) << entry.last_error;
    }
    EXPECT_EQ(metrics_.outbox_failed.with({"no_presentation_context"}).value(), double(kFiles.size()));
    EXPECT_EQ(metrics_.outbox_depth.value(), 0.0);
    const auto failed = log_.with("event=send_failed");
    ASSERT_EQ(failed.size(), kFiles.size());
    EXPECT_NE(failed[0].find("state=failed"), std::string::npos) << failed[0];
    EXPECT_EQ(f->run_once(now + 3600s).failed, 0u);  // never retried
    EXPECT_TRUE(dest.received().empty());
    const std::vector<DeliverySummary> deliveries =
        outbox_->deliveries({read_instance_header(test::data_file(kFiles[0])).series_uid});
    ASSERT_FALSE(deliveries.empty());
    EXPECT_GE(deliveries[0].failed, 1);
}

TEST_F(ForwarderTest, TransientFailuresEndFailedAfterMaxAttempts) {
    OutboxPolicy policy = fast_policy();
    policy.max_attempts = 2;
    outbox_ = std::make_unique<Outbox>(dir_ / "store", policy);
    outbox_->enqueue(uids_[0], "pacs", WallClock::now());
    auto f = forwarder();
    const WallTime now = WallClock::now();
    EXPECT_EQ(f->run_once(now).failed, 1u);  // nothing listens
    EXPECT_EQ(outbox_->get(1).state, OutboxState::Pending);
    EXPECT_EQ(f->run_once(now + 10s).failed, 1u);
    EXPECT_EQ(outbox_->get(1).state, OutboxState::Failed);
    EXPECT_EQ(metrics_.outbox_failed.with({"max_attempts"}).value(), 1.0);
    EXPECT_EQ(f->run_once(now + 3600s).failed, 0u);
}

}  // namespace
}  // namespace scalestain
