// Persistent conversion jobs, one series each, kept in the index so that a crash or restart loses none.
//   queued --claim_next--> running --complete--> done
//                          running --fail--> queued (attempts left) | failed (max_attempts reached)
//   queued|running --skip--> skipped          running --recover_at_startup--> queued | failed
//   running --release|defer--> queued (defer: not claimed before a given time)
//   failed --retry--> queued (an operator's request: its attempts and interruptions start again)
// Attempts and interruptions are counted apart. `attempts` is the run under way plus the runs that failed:
// claim_next counts one, and only a failure of the job itself (fail) keeps it spent. A run cut short by
// the daemon's end (a SIGTERM checkpoint through release, or kill -9, a crash, power loss found by
// recover_at_startup) gives its attempt back, since the same job may well succeed on the next run; a crash
// also counts one `interruption`. A slide that crashes the process every time it is converted is what
// max_interruptions bounds: its job fails once it was interrupted that often, instead of looping forever.
// A series has at most one queued and at most one running job. The series' activity (a counter of
// recorded instances, its "generation") tells which instances a job covers: a queued job covers whatever
// is there when it is claimed, a claimed job the generation at claim time, so instances arriving while a
// job runs make the series due again.
#pragma once

#include <chrono>
#include <cstdint>
#include <initializer_list>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "pipeline/deconvolver.hpp"
#include "pipeline/importance_gate.hpp"
#include "service/common/index_time.hpp"
#include "service/common/index_db.hpp"

namespace scalestain {

enum class JobState { Queued, Running, Done, Failed, Skipped };

// "queued", "running", "done", "failed", "skipped".
const char* to_string(JobState state) noexcept;
// The state named `text`; Error(InvalidArgument) for an unknown name.
JobState job_state_from(std::string_view text);

// What processing was decided for a series, and by which rule (empty: defaults).
struct JobPlan {
    std::string stain;
    std::string channel;
    std::string rule;
    std::optional<ImportanceRange> range;  // the rule's importance mapping; unset: the workers' default
    std::optional<ImportanceGate> gate;    // the rule's spatial gate; unset: the workers' default
    std::optional<bool> estimate_vectors;  // the rule's estimates from the slide; unset: the workers' default
    std::optional<bool> estimate_floor;
};

struct Job {
    std::int64_t id = 0;
    std::string series_instance_uid;
    std::string study_instance_uid;  // the series' study in the catalog, "" while nothing of it is indexed
    JobState state = JobState::Queued;
    int attempts = 0;       // the run under way and the runs that failed
    int interruptions = 0;  // runs cut short by a crash or kill of the daemon
    double progress = 0.0;
    std::string error;  // reason of the last failure, "" when none
    WallTime created_at;
    std::optional<WallTime> started_at;
    std::optional<WallTime> finished_at;
    std::vector<std::string> derived_series;
    JobPlan plan;
};

struct JobFilter {
    std::optional<JobState> state;    // any state when empty
    std::string series_instance_uid;  // any series when empty
};

class JobQueue {
public:
    // Opens the index of the store at `index` (creating and migrating it if needed). A job is failed for
    // good after `max_attempts` failed runs (>= 1) or `max_interruptions` runs cut short by crashes (>= 1).
    // Throws Error(InvalidArgument) for a bound < 1, and what connect_index() throws.
    JobQueue(const IndexLocation& index, int max_attempts, int max_interruptions = kDefaultMaxInterruptions);

    static constexpr int kDefaultMaxInterruptions = 5;

    // Every method is thread-safe (calls serialise on an internal mutex; other connections to the same
    // index are kept consistent by write transactions, one at a time) and throws Error(Io) when the index fails,
    // Error(ResourceExhausted) when the disk is full.

    // Returns the id of the series' queued job, creating one when there is none (also when an earlier job
    // is done, failed, skipped or still running). A non-empty `plan` replaces the queued job's plan.
    std::int64_t enqueue_or_requeue(const std::string& series_instance_uid, const JobPlan& plan = {});

    // Atomically takes the oldest queued job whose series has no running job and whose deferral (defer) has
    // passed: it becomes running, its
    // attempts grow by one and its progress restarts at 0. Returns nothing when no job is ready.
    std::optional<Job> claim_next();

    // Records the progress (0..1) of a running job. Throws Error(InvalidArgument) for a fraction outside
    // 0..1 or a job that is not running, Error(NotFound) for an unknown id (as every method taking an id).
    void progress(std::int64_t id, double fraction);

    // running -> done, with the series the conversion produced. Throws Error(InvalidArgument) unless running.
    void complete(std::int64_t id, const std::vector<std::string>& derived_series);

    // running -> queued while attempts < max_attempts, else -> failed; `reason` is kept in error. Also
    // -> failed when the series already has another queued job, which then does the work. Returns the new
    // state. Throws Error(InvalidArgument) unless running.
    JobState fail(std::int64_t id, const std::string& reason);

    // running -> queued without spending the attempt (a shutdown checkpoint is not the job's failure);
    // `reason` is kept in error. -> failed (superseded) when the series already has another queued job.
    // Returns the new state. Throws Error(InvalidArgument) unless running.
    JobState release(std::int64_t id, const std::string& reason);

    // running -> queued without spending the attempt, not to be claimed before `until`: the job found its
    // series incomplete and waits for the rest, or met a storage fault. `reason` is kept in error. -> failed
    // (superseded) when the series already has another queued job. Returns the new state. Throws Error(InvalidArgument)
    // unless running.
    JobState defer(std::int64_t id, WallTime until, const std::string& reason);

    // When the latest instance of the series arrived (record_activity); nothing when none was recorded.
    std::optional<WallTime> last_activity(const std::string& series_instance_uid);

    // failed -> queued, with its attempts and interruptions at 0 and its error cleared: an operator retries a
    // job after fixing what failed it. Returns the job as it is now. Throws Error(Conflict) unless the job
    // is failed or when its series already has a queued job (which does the work), Error(NotFound) for an
    // unknown id.
    Job retry(std::int64_t id);

    // A series sent again (an instance stored before arrived once more) whose newest job failed is made
    // active again at `when`, as record_activity does, so that the scheduler gives it a new job once it is
    // stable; a series whose newest job did not fail is left alone (a re-send of a converted series changes
    // nothing). Returns whether the series was made active.
    bool record_resend(const std::string& series_instance_uid, WallTime when);

    // queued|running -> skipped, recording the rule that decided it. Throws Error(InvalidArgument) for a
    // job in another state.
    void skip(std::int64_t id, const std::string& rule);

    // The crash case: every running job gives its attempt back, counts one interruption and goes back to
    // queued, or to failed once it was interrupted max_interruptions times (a slide that crashes the
    // process cannot loop forever). Call at start-up before any worker runs. Returns how many jobs were
    // requeued or failed.
    std::size_t recover_at_startup();

    // Throws Error(NotFound) for an unknown id.
    Job get(std::int64_t id);
    // Jobs matching `filter`, newest first, at most `limit`.
    std::vector<Job> list(const JobFilter& filter = {}, std::size_t limit = 100);
    // Number of jobs in each state (states without jobs are absent).
    std::map<JobState, std::int64_t> counts();

    // Notes that an instance of the series arrived at `when`; stability is measured from the latest one.
    // Call it for received instances only: derived series are outputs, never inputs.
    void record_activity(const std::string& series_instance_uid, WallTime when);

    // Series whose last instance is at least `stable` before `now` and whose current instances no job has
    // covered or will cover (no queued job, and no job claimed after the last instance), oldest activity
    // first.
    std::vector<std::string> due_series(WallTime now, std::chrono::seconds stable);
    // When the first series that due_series would list becomes due: the oldest last activity of a series
    // no job covers, plus `stable` (perhaps already past). Nothing when no series waits.
    std::optional<WallTime> next_due(std::chrono::seconds stable);

private:
    Job load(std::int64_t id);
    JobState state_of(std::int64_t id);
    void require_state(std::int64_t id, JobState actual, std::initializer_list<JobState> allowed, const char* action);
    std::optional<std::int64_t> queued_job_of(const std::string& series_instance_uid);
    // -> queued, unless `spent` (the job used up a bound) or another queued job supersedes it: -> failed.
    JobState requeue_or_fail(std::int64_t id, const std::string& series, bool spent, const std::string& reason);
    void record_activity_locked(const std::string& series_instance_uid, WallTime when);

    int max_attempts_;
    int max_interruptions_;
    std::mutex mutex_;
    Database db_;
};

}  // namespace scalestain
