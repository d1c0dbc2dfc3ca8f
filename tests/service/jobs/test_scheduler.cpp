// Scheduler::run_once over a real store and job queue: a stable series becomes a queued job with the plan
// its rule decided, a skipped series a skipped job naming the rule, neither is decided twice, and a series
// still receiving instances waits.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <thread>

#include "service/store/instance_catalog.hpp"
#include "service/jobs/instance_intake.hpp"
#include "service/store/instance_store.hpp"
#include "service/jobs/job_queue.hpp"
#include "service/common/metrics.hpp"
#include "service/jobs/scheduler.hpp"
#include "store_test_support.hpp"

namespace scalestain {
namespace {

const std::string kRaw = std::string(SCALESTAIN_TEST_DATA) + "/dicom/w2d_raw.dicom";  // Series Description "test12"
const std::string kSeries = "1.2.276.0.7230010.3.1.3.296485376.51.1646689307.999331";

class SchedulerTest : public ::testing::Test {
protected:
    SchedulerTest() : root(dir / "storage"), store(root), catalog(root), queue(root, 3), metrics(registry) {}

    // Files w2d_raw as received from `calling_ae` and records the activity `age` ago.
    void receive(const std::string& calling_ae, std::chrono::seconds age) {
        const std::string temp = store.new_temp_path();
        std::filesystem::copy_file(kRaw, temp);
        store.store(temp, instance_meta(read_instance_header(temp), calling_ae));
        queue.record_activity(kSeries, WallClock::now() - age);
    }

    Scheduler scheduler(std::vector<ProcessingRule> rules, int* woken = nullptr) {
        ProcessingConfig p;
        p.rules = std::move(rules);
        SchedulerOptions o;
        o.stable = std::chrono::seconds(30);
        if (woken) o.on_queued = [woken] { ++*woken; };
        return Scheduler(catalog, queue, metrics, ProcessingRules(p), o);
    }

    test::TempDir dir;
    std::string root;
    InstanceStore store;
    InstanceCatalog catalog;
    JobQueue queue;
    MetricsRegistry registry;
    DaemonMetrics metrics;
};

TEST_F(SchedulerTest, AStableSeriesIsQueuedOnceWithItsRulesPlan) {
    receive("SCANNER", std::chrono::seconds(60));
    ProcessingRule r;
    r.match_series_description = "TEST1?";
    r.channel = "hematoxylin";
    r.od_full = 1.6;
    int woken = 0;
    Scheduler s = scheduler({r}, &woken);

    EXPECT_EQ(s.run_once(WallClock::now()), 1u);
    const std::vector<Job> jobs = queue.list();
    ASSERT_EQ(jobs.size(), 1u);
    EXPECT_EQ(jobs[0].series_instance_uid, kSeries);
    EXPECT_EQ(jobs[0].state, JobState::Queued);
    EXPECT_EQ(jobs[0].plan.stain, "H-DAB");
    EXPECT_EQ(jobs[0].plan.channel, "hematoxylin");
    EXPECT_EQ(jobs[0].plan.rule, "processing.rules[0]");
    // The rule's od_full with processing's od_background (the default 0.17).
    EXPECT_EQ(jobs[0].plan.range, (ImportanceRange{0.17, 1.6}));
    EXPECT_EQ(woken, 1);
    EXPECT_EQ(metrics.jobs.with({"queued"}).value(), 1.0);

    EXPECT_EQ(s.run_once(WallClock::now()), 0u);  // covered by the queued job
    EXPECT_EQ(queue.list().size(), 1u);
}

TEST_F(SchedulerTest, ASkippedSeriesIsRecordedWithTheRuleAndNotDecidedAgain) {
    receive("TESTSCANNER", std::chrono::seconds(60));
    ProcessingRule r;
    r.match_calling_ae = "TESTSCANNER";
    r.skip = true;
    int woken = 0;
    Scheduler s = scheduler({r}, &woken);

    EXPECT_EQ(s.run_once(WallClock::now()), 1u);
    const std::vector<Job> jobs = queue.list();
    ASSERT_EQ(jobs.size(), 1u);
    EXPECT_EQ(jobs[0].state, JobState::Skipped);
    EXPECT_EQ(jobs[0].plan.rule, "processing.rules[0]");
    EXPECT_EQ(woken, 0);
    EXPECT_EQ(s.run_once(WallClock::now()), 0u);
    EXPECT_EQ(queue.list().size(), 1u);
}

TEST_F(SchedulerTest, ASeriesStillReceivingWaits) {
    receive("SCANNER", std::chrono::seconds(5));  // younger than stable (30 s)
    Scheduler s = scheduler({});
    EXPECT_EQ(s.run_once(WallClock::now()), 0u);
    EXPECT_TRUE(queue.list().empty());
    EXPECT_EQ(s.run_once(WallClock::now() + std::chrono::seconds(30)), 1u);
    ASSERT_EQ(queue.list().size(), 1u);
    EXPECT_EQ(queue.list().front().plan.rule, "");  // the defaults
}

// The scheduler's thread wakes when a series becomes due, not only once a period: with a period of ten
// minutes, a series stable after 1 s is queued long before the period is over.
TEST_F(SchedulerTest, TheThreadWakesWhenTheNextSeriesIsDue) {
    receive("SCANNER", std::chrono::seconds(0));
    SchedulerOptions o;
    o.stable = std::chrono::seconds(1);
    o.period = std::chrono::minutes(10);
    Scheduler s(catalog, queue, metrics, ProcessingRules(ProcessingConfig{}), o);
    s.start();
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    while (queue.list().empty() && std::chrono::steady_clock::now() < deadline)
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    s.stop();
    ASSERT_EQ(queue.list().size(), 1u);
    EXPECT_EQ(queue.list().front().state, JobState::Queued);
}

}  // namespace
}  // namespace scalestain
