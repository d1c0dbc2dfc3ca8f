// JobWorkers over a real store (SQLite index, files) converting a real slide (tests/data/dicom/
// w2d_raw.dicom, 957x715, one level): the job's end state, the derived series filed as derived and queued
// for every destination, identical output on a rerun, failures with their reason, the checkpoint on stop,
// and the metrics.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <thread>

#include "dicom/core/instance_header.hpp"
#include "dicom/core/stain_metadata.hpp"
#include "pipeline/base/error.hpp"
#include "service/store/instance_catalog.hpp"
#include "service/jobs/instance_intake.hpp"
#include "service/store/instance_store.hpp"
#include "service/jobs/job_queue.hpp"
#include "service/jobs/job_worker.hpp"
#include "service/common/metrics.hpp"
#include "service/forward/outbox.hpp"
#include "store_test_support.hpp"

namespace scalestain {
namespace {

using test::TempDir;

const std::string kData = std::string(SCALESTAIN_TEST_DATA) + "/dicom/";
const std::string kSeries = "1.2.276.0.7230010.3.1.3.296485376.51.1646689307.999331";  // w2d_raw.dicom
const std::string kAnnotationSeries = "1.2.826.0.1.3680043.10.511.3.99430234906513548906988277250799704";
constexpr const char* kVlWsi = "1.2.840.10008.5.1.4.1.1.77.1.6";

class JobWorkerTest : public ::testing::Test {
protected:
    JobWorkerTest()
        : root(dir / "storage"),
          store(root),
          catalog(root),
          queue(root, 2),
          outbox(root, OutboxPolicy{}),
          metrics(registry) {}

    // Files a copy of a test data file as a received instance.
    void receive(const std::string& name) {
        const std::string temp = store.new_temp_path();
        std::filesystem::copy_file(kData + name, temp);
        store.store(temp, read_instance_meta(temp));
    }

    JobWorkerOptions options() const {
        JobWorkerOptions o;
        o.threads_per_job = 2;
        o.destinations = {"archive", "pacs"};
        return o;
    }

    std::size_t staging_folders() const {
        std::size_t n = 0;
        for (const auto& entry : std::filesystem::directory_iterator(std::filesystem::path(root) / "tmp"))
            n += entry.path().filename().string().starts_with("job-");
        return n;
    }

    TempDir dir;
    std::string root;
    InstanceStore store;
    InstanceCatalog catalog;
    JobQueue queue;
    Outbox outbox;
    MetricsRegistry registry;
    DaemonMetrics metrics;
};

TEST_F(JobWorkerTest, ConvertsStoresAsDerivedAndQueuesForEveryDestination) {
    receive("w2d_raw.dicom");
    const std::int64_t id = queue.enqueue_or_requeue(kSeries, JobPlan{"H-DAB", "dab", "processing.rules[0]"});
    JobWorkers workers(store, catalog, queue, outbox, metrics, options());

    const std::optional<Job> job = workers.run_one();
    ASSERT_TRUE(job.has_value());
    EXPECT_EQ(job->id, id);
    EXPECT_EQ(job->state, JobState::Done) << job->error;
    EXPECT_EQ(job->progress, 1.0);
    ASSERT_EQ(job->derived_series.size(), 1u);  // one start level: 957x715 has a single pyramid

    const std::string derived = job->derived_series.front();
    const std::optional<SeriesRecord> series = catalog.find_series(derived);
    ASSERT_TRUE(series.has_value());
    EXPECT_EQ(series->provenance.origin, Origin::Derived);
    EXPECT_EQ(series->provenance.derived_from_series, kSeries);
    // 957x715, 479x358 and 240x179: one instance per level, the start level (957x715) left out.
    const std::vector<StoredInstance> instances = catalog.instances_of_series(derived);
    ASSERT_EQ(instances.size(), 2u);  // the levels below the start level (left out by default)
    for (const StoredInstance& inst : instances) {
        const InstanceHeader h = read_instance_header(inst.path, kVlWsi);
        EXPECT_EQ(h.series_uid, derived);
        ASSERT_FALSE(h.image_type.empty());
        EXPECT_EQ(h.image_type.front(), "DERIVED");
        EXPECT_TRUE(inst.path.starts_with(root + "/instances/")) << inst.path;
    }
    EXPECT_EQ(outbox.depth(), 4);  // 2 instances x 2 destinations
    EXPECT_EQ(staging_folders(), 0u);

    EXPECT_DOUBLE_EQ(metrics.megapixels_processed.value(), 957.0 * 715.0 / 1e6);
    EXPECT_EQ(metrics.job_duration.count(), 1u);
    EXPECT_EQ(metrics.jobs.with({"done"}).value(), 1.0);
    EXPECT_EQ(metrics.jobs.with({"queued"}).value(), 0.0);
    EXPECT_FALSE(workers.run_one().has_value());  // nothing left

    // A rerun of the same series writes the same instances byte for byte: they are duplicates, not
    // conflicts, and the pending sends are not doubled.
    queue.enqueue_or_requeue(kSeries);
    const std::optional<Job> rerun = workers.run_one();
    ASSERT_TRUE(rerun.has_value());
    EXPECT_EQ(rerun->state, JobState::Done) << rerun->error;
    EXPECT_EQ(rerun->derived_series, job->derived_series);
    EXPECT_EQ(catalog.instances_of_series(derived).size(), 2u);
    EXPECT_EQ(catalog.conflict_count(), 0);
    EXPECT_EQ(outbox.depth(), 4);
}

TEST_F(JobWorkerTest, TheConfiguredImportanceRangeAndStartLevelReachTheDerivedSeries) {
    receive("w2d_raw.dicom");
    queue.enqueue_or_requeue(kSeries);
    JobWorkerOptions o = options();
    o.defaults.range = {0.3, 1.7};
    o.defaults.omit_start_level = false;
    JobWorkers workers(store, catalog, queue, outbox, metrics, o);
    const std::optional<Job> job = workers.run_one();
    ASSERT_TRUE(job.has_value());
    ASSERT_EQ(job->state, JobState::Done) << job->error;
    ASSERT_EQ(job->derived_series.size(), 1u);
    const std::vector<StoredInstance> instances = catalog.instances_of_series(job->derived_series.front());
    ASSERT_EQ(instances.size(), 3u);  // 957x715 kept, 479x358 and 240x179
    for (const StoredInstance& inst : instances) {
        const StainMetadata m = read_stain_metadata(inst.path);
        // The default median gate: mapped from its floor, a pixel at od_background kept whatever its neighbours.
        EXPECT_EQ(m.gate_kind, GateKind::Median) << inst.path;
        EXPECT_DOUBLE_EQ(m.od_background, ImportanceGate{}.od_floor) << inst.path;
        EXPECT_DOUBLE_EQ(m.od_strong, 0.3) << inst.path;
        EXPECT_DOUBLE_EQ(m.od_full, 1.7) << inst.path;
    }
}

TEST_F(JobWorkerTest, ARulesImportanceRangeWinsOverTheWorkersDefault) {
    receive("w2d_raw.dicom");
    queue.enqueue_or_requeue(kSeries, JobPlan{"H-DAB", "dab", "processing.rules[0]", ImportanceRange{0.25, 1.4},
                                              ImportanceGate{GateKind::None, 3, 0.06}});
    JobWorkerOptions o = options();
    o.defaults.range = {0.3, 1.7};
    o.defaults.gate = {GateKind::Median, 5, 0.1};
    JobWorkers workers(store, catalog, queue, outbox, metrics, o);
    const std::optional<Job> job = workers.run_one();
    ASSERT_TRUE(job.has_value());
    ASSERT_EQ(job->state, JobState::Done) << job->error;
    ASSERT_EQ(job->derived_series.size(), 1u);
    for (const StoredInstance& inst : catalog.instances_of_series(job->derived_series.front())) {
        const StainMetadata m = read_stain_metadata(inst.path);
        EXPECT_EQ(m.gate_kind, GateKind::None) << inst.path;  // the rule's gate, not the workers' median
        EXPECT_DOUBLE_EQ(m.od_background, 0.25) << inst.path;
        EXPECT_DOUBLE_EQ(m.od_full, 1.4) << inst.path;
    }
}

TEST_F(JobWorkerTest, ARulesEstimatesReachTheConversionAndItsMetadata) {
    receive("w2d_raw.dicom");
    const std::int64_t id = queue.enqueue_or_requeue(
        kSeries, JobPlan{"H-DAB", "dab", "processing.rules[0]", std::nullopt, std::nullopt, true, true});
    EXPECT_EQ(queue.get(id).plan.estimate_vectors, std::optional<bool>(true));  // read back from the index
    EXPECT_EQ(queue.get(id).plan.estimate_floor, std::optional<bool>(true));
    JobWorkers workers(store, catalog, queue, outbox, metrics, options());
    const std::optional<Job> job = workers.run_one();
    ASSERT_TRUE(job.has_value());
    ASSERT_EQ(job->state, JobState::Done) << job->error;
    ASSERT_EQ(job->derived_series.size(), 1u);
    for (const StoredInstance& inst : catalog.instances_of_series(job->derived_series.front())) {
        const StainMetadata m = read_stain_metadata(inst.path);
        // Estimated or fallen back to the preset, the conversion recorded where the vectors and floor came from.
        EXPECT_FALSE(m.vector_source.empty()) << inst.path;
        EXPECT_FALSE(m.floor_source.empty()) << inst.path;
    }
}

TEST_F(JobWorkerTest, TheBackgroundThreadsRunQueuedJobs) {
    receive("w2d_raw.dicom");
    const std::int64_t id = queue.enqueue_or_requeue(kSeries);
    JobWorkers workers(store, catalog, queue, outbox, metrics, options());
    workers.start();
    workers.wake();
    // A bounded wait for the outcome, not a speed check.
    for (int i = 0; i < 1200 && queue.get(id).state != JobState::Done && queue.get(id).state != JobState::Failed; ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    workers.stop();
    EXPECT_EQ(queue.get(id).state, JobState::Done) << queue.get(id).error;
}

TEST_F(JobWorkerTest, AFailingSeriesIsRetriedThenFailedWithItsReason) {
    receive("hd_sm_annotations.dcm");  // stored fine, but not a slide
    const std::int64_t id = queue.enqueue_or_requeue(kAnnotationSeries);
    JobWorkers workers(store, catalog, queue, outbox, metrics, options());

    const std::optional<Job> first = workers.run_one();
    ASSERT_TRUE(first.has_value());
    EXPECT_EQ(first->id, id);
    EXPECT_EQ(first->state, JobState::Queued);  // attempt 1 of 2
    EXPECT_FALSE(first->error.empty());
    const std::optional<Job> second = workers.run_one();
    ASSERT_TRUE(second.has_value());
    EXPECT_EQ(second->state, JobState::Failed);
    EXPECT_EQ(second->attempts, 2);
    EXPECT_TRUE(second->derived_series.empty());
    EXPECT_EQ(metrics.jobs.with({"failed"}).value(), 1.0);
    EXPECT_EQ(metrics.job_duration.count(), 0u);  // finished jobs only
    EXPECT_EQ(outbox.depth(), 0);
    EXPECT_EQ(staging_folders(), 0u);

    queue.enqueue_or_requeue("1.2.3.4");  // a series with nothing stored
    const std::optional<Job> empty = workers.run_one();
    ASSERT_TRUE(empty.has_value());
    EXPECT_NE(empty->error.find("1.2.3.4 has no stored instances"), std::string::npos) << empty->error;
}

TEST_F(JobWorkerTest, StopCheckpointsARunningConversionBackToTheQueue) {
    receive("w2d_raw.dicom");
    const std::int64_t id = queue.enqueue_or_requeue(kSeries);
    JobWorkers workers(store, catalog, queue, outbox, metrics, options());
    workers.stop();  // a conversion run from now on is cancelled at its first strip

    const std::optional<Job> job = workers.run_one();
    ASSERT_TRUE(job.has_value());
    EXPECT_EQ(job->id, id);
    EXPECT_EQ(job->state, JobState::Queued);
    EXPECT_EQ(job->error, "interrupted: daemon stopping");
    EXPECT_EQ(catalog.find_study("1.2.276.0.7230010.3.1.2.296485376.51.1646689307.999330")->series_count, 1);
    EXPECT_EQ(outbox.depth(), 0);
    EXPECT_EQ(staging_folders(), 0u);

    // The checkpointed job then completes in a worker that is not stopping.
    JobWorkers next(store, catalog, queue, outbox, metrics, options());
    const std::optional<Job> resumed = next.run_one();
    ASSERT_TRUE(resumed.has_value());
    EXPECT_EQ(resumed->state, JobState::Done) << resumed->error;
}

// A storage fault (here thrown where the job has stored its results, as a full disk or a failing index
// would throw) is not the job's failure: the job goes back to the queue with no attempt spent, waits out
// the backoff, the workers report the fault (readiness reason, scalestain_storage_fault), and the retry that
// succeeds clears it. Other errors still spend attempts.
TEST_F(JobWorkerTest, AStorageFaultPostponesTheJobWithoutSpendingAnAttempt) {
    receive("w2d_raw.dicom");
    const std::int64_t id = queue.enqueue_or_requeue(kSeries);
    JobWorkerOptions o = options();
    o.fault_backoff = {std::chrono::seconds(1), std::chrono::seconds(1)};
    int faults_left = 3;  // more than jobs.max_attempts (2 here): each would have spent one
    std::vector<ErrorCode> codes = {ErrorCode::ResourceExhausted, ErrorCode::Unavailable, ErrorCode::Unavailable};
    o.on_outbox_enqueued = [&] {
        if (faults_left > 0) {
            --faults_left;
            throw Error(codes[std::size_t(faults_left)], "sqlite: database or disk is full");
        }
    };
    JobWorkers workers(store, catalog, queue, outbox, metrics, o);

    std::optional<Job> job = workers.run_one();
    ASSERT_TRUE(job.has_value());
    EXPECT_EQ(job->state, JobState::Queued);
    EXPECT_EQ(job->attempts, 0);
    EXPECT_NE(job->error.find("storage fault"), std::string::npos) << job->error;
    EXPECT_NE(workers.storage_faults().unready_reason().find("storage fault: sqlite: database or disk is full since"),
              std::string::npos)
        << workers.storage_faults().unready_reason();
    EXPECT_EQ(metrics.storage_fault.value(), 1.0);
    EXPECT_EQ(metrics.job_fault_retries.value(), 1.0);

    // Bounded waits for the backoff to pass (not a speed check), until the job is done.
    for (int i = 0; i < 400 && (!job || job->state != JobState::Done); ++i) {
        job = workers.run_one();
        if (!job) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    ASSERT_TRUE(job.has_value());
    EXPECT_EQ(job->id, id);
    EXPECT_EQ(job->state, JobState::Done) << job->error;
    EXPECT_EQ(job->attempts, 1);  // the run that succeeded, none of the three faults
    EXPECT_EQ(metrics.job_fault_retries.value(), 3.0);
    EXPECT_EQ(workers.storage_faults().unready_reason(), "");
    EXPECT_EQ(metrics.storage_fault.value(), 0.0);
    EXPECT_EQ(staging_folders(), 0u);

    // An error of the job itself (Io, CorruptData, ...) still spends its attempt.
    queue.enqueue_or_requeue(kSeries);
    faults_left = 1;
    codes = {ErrorCode::Io};
    const std::optional<Job> failing = workers.run_one();
    ASSERT_TRUE(failing.has_value());
    EXPECT_EQ(failing->attempts, 1);
    EXPECT_EQ(failing->state, JobState::Queued);
    EXPECT_EQ(workers.storage_faults().unready_reason(), "");
}

// Re-sending a series whose job failed (the same instances: duplicates) makes the series due again, so that
// the scheduler gives it a new job, instead of leaving it failed for good.
TEST_F(JobWorkerTest, ResendingASeriesWhoseJobFailedMakesItDueAgain) {
    InstanceIntake intake(store, queue, metrics);
    const auto send = [&] {
        const std::string temp = store.new_temp_path();
        std::filesystem::copy_file(kData + "w2d_raw.dicom", temp);
        return intake.receive(temp, IntakeSource{"SCANNER", "127.0.0.1", 1});
    };
    send();
    const std::int64_t id = queue.enqueue_or_requeue(kSeries);
    JobWorkerOptions o = options();
    o.on_outbox_enqueued = [] { throw Error(ErrorCode::Io, "the job's own failure"); };
    JobWorkers workers(store, catalog, queue, outbox, metrics, o);
    workers.run_one();
    ASSERT_EQ(workers.run_one()->state, JobState::Failed);  // 2 of 2 attempts
    const WallTime later = WallClock::now() + std::chrono::hours(1);
    EXPECT_TRUE(queue.due_series(later, std::chrono::seconds(0)).empty());

    EXPECT_TRUE(send().already_stored);
    EXPECT_EQ(queue.due_series(later, std::chrono::seconds(0)), std::vector<std::string>{kSeries});
    const std::int64_t fresh = queue.enqueue_or_requeue(kSeries);
    EXPECT_NE(fresh, id);
    EXPECT_EQ(queue.get(fresh).state, JobState::Queued);
    EXPECT_EQ(queue.get(id).state, JobState::Failed);  // the old one stays as it ended
}

// A stopping worker claims nothing: begin_stop (what the daemon calls before it drains DICOM) leaves a
// queued job queued, with no attempt spent.
TEST_F(JobWorkerTest, AStoppingWorkerClaimsNoNewJob) {
    receive("w2d_raw.dicom");
    const std::int64_t id = queue.enqueue_or_requeue(kSeries);
    JobWorkers workers(store, catalog, queue, outbox, metrics, options());
    workers.begin_stop();
    workers.start();
    workers.wake();
    workers.stop();
    EXPECT_EQ(queue.get(id).state, JobState::Queued);
    EXPECT_EQ(queue.get(id).attempts, 0);
    EXPECT_FALSE(queue.get(id).started_at);
}

TEST(DerivedContentDatetime, IsTheFirstReceptionInLocalTime) {
    const char* old = std::getenv("TZ");
    const std::string saved = old ? old : "";
    ::setenv("TZ", "UTC", 1);
    ::tzset();
    // 1714567890 s after the epoch is 2024-05-01 12:51:30 UTC.
    EXPECT_EQ(derived_content_datetime(1714567890123), "20240501125130");
    if (old) ::setenv("TZ", saved.c_str(), 1);
    else ::unsetenv("TZ");
    ::tzset();
}

TEST(JobWorkers, NeedAtLeastOneWorker) {
    TempDir dir;
    const std::string root = dir / "storage";
    InstanceStore store(root);
    InstanceCatalog catalog(root);
    JobQueue queue(root, 1);
    Outbox outbox(root, OutboxPolicy{});
    MetricsRegistry registry;
    DaemonMetrics metrics(registry);
    JobWorkerOptions o;
    o.workers = 0;
    EXPECT_EQ(test::code_of([&] { JobWorkers workers(store, catalog, queue, outbox, metrics, o); }),
              ErrorCode::InvalidArgument);
}

}  // namespace
}  // namespace scalestain
