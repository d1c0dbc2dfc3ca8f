// Faults that are not a job's own: the storage refusing writes (read-only, not permitted: Unavailable), a
// full disk or quota (ResourceExhausted), the index busy or failing under it (Unavailable, see database.hpp).
// A job that meets one is put back in the queue without spending an attempt, to be retried after an
// exponential backoff (jobs.fault_retry_initial_seconds doubling up to jobs.fault_retry_max_seconds); the
// daemon is not ready while the fault lasts (/readyz names it, scalestain_storage_fault is 1), and the first
// job that succeeds afterwards clears it. Failing such a job for good would leave it failed once the disk
// has room again, though nothing was wrong with it.
#pragma once

#include <chrono>
#include <exception>
#include <mutex>
#include <optional>
#include <string>

#include "service/common/index_time.hpp"

namespace scalestain {

// Whether `e` is one of the faults above (by its ErrorCode: Unavailable or ResourceExhausted; the latter
// also covers a codec or thread that could not be allocated, likewise the machine's state, not the slide's).
bool is_storage_fault(const std::exception& e) noexcept;

struct FaultBackoff {
    std::chrono::seconds initial{5};
    std::chrono::seconds max{300};
};

// The daemon's current storage fault, shared by the workers, /readyz and /metrics. Thread-safe.
class StorageFaults {
public:
    explicit StorageFaults(FaultBackoff backoff) : backoff_(backoff) {}

    // Notes a fault at `now`; returns how long the job that met it waits before it is retried: initial,
    // doubled for every fault since the fault began, at most max.
    std::chrono::seconds record(const std::string& reason, WallTime now);
    // A job succeeded: the storage takes writes again. Returns whether a fault was active.
    bool clear();

    bool active() const;
    // "" when no fault is active, else "storage fault: REASON since YYYY-MM-DDTHH:MM:SSZ (met N times)".
    std::string unready_reason() const;

private:
    FaultBackoff backoff_;
    mutable std::mutex mutex_;
    std::optional<WallTime> since_;
    std::string reason_;
    int faults_ = 0;
};

}  // namespace scalestain
