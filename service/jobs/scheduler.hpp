// Turns stable series into jobs: as soon as a series' last instance is jobs.stable_seconds old (the
// scheduler sleeps until the next series is due, and looks at least once a period), every series that
// is and that no job covers yet is decided by the processing rules and queued with its plan, or
// recorded as a skipped job naming the rule that skipped it.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>

#include "service/common/index_time.hpp"
#include "service/jobs/processing_rules.hpp"

namespace scalestain {

class InstanceCatalog;
class JobQueue;
struct DaemonMetrics;

struct SchedulerOptions {
    std::chrono::seconds stable{30};
    std::chrono::milliseconds period{1000};
    // Called after a job was queued (from the scheduler's thread), e.g. to wake the workers.
    std::function<void()> on_queued;
};

class Scheduler {
public:
    // Keeps references; all must outlive this.
    Scheduler(InstanceCatalog& catalog, JobQueue& queue, DaemonMetrics& metrics, ProcessingRules rules,
              SchedulerOptions options);
    ~Scheduler();  // stop()
    Scheduler(const Scheduler&) = delete;
    Scheduler& operator=(const Scheduler&) = delete;

    // Starts the thread that calls run_once when a series is due, and at least every period. Call once.
    void start();
    // Stops and joins the thread. Idempotent; thread-safe.
    void stop();

    // Decides every series due at `now`: queues a job with its plan (logs event=job_queued with the
    // stain, channel and rule) or records a skipped job (event=series_skipped with the rule). A series
    // whose instances cannot be read is queued with the defaults, so its failure shows in the job.
    // Returns how many series were decided. Throws Error(Io) when the index fails. Not concurrent with
    // itself (the thread is the only caller once started).
    std::size_t run_once(WallTime now);

private:
    void loop();

    InstanceCatalog& catalog_;
    JobQueue& queue_;
    DaemonMetrics& metrics_;
    ProcessingRules rules_;
    SchedulerOptions options_;
    std::mutex mutex_;
    std::condition_variable cv_;
    bool stopping_ = false;
    std::thread thread_;
};

}  // namespace scalestain
