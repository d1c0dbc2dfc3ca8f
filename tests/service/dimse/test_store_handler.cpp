// The daemon's C-STORE path end to end within one process: a Daemon on ephemeral ports (real SQLite
// index and files), instances from tests/data/dicom sent with the project's C-STORE SCU, and the status
// each one gets on the wire, where it is filed, and the metrics, logs and series activity it leaves.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "dicom/net/dimse_status.hpp"
#include "dicom/net/store_scu.hpp"
#include "service/daemon/daemon.hpp"
#include "service/store/instance_catalog.hpp"
#include "service/jobs/job_queue.hpp"
#include "service/common/log.hpp"
#include "service/dimse/store_handler.hpp"
#include "log_capture.hpp"
#include "store_test_support.hpp"

namespace scalestain {
namespace {

using test::LogCapture;

using test::read_bytes;
using test::TempDir;
using test::write_bytes;

const std::string kJpeg = std::string(SCALESTAIN_TEST_DATA) + "/dicom/w2d_jpeg.dicom";
const std::string kJpegSop = "1.2.276.0.7230010.3.1.4.296485632.4444.1646683084.97879";
const std::string kJpegSeries = "1.2.276.0.7230010.3.1.3.296485632.4444.1646683084.97878";
const std::string kRaw = std::string(SCALESTAIN_TEST_DATA) + "/dicom/w2d_raw.dicom";
const std::string kRawSop = "1.2.276.0.7230010.3.1.4.296485376.51.1646689308.999332";

Config daemon_config(const std::string& storage) {
    Config c;
    c.dicom.port = 0;
    c.http.port = 0;
    c.storage.path = storage;
    c.storage.min_free_bytes = 0;
    c.jobs.stable_seconds = 3600;  // no conversion while this test looks at the store
    return c;
}

std::vector<SendResult> send(Daemon& daemon, const std::vector<std::string>& files) {
    StoreScuConfig scu;
    scu.calling_ae = "TESTSCU";
    scu.called_ae = daemon.config().dicom.ae_title;
    scu.host = "127.0.0.1";
    scu.port = daemon.dicom_port();
    return send_files(scu, files);
}

std::size_t files_under(const std::string& folder) {
    std::size_t n = 0;
    std::error_code ec;
    for (auto it = std::filesystem::recursive_directory_iterator(folder, ec);
         it != std::filesystem::recursive_directory_iterator(); ++it)
        n += it->is_regular_file();
    return n;
}

TEST(RefusalReason, NamesEveryStoreStatusOfTheTable) {
    EXPECT_EQ(refusal_reason(store_failure_status(ErrorCode::ResourceExhausted).code), "out_of_resources");
    EXPECT_EQ(refusal_reason(store_failure_status(ErrorCode::CorruptData).code), "cannot_understand");
    EXPECT_EQ(refusal_reason(store_failure_status(ErrorCode::Unsupported).code), "sop_class_not_supported");
    EXPECT_EQ(refusal_reason(store_failure_status(ErrorCode::Io).code), "processing_failure");
    EXPECT_EQ(refusal_reason(dimse::kDataSetMismatch), "data_set_mismatch");
    EXPECT_EQ(refusal_reason(store_failure_status(ErrorCode::Conflict).code), "duplicate_sop_instance");
}

TEST(StoreHandler, StoresOnceAndAnswersSuccessForAnIdenticalResend) {
    TempDir dir;
    LogCapture log;
    Daemon daemon(daemon_config(dir / "storage"));
    daemon.start();

    const auto first = send(daemon, {kJpeg});
    ASSERT_EQ(first.size(), 1u);
    EXPECT_TRUE(first[0].ok) << first[0].message;
    EXPECT_EQ(first[0].dimse_status, dimse::kSuccess);

    const auto stored = daemon.catalog().find_instance(kJpegSop);
    ASSERT_TRUE(stored.has_value());
    EXPECT_EQ(stored->meta.series_instance_uid, kJpegSeries);
    EXPECT_EQ(stored->meta.calling_ae, "TESTSCU");
    EXPECT_EQ(stored->meta.transfer_syntax_uid, "1.2.840.10008.1.2.4.50");
    EXPECT_EQ(stored->provenance.origin, Origin::Received);
    // Bit-preserving: the data set is the sender's; the stored file ends with the same bytes.
    const std::string source = read_bytes(kJpeg), copy = read_bytes(stored->path);
    ASSERT_GE(copy.size(), 1000u);
    EXPECT_EQ(copy.substr(copy.size() - 1000), source.substr(source.size() - 1000));

    const auto again = send(daemon, {kJpeg});
    ASSERT_EQ(again.size(), 1u);
    EXPECT_EQ(again[0].dimse_status, dimse::kSuccess);
    EXPECT_EQ(daemon.catalog().instances_of_series(kJpegSeries).size(), 1u);
    EXPECT_EQ(files_under(dir / "storage/instances"), 1u);
    EXPECT_EQ(files_under(dir / "storage/tmp"), 0u);

    EXPECT_EQ(daemon.metrics().instances_received.value(), 2.0);
    EXPECT_EQ(daemon.metrics().bytes_received.value(), 2.0 * double(copy.size()));
    EXPECT_TRUE(log.has({"event=instance_stored", "sop=" + kJpegSop, "calling_ae=TESTSCU"}));
    EXPECT_TRUE(log.has({"event=instance_duplicate", "sop=" + kJpegSop}));
    EXPECT_TRUE(log.has({"event=association_started", "calling_ae=TESTSCU"}));
    EXPECT_TRUE(log.has({"event=association_ended", "how=released"}));

    // The new instance made its series active: due once stable, not before.
    const auto now = WallClock::now();
    EXPECT_EQ(daemon.queue().due_series(now, std::chrono::seconds(3600)), std::vector<std::string>{});
    EXPECT_EQ(daemon.queue().due_series(now + std::chrono::seconds(1), std::chrono::seconds(0)),
              std::vector<std::string>{kJpegSeries});
    daemon.stop();
    EXPECT_EQ(daemon.metrics().associations_active.value(), 0.0);
}

TEST(StoreHandler, RefusesAMalformedInstanceAndKeepsTheRestOfTheAssociation) {
    TempDir dir;
    LogCapture log;
    // w2d_raw with one digit of its Study Instance UID turned into a letter: still parsable DICOM, but
    // the UID breaks PS3.5 9.1 (and cannot become a folder name): refused at intake as a data set that
    // does not match its SOP class.
    std::string bytes = read_bytes(kRaw);
    const std::string study = "1.2.276.0.7230010.3.1.2.296485376.51.1646689307.999330";
    const std::size_t at = bytes.find(study);
    ASSERT_NE(at, std::string::npos);
    bytes[at + study.size() - 1] = 'x';
    const std::string bad = dir / "bad-study-uid.dcm";
    write_bytes(bad, bytes);

    Daemon daemon(daemon_config(dir / "storage"));
    daemon.start();
    const auto results = send(daemon, {bad, kJpeg});
    ASSERT_EQ(results.size(), 2u);
    EXPECT_FALSE(results[0].ok);
    EXPECT_EQ(results[0].dimse_status, dimse::kDataSetMismatch) << results[0].message;
    EXPECT_NE(results[0].message.find("Study Instance UID (0020,000D)"), std::string::npos) << results[0].message;
    EXPECT_TRUE(results[1].ok) << results[1].message;
    EXPECT_FALSE(daemon.catalog().find_instance(kRawSop).has_value());
    EXPECT_TRUE(daemon.catalog().find_instance(kJpegSop).has_value());
    EXPECT_EQ(daemon.metrics().instances_refused.with({"data_set_mismatch"}).value(), 1.0);
    EXPECT_EQ(daemon.metrics().instances_received.value(), 1.0);
    EXPECT_TRUE(log.has({"event=instance_refused", "sop=" + kRawSop, "status=0xA900", "reason=data_set_mismatch"}));
    EXPECT_EQ(files_under(dir / "storage/tmp"), 0u);
}

// One policy for both front ends: other content under a stored SOP Instance UID is refused with 0x0111
// (Duplicate SOP Instance, PS3.7 C.5.8), the stored file stays the first, and the refused object is kept
// in conflicts/ for the administrator, logged with its file and the reason.
TEST(StoreHandler, RefusesOtherContentUnderAStoredUidAndKeepsItApart) {
    TempDir dir;
    LogCapture log;
    const std::string first = read_bytes(kJpeg);
    const std::string modified = test::with_jpeg_byte_changed(first);
    const std::string modified_path = dir / "modified.dcm";
    write_bytes(modified_path, modified);

    Daemon daemon(daemon_config(dir / "storage"));
    daemon.start();
    const auto results = send(daemon, {kJpeg, modified_path, kJpeg});
    ASSERT_EQ(results.size(), 3u);
    EXPECT_EQ(results[0].dimse_status, dimse::kSuccess) << results[0].message;
    EXPECT_FALSE(results[1].ok);
    EXPECT_EQ(results[1].dimse_status, 0x0111) << results[1].message;
    EXPECT_NE(results[1].message.find("other content is already stored"), std::string::npos) << results[1].message;
    EXPECT_EQ(results[2].dimse_status, dimse::kSuccess) << "an identical re-send is still a success";

    const auto stored = daemon.catalog().find_instance(kJpegSop);
    ASSERT_TRUE(stored.has_value());
    const std::string on_disk = read_bytes(stored->path);
    EXPECT_EQ(on_disk.substr(on_disk.size() - 3000), first.substr(first.size() - 3000)) << "the first stays";
    EXPECT_EQ(files_under(dir / "storage/instances"), 1u);
    EXPECT_EQ(daemon.catalog().conflict_count(), 1);
    std::vector<std::string> kept;
    for (const auto& entry : std::filesystem::directory_iterator(dir / "storage/conflicts"))
        kept.push_back(entry.path().string());
    ASSERT_EQ(kept.size(), 1u);
    const std::string conflict = read_bytes(kept[0]);
    EXPECT_EQ(conflict.substr(conflict.size() - 3000), modified.substr(modified.size() - 3000));
    EXPECT_EQ(files_under(dir / "storage/tmp"), 0u);

    EXPECT_EQ(daemon.metrics().instances_refused.with({"duplicate_sop_instance"}).value(), 1.0);
    EXPECT_TRUE(log.has({"event=instance_conflict", "sop=" + kJpegSop, "kept_as=" + kept[0]}));
    EXPECT_TRUE(
        log.has({"event=instance_refused", "sop=" + kJpegSop, "status=0x0111", "reason=duplicate_sop_instance"}));
    daemon.stop();
}

TEST(StoreHandler, AnswersOutOfResourcesWhenStorageIsBelowItsMinimum) {
    TempDir dir;
    Config c = daemon_config(dir / "storage");
    c.storage.min_free_bytes = std::uint64_t(1) << 62;
    Daemon daemon(c);
    daemon.start();
    const auto results = send(daemon, {kJpeg});
    ASSERT_EQ(results.size(), 1u);
    EXPECT_EQ(results[0].dimse_status, dimse::kOutOfResources) << results[0].message;
    EXPECT_FALSE(daemon.catalog().find_instance(kJpegSop).has_value());
    EXPECT_EQ(daemon.metrics().instances_refused.with({"out_of_resources"}).value(), 1.0);
    EXPECT_EQ(files_under(dir / "storage/tmp"), 0u);
}

}  // namespace
}  // namespace scalestain
