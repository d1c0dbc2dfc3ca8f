// The daemon's conversion workers: each thread claims the next queued job, converts the series' stored
// instances (convert_series) into a staging folder under the store's tmp folder, publishes the result
// (DerivedPublisher: the derived files stored as derived and queued for every destination, the derived
// series of earlier runs of the same source withdrawn with IOCM rejection notes), then completes the job with
// the derived series. A failure fails the job with its reason (requeued while attempts are left), unless
// it is a storage fault (storage_faults.hpp): then the job goes back to the queue after a backoff, no
// attempt spent. A stop cancels running conversions at the next strip and puts their jobs back in the
// queue; a stopping worker claims no new job.
// A job is completed only once publish() returned, its result durable and queued: a crash before leaves
// the job running, the next start's recovery queues it again, and its rerun publishes the same files again
// (derived_publisher.hpp says why that is safe at every step).
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "service/convert/conversion_params.hpp"
#include "service/jobs/job_queue.hpp"
#include "service/jobs/storage_faults.hpp"
#include "service/publish/derived_publisher.hpp"

namespace scalestain {

class InstanceStore;
class InstanceCatalog;
struct WsiSeries;
class Outbox;
struct DaemonMetrics;

struct JobWorkerOptions {
    int workers = 1;               // threads claiming jobs
    unsigned threads_per_job = 0;  // pixel threads of each conversion; 0: one per core
    // What a job computes ([processing]), with the stain, channel and importance mapping of its plan (the
    // rule that decided it) in place of these where the plan sets them.
    ConversionParams defaults;
    std::chrono::milliseconds strip_delay{0};   // pause after every strip (jobs.strip_delay_ms); stop() ends it
    std::vector<std::string> destinations;      // names the outbox sends each derived instance to
    std::chrono::milliseconds idle_poll{1000};  // how often idle workers look for jobs without a wake()
    // A series whose pyramid visibly lacks levels (pyramid_gaps) is not converted until this long after its
    // last instance (jobs.incomplete_grace_seconds; 0: at once); until then its job is deferred, looked at
    // again every `incomplete_recheck`, and converted as soon as the gap closes.
    std::chrono::seconds incomplete_grace{0};
    std::chrono::seconds incomplete_recheck{5};
    // How long a job that met a storage fault waits before it is retried (jobs.fault_retry_*_seconds).
    FaultBackoff fault_backoff;
    // Called (from a worker thread) after derived instances were queued in the outbox, so a sender can
    // start at once. Must be thread-safe.
    std::function<void()> on_outbox_enqueued;
};

// Sets scalestain_jobs{state} for every state from the queue's counts (0 for states without jobs).
// Throws what JobQueue::counts throws. Thread-safe.
void publish_job_counts(JobQueue& queue, DaemonMetrics& metrics);

// The Content Date/Time of a series' derived instances, "YYYYMMDDHHMMSS" (local time): when its first
// instance was received. Fixed for a series, so that a job rerun after a crash writes byte-identical
// files, and a rerun after new instances writes identical files for the pyramids those do not change.
std::string derived_content_datetime(std::int64_t first_received_at_ms);

class JobWorkers {
public:
    // Keeps references; all must outlive this. Throws Error(InvalidArgument) for workers < 1.
    JobWorkers(InstanceStore& store, InstanceCatalog& catalog, JobQueue& queue, Outbox& outbox, DaemonMetrics& metrics,
               JobWorkerOptions options);
    ~JobWorkers();  // stop()
    JobWorkers(const JobWorkers&) = delete;
    JobWorkers& operator=(const JobWorkers&) = delete;

    // Starts the worker threads. Call once.
    void start();
    // Makes idle workers look for a job now (the scheduler queued one). Thread-safe.
    void wake();
    // The start of a stop, without waiting: no job is claimed from now on, and running conversions are
    // cancelled at their next strip (their jobs go back to queued through JobQueue::release with reason
    // "interrupted: daemon stopping", which gives the attempt back: a shutdown is not the job's failure).
    // A job past its conversion (storing its results) finishes. Idempotent; thread-safe.
    void begin_stop();
    // begin_stop(), then joins the threads. Idempotent; thread-safe.
    void stop();

    // The storage fault the workers met, if any (for /readyz and /metrics).
    const StorageFaults& storage_faults() const noexcept { return faults_; }

    // Claims one job and runs it on the calling thread, as a worker thread does (after begin_stop(), the
    // conversion is checkpointed at its first strip). Returns the job as it is afterwards (done, queued
    // again or failed), nothing when no job was ready. Never throws for a failing conversion (the job
    // records it); throws Error(Io) when the index fails.
    std::optional<Job> run_one();

private:
    void loop();
    void run(const Job& job);
    void pause_after_strip();
    // Puts a job that met a storage fault back in the queue, to be claimed after the backoff; an index
    // that cannot take even that is tried again until it can or the workers stop.
    void postpone_for_fault(const Job& job, const std::exception& fault, std::chrono::steady_clock::time_point t0);
    // Waits `delay` or until stop; false when stopping.
    bool wait_unless_stopping(std::chrono::milliseconds delay);
    // Defers the job when its series has gaps and the grace after its last instance has not passed; true
    // when it did. After the grace the gaps are noted and the job converts what is there.
    bool deferred_for_gaps(const Job& job, const WsiSeries& series);

    InstanceStore& store_;
    InstanceCatalog& catalog_;
    JobQueue& queue_;
    DaemonMetrics& metrics_;
    JobWorkerOptions options_;
    DerivedPublisher publisher_;  // after options_: made from its destinations and on_outbox_enqueued
    StorageFaults faults_;
    std::atomic<bool> stopping_{false};
    std::mutex mutex_;
    std::condition_variable wake_;
    bool woken_ = false;
    std::vector<std::thread> threads_;
};

}  // namespace scalestain
