#include "service/jobs/job_queue.hpp"

#include <gtest/gtest.h>

#include "index_backends_support.hpp"
#include "pipeline/base/error.hpp"
#include "store_test_support.hpp"

namespace scalestain {
namespace {

using namespace std::chrono_literals;
using test::code_of;

const WallTime t0 = from_index_time(1'700'000'000'000);

class JobQueueTest : public test::IndexBackendTest {};
SCALESTAIN_ON_BOTH_BACKENDS(JobQueueTest);

TEST_P(JobQueueTest, RejectsMaxAttemptsBelowOne) {
    EXPECT_EQ(code_of([&] { JobQueue q(index(), 0); }), ErrorCode::InvalidArgument);
}

TEST_P(JobQueueTest, QueuedRunningDoneWithProgressAndDerivedSeries) {
    JobQueue q(index(), 3);
    const std::int64_t id = q.enqueue_or_requeue("1.2", {"H-DAB", "dab", "rule ki67"});
    EXPECT_EQ(q.enqueue_or_requeue("1.2"), id);  // a queued series stays one job
    Job job = q.get(id);
    EXPECT_EQ(job.state, JobState::Queued);
    EXPECT_EQ(job.plan.stain, "H-DAB");  // an empty plan does not erase the decided one
    EXPECT_EQ(job.plan.rule, "rule ki67");
    EXPECT_FALSE(job.started_at);

    auto claimed = q.claim_next();
    ASSERT_TRUE(claimed);
    EXPECT_EQ(claimed->id, id);
    EXPECT_EQ(claimed->state, JobState::Running);
    EXPECT_EQ(claimed->attempts, 1);
    EXPECT_TRUE(claimed->started_at);
    EXPECT_FALSE(q.claim_next());  // nothing else is queued

    q.progress(id, 0.5);
    EXPECT_DOUBLE_EQ(q.get(id).progress, 0.5);
    EXPECT_EQ(code_of([&] { q.progress(id, 1.5); }), ErrorCode::InvalidArgument);
    q.complete(id, {"1.2.9.1", "1.2.9.2"});
    job = q.get(id);
    EXPECT_EQ(job.state, JobState::Done);
    EXPECT_DOUBLE_EQ(job.progress, 1.0);
    EXPECT_EQ(job.derived_series, (std::vector<std::string>{"1.2.9.1", "1.2.9.2"}));
    EXPECT_TRUE(job.finished_at);

    // Transitions that are not allowed from done.
    EXPECT_EQ(code_of([&] { q.complete(id, {}); }), ErrorCode::InvalidArgument);
    EXPECT_EQ(code_of([&] { q.fail(id, "x"); }), ErrorCode::InvalidArgument);
    EXPECT_EQ(code_of([&] { q.progress(id, 0.1); }), ErrorCode::InvalidArgument);
    EXPECT_EQ(code_of([&] { q.skip(id, "r"); }), ErrorCode::InvalidArgument);
    EXPECT_EQ(code_of([&] { q.get(999); }), ErrorCode::NotFound);
    EXPECT_EQ(code_of([&] { q.complete(999, {}); }), ErrorCode::NotFound);

    // A done series that is enqueued again (new instances) gets a new job.
    const std::int64_t again = q.enqueue_or_requeue("1.2");
    EXPECT_NE(again, id);
    EXPECT_EQ(q.get(again).state, JobState::Queued);
}

TEST_P(JobQueueTest, APlanKeepsItsImportanceRange) {
    {
        JobQueue q(index(), 3);
        const std::int64_t with =
            q.enqueue_or_requeue("1.2", {"H-DAB", "dab", "processing.rules[0]", ImportanceRange{0.07, 1.6}});
        const std::int64_t without = q.enqueue_or_requeue("1.3", {"H-DAB", "dab", ""});
        EXPECT_EQ(q.get(with).plan.range, (ImportanceRange{0.07, 1.6}));
        EXPECT_FALSE(q.get(without).plan.range.has_value());
        // A later plan for the queued job replaces it, range included.
        q.enqueue_or_requeue("1.3", {"H-DAB", "dab", "processing.rules[1]", ImportanceRange{0.2, 1.0}});
        EXPECT_EQ(q.get(without).plan.range, (ImportanceRange{0.2, 1.0}));
    }
    JobQueue reopened(index(), 3);  // and it is in the index, not in memory
    const std::vector<Job> jobs = reopened.list({std::nullopt, "1.2"});
    ASSERT_EQ(jobs.size(), 1u);
    EXPECT_EQ(jobs.front().plan.range, (ImportanceRange{0.07, 1.6}));
}

TEST_P(JobQueueTest, FailRequeuesUntilMaxAttemptsThenFails) {
    JobQueue q(index(), 2);
    const std::int64_t id = q.enqueue_or_requeue("1.2");
    ASSERT_TRUE(q.claim_next());
    EXPECT_EQ(q.fail(id, "decoder error"), JobState::Queued);
    Job job = q.get(id);
    EXPECT_EQ(job.state, JobState::Queued);
    EXPECT_EQ(job.error, "decoder error");
    auto second = q.claim_next();
    ASSERT_TRUE(second);
    EXPECT_EQ(second->attempts, 2);
    EXPECT_EQ(q.fail(id, "decoder error again"), JobState::Failed);
    job = q.get(id);
    EXPECT_EQ(job.state, JobState::Failed);
    EXPECT_EQ(job.error, "decoder error again");
    EXPECT_FALSE(q.claim_next());
}

TEST_P(JobQueueTest, ReleaseRequeuesWithoutSpendingTheAttempt) {
    JobQueue q(index(), 1);
    const std::int64_t id = q.enqueue_or_requeue("1.2");
    ASSERT_TRUE(q.claim_next());
    // With one attempt allowed, fail() would end the job; a shutdown checkpoint must not.
    EXPECT_EQ(q.release(id, "interrupted by shutdown"), JobState::Queued);
    EXPECT_EQ(q.get(id).attempts, 0);
    EXPECT_EQ(q.get(id).error, "interrupted by shutdown");
    const auto again = q.claim_next();
    ASSERT_TRUE(again);
    EXPECT_EQ(again->attempts, 1);
    EXPECT_EQ(code_of([&] { q.release(id + 1, "no such job"); }), ErrorCode::NotFound);
    q.complete(id, {});
    EXPECT_EQ(code_of([&] { q.release(id, "done already"); }), ErrorCode::InvalidArgument);
}

TEST_P(JobQueueTest, SkipFromQueuedOrRunningRecordsTheRule) {
    JobQueue q(index(), 3);
    const std::int64_t a = q.enqueue_or_requeue("1.1");
    const std::int64_t b = q.enqueue_or_requeue("1.2");
    q.skip(a, "skip H&E");
    ASSERT_EQ(q.claim_next()->id, b);
    q.skip(b, "skip calling AE TEST");
    EXPECT_EQ(q.get(a).state, JobState::Skipped);
    EXPECT_EQ(q.get(a).plan.rule, "skip H&E");
    EXPECT_EQ(q.get(b).state, JobState::Skipped);
    EXPECT_EQ(q.get(b).plan.rule, "skip calling AE TEST");
}

TEST_P(JobQueueTest, ClaimsOldestFirstAndNeverTwoRunningJobsOfOneSeries) {
    JobQueue q(index(), 3);
    const std::int64_t a = q.enqueue_or_requeue("1.1");
    const std::int64_t b = q.enqueue_or_requeue("1.2");
    ASSERT_EQ(q.claim_next()->id, a);
    // New instances of 1.1 arrive while it runs: a second job waits behind the running one.
    const std::int64_t a2 = q.enqueue_or_requeue("1.1");
    EXPECT_NE(a2, a);
    ASSERT_EQ(q.claim_next()->id, b);
    EXPECT_FALSE(q.claim_next());
    q.complete(a, {});
    ASSERT_EQ(q.claim_next()->id, a2);
}

TEST_P(JobQueueTest, FailOfARunningJobWithAWaitingSuccessorFailsIt) {
    JobQueue q(index(), 3);
    const std::int64_t a = q.enqueue_or_requeue("1.1");
    ASSERT_TRUE(q.claim_next());
    const std::int64_t a2 = q.enqueue_or_requeue("1.1");
    EXPECT_EQ(q.fail(a, "oom"), JobState::Failed);
    EXPECT_NE(q.get(a).error.find("superseded by queued job " + std::to_string(a2)), std::string::npos);
    EXPECT_EQ(q.claim_next()->id, a2);
}

TEST_P(JobQueueTest, RecoverAtStartupGivesTheAttemptBackAndCountsAnInterruption) {
    std::int64_t a = 0, b = 0, c = 0;
    {
        JobQueue q(index(), 2);
        a = q.enqueue_or_requeue("1.1");
        b = q.enqueue_or_requeue("1.2");
        c = q.enqueue_or_requeue("1.3");
        ASSERT_EQ(q.claim_next()->id, a);
        ASSERT_EQ(q.claim_next()->id, b);
        EXPECT_EQ(q.fail(b, "bad frame"), JobState::Queued);
        ASSERT_EQ(q.claim_next()->id, b);  // b is on its last attempt
        // The process is killed here: a and b are running.
    }
    JobQueue q(index(), 2);
    EXPECT_EQ(q.recover_at_startup(), 2u);
    EXPECT_EQ(q.get(a).state, JobState::Queued);
    EXPECT_EQ(q.get(a).error, "interrupted by a restart");
    EXPECT_EQ(q.get(a).attempts, 0);  // the killed run spent nothing
    EXPECT_EQ(q.get(a).interruptions, 1);
    // b's last attempt was cut short, not failed: it runs again, with its one real failure on record.
    EXPECT_EQ(q.get(b).state, JobState::Queued);
    EXPECT_EQ(q.get(b).attempts, 1);
    EXPECT_EQ(q.get(b).interruptions, 1);
    EXPECT_EQ(q.get(c).state, JobState::Queued);
    EXPECT_EQ(q.get(c).interruptions, 0);
    EXPECT_EQ(q.recover_at_startup(), 0u);
    auto counts = q.counts();
    EXPECT_EQ(counts[JobState::Queued], 3);
    EXPECT_EQ(counts.count(JobState::Running), 0u);
    // The next run succeeding shows one attempt for its whole history of kills.
    const std::optional<Job> rerun = q.claim_next();
    ASSERT_TRUE(rerun);
    EXPECT_EQ(rerun->id, a);
    EXPECT_EQ(rerun->attempts, 1);
    q.complete(a, {});
    EXPECT_EQ(q.get(a).attempts, 1);
    EXPECT_EQ(q.get(a).interruptions, 1);
}

TEST_P(JobQueueTest, KilledAsOftenAsMaxAttemptsStillRuns) {
    // The finding this guards: a job killed twice reached "attempts 3 of 3" and was one kill from failing.
    std::int64_t id = 0;
    for (int kill = 0; kill < 3; ++kill) {
        JobQueue q(index(), 3);
        q.recover_at_startup();
        if (kill == 0) id = q.enqueue_or_requeue("1.1");
        const std::optional<Job> claimed = q.claim_next();
        ASSERT_TRUE(claimed);
        EXPECT_EQ(claimed->attempts, 1);
        // killed while running
    }
    JobQueue q(index(), 3);
    q.recover_at_startup();
    EXPECT_EQ(q.get(id).state, JobState::Queued);
    EXPECT_EQ(q.get(id).attempts, 0);
    EXPECT_EQ(q.get(id).interruptions, 3);
}

TEST_P(JobQueueTest, ASlideThatCrashesTheDaemonEveryTimeFailsAfterMaxInterruptions) {
    std::int64_t id = 0;
    for (int crash = 0; crash < 4; ++crash) {
        JobQueue q(index(), 3, 4);
        q.recover_at_startup();
        if (crash == 0) id = q.enqueue_or_requeue("1.1");
        ASSERT_TRUE(q.claim_next()) << "crash " << crash;
    }
    JobQueue q(index(), 3, 4);
    EXPECT_EQ(q.recover_at_startup(), 1u);
    const Job job = q.get(id);
    EXPECT_EQ(job.state, JobState::Failed);
    EXPECT_EQ(job.interruptions, 4);
    EXPECT_EQ(job.attempts, 0);
    EXPECT_NE(job.error.find("interrupted 4 times"), std::string::npos) << job.error;
    EXPECT_FALSE(q.claim_next());  // no endless loop
}

TEST_P(JobQueueTest, ADeferredJobWaitsWithoutSpendingItsAttempt) {
    JobQueue q(index(), 3);
    const std::int64_t id = q.enqueue_or_requeue("1.1");
    ASSERT_TRUE(q.claim_next());
    EXPECT_EQ(q.defer(id, WallClock::now() + 1h, "waiting for missing levels"), JobState::Queued);
    EXPECT_EQ(q.get(id).attempts, 0);
    EXPECT_EQ(q.get(id).error, "waiting for missing levels");
    EXPECT_FALSE(q.claim_next());  // not before its time
    q.record_activity("1.1", t0);
    EXPECT_EQ(q.last_activity("1.1"), t0);
    EXPECT_FALSE(q.last_activity("9.9"));
    // A deferral that has passed lets it run.
    JobQueue q2(index(), 3);
    const std::int64_t other = q2.enqueue_or_requeue("1.2");
    ASSERT_EQ(q2.claim_next()->id, other);
    q2.defer(other, WallClock::now() - 1s, "waiting");
    const std::optional<Job> again = q2.claim_next();
    ASSERT_TRUE(again);
    EXPECT_EQ(again->id, other);
    EXPECT_EQ(again->attempts, 1);
}

TEST_P(JobQueueTest, RejectsMaxInterruptionsBelowOne) {
    EXPECT_EQ(code_of([&] { JobQueue q(index(), 3, 0); }), ErrorCode::InvalidArgument);
}

TEST_P(JobQueueTest, ListFiltersByStateAndSeriesNewestFirst) {
    JobQueue q(index(), 3);
    const std::int64_t a = q.enqueue_or_requeue("1.1");
    const std::int64_t b = q.enqueue_or_requeue("1.2");
    q.claim_next();
    q.complete(a, {});
    const std::int64_t a2 = q.enqueue_or_requeue("1.1");
    auto all = q.list();
    ASSERT_EQ(all.size(), 3u);
    EXPECT_EQ(all[0].id, a2);
    EXPECT_EQ(all[2].id, a);
    auto queued = q.list({JobState::Queued, ""});
    ASSERT_EQ(queued.size(), 2u);
    EXPECT_EQ(queued[0].id, a2);
    EXPECT_EQ(queued[1].id, b);
    auto of_series = q.list({std::nullopt, "1.1"}, 1);
    ASSERT_EQ(of_series.size(), 1u);
    EXPECT_EQ(of_series[0].id, a2);
    EXPECT_EQ(job_state_from("skipped"), JobState::Skipped);
    EXPECT_EQ(code_of([] { job_state_from("lost"); }), ErrorCode::InvalidArgument);
}

TEST_P(JobQueueTest, SeriesIsDueOnceStableAndUntilAJobCoversItsInstances) {
    JobQueue q(index(), 3);
    q.record_activity("1.1", t0);
    q.record_activity("1.1", t0 + 20s);
    q.record_activity("1.1", t0 + 10s);  // late report of an earlier instance: the latest time counts
    q.record_activity("1.2", t0 + 5s);
    EXPECT_TRUE(q.due_series(t0 + 34s, 30s).empty());
    EXPECT_EQ(q.due_series(t0 + 35s, 30s), (std::vector<std::string>{"1.2"}));
    EXPECT_EQ(q.due_series(t0 + 50s, 30s), (std::vector<std::string>{"1.2", "1.1"}));

    const std::int64_t job = q.enqueue_or_requeue("1.1");
    EXPECT_EQ(q.due_series(t0 + 50s, 30s), (std::vector<std::string>{"1.2"}));  // queued covers it
    q.claim_next();
    EXPECT_EQ(q.due_series(t0 + 50s, 30s), (std::vector<std::string>{"1.2"}));  // running covers it
    // An instance arrives while the job runs: once stable again the series is due for a new job.
    q.record_activity("1.1", t0 + 60s);
    EXPECT_EQ(q.due_series(t0 + 80s, 30s), (std::vector<std::string>{"1.2"}));
    EXPECT_EQ(q.due_series(t0 + 90s, 30s), (std::vector<std::string>{"1.2", "1.1"}));
    q.complete(job, {});
    EXPECT_EQ(q.due_series(t0 + 90s, 30s), (std::vector<std::string>{"1.2", "1.1"}));

    const std::int64_t next = q.enqueue_or_requeue("1.1");
    q.claim_next();
    q.complete(next, {});
    EXPECT_EQ(q.due_series(t0 + 1000s, 30s), (std::vector<std::string>{"1.2"}));  // done covers it

    // A skipped series is not due again until new instances arrive.
    const std::int64_t skipped = q.enqueue_or_requeue("1.2");
    q.skip(skipped, "skip H&E");
    EXPECT_TRUE(q.due_series(t0 + 1000s, 30s).empty());
    q.record_activity("1.2", t0 + 1000s);
    EXPECT_EQ(q.due_series(t0 + 1030s, 30s), (std::vector<std::string>{"1.2"}));
}

// next_due is when due_series would first list a series: the oldest uncovered activity plus `stable`.
TEST_P(JobQueueTest, NextDueIsTheOldestUncoveredActivityPlusStable) {
    JobQueue q(index(), 3);
    EXPECT_FALSE(q.next_due(30s).has_value());
    q.record_activity("1.1", t0 + 20s);
    q.record_activity("1.2", t0 + 5s);
    EXPECT_EQ(q.next_due(30s), t0 + 35s);
    EXPECT_TRUE(q.due_series(t0 + 35s - 1ms, 30s).empty());
    EXPECT_EQ(q.due_series(t0 + 35s, 30s), (std::vector<std::string>{"1.2"}));
    // A queued job covers 1.2: 1.1 is next.
    q.enqueue_or_requeue("1.2");
    EXPECT_EQ(q.next_due(30s), t0 + 50s);
    q.enqueue_or_requeue("1.1");
    EXPECT_FALSE(q.next_due(30s).has_value());
    // Both run; a new instance of 1.1 makes it wait again, from that instance.
    q.claim_next();
    q.claim_next();
    EXPECT_FALSE(q.next_due(30s).has_value());
    q.record_activity("1.1", t0 + 70s);
    EXPECT_EQ(q.next_due(30s), t0 + 100s);
}

TEST_P(JobQueueTest, StateSurvivesReopening) {
    std::int64_t id = 0;
    {
        JobQueue q(index(), 3);
        id = q.enqueue_or_requeue("1.1", {"H-DAB", "dab", ""});
        q.claim_next();
        q.complete(id, {"5.5"});
        q.record_activity("1.1", t0);
    }
    JobQueue q(index(), 3);
    const Job job = q.get(id);
    EXPECT_EQ(job.state, JobState::Done);
    EXPECT_EQ(job.derived_series, std::vector<std::string>{"5.5"});
    EXPECT_EQ(job.plan.channel, "dab");
}

TEST_P(JobQueueTest, RetryPutsOnlyAFailedJobBackWithItsBoundsReset) {
    JobQueue q(index(), 1, 1);
    const std::int64_t id = q.enqueue_or_requeue("1.2");
    EXPECT_EQ(code_of([&] { q.retry(id); }), ErrorCode::Conflict);  // queued
    ASSERT_TRUE(q.claim_next());
    EXPECT_EQ(code_of([&] { q.retry(id); }), ErrorCode::Conflict);  // running
    ASSERT_EQ(q.fail(id, "disk on fire"), JobState::Failed);

    const Job retried = q.retry(id);
    EXPECT_EQ(retried.state, JobState::Queued);
    EXPECT_EQ(retried.attempts, 0);
    EXPECT_EQ(retried.interruptions, 0);
    EXPECT_EQ(retried.error, "");
    EXPECT_FALSE(retried.finished_at);
    EXPECT_EQ(q.claim_next()->id, id);
    q.complete(id, {});
    EXPECT_EQ(code_of([&] { q.retry(id); }), ErrorCode::Conflict);  // done
    EXPECT_EQ(code_of([&] { q.retry(999); }), ErrorCode::NotFound);

    // A failed job whose series has a queued job already: that one does the work.
    const std::int64_t other = q.enqueue_or_requeue("1.3");
    ASSERT_TRUE(q.claim_next());
    ASSERT_EQ(q.fail(other, "x"), JobState::Failed);
    q.enqueue_or_requeue("1.3");
    EXPECT_EQ(code_of([&] { q.retry(other); }), ErrorCode::Conflict);
}

// A series sent again after its job failed becomes due again, so the scheduler gives it a new job; one whose
// newest job did not fail (done, or never converted) is left as it is.
TEST_P(JobQueueTest, AResendOfASeriesWhoseJobFailedMakesItDueAgain) {
    JobQueue q(index(), 1);
    q.record_activity("1.2", t0);
    q.record_activity("1.3", t0);
    for (const char* series : {"1.2", "1.3"}) {
        const std::int64_t id = q.enqueue_or_requeue(series);
        ASSERT_TRUE(q.claim_next());
        if (std::string(series) == "1.2") q.fail(id, "broken");
        else q.complete(id, {});
    }
    EXPECT_TRUE(q.due_series(t0 + 1h, 30s).empty());

    EXPECT_TRUE(q.record_resend("1.2", t0 + 1min));
    EXPECT_FALSE(q.record_resend("1.3", t0 + 1min));  // done: a re-send changes nothing
    EXPECT_FALSE(q.record_resend("1.9", t0 + 1min));  // no job at all
    EXPECT_EQ(q.due_series(t0 + 1h, 30s), std::vector<std::string>{"1.2"});
    const std::int64_t fresh = q.enqueue_or_requeue("1.2");
    EXPECT_EQ(q.get(fresh).state, JobState::Queued);
    EXPECT_EQ(q.get(fresh).attempts, 0);
    EXPECT_FALSE(q.record_resend("1.2", t0 + 2min));  // its newest job is queued now
}

// An index from before schema version 5 kept a job's derived series in rowid order; the upgrade keeps it.
TEST(JobQueueUpgrade, AJobsDerivedSeriesKeepTheirOrderAcrossTheSchemaUpgrade) {
    test::TempDir dir;
    {
        Database db = open_index(index_path_for(dir.path()));
        // A version-4 index: without the columns of migrations 4 -> 5 and 5 -> 6.
        db.exec(
            "ALTER TABLE job_derived_series DROP COLUMN position; ALTER TABLE jobs DROP COLUMN estimate_vectors;"
            " ALTER TABLE jobs DROP COLUMN estimate_floor; UPDATE schema_version SET version = 4;");
        db.exec("INSERT INTO jobs (id, series_instance_uid, state, created_at) VALUES (1, '1.1', 'done', 0)");
        db.exec(
            "INSERT INTO job_derived_series (job_id, series_instance_uid) VALUES (1, '1.9'), (1, '1.2'), (1, '1.5')");
    }
    JobQueue q(dir.path(), 3);
    EXPECT_EQ(q.get(1).derived_series, (std::vector<std::string>{"1.9", "1.2", "1.5"}));
}

}  // namespace
}  // namespace scalestain
