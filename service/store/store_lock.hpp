// The exclusive claim of one daemon on a storage root: an flock(2) on <root>/scalestaind.lock, which holds
// the PID of the process that has it. Two daemons on one store would delete each other's temp files at
// recovery, requeue each other's running jobs and run workers on the same index; the lock is taken before
// any of that, so the second one stops at start instead. The kernel releases it when the process ends,
// however it ends (kill -9 included): a stale lock file never blocks a restart.
#pragma once

#include <string>

namespace scalestain {

inline constexpr const char* kStoreLockFile = "scalestaind.lock";

class StoreLock {
public:
    // Creates `root` if needed and locks <root>/scalestaind.lock, writing this process's PID into it.
    // Throws Error(Unavailable) "storage ROOT is in use by process PID (lock file PATH)" when another
    // process (or another StoreLock of this one) holds it, Error(Io) / Error(Unavailable) when the file
    // cannot be created or written.
    explicit StoreLock(const std::string& root);
    ~StoreLock();  // releases the lock; the file stays (its content is stale from then on)
    StoreLock(const StoreLock&) = delete;
    StoreLock& operator=(const StoreLock&) = delete;

    const std::string& path() const noexcept { return path_; }

private:
    std::string path_;
    int fd_ = -1;
};

// The PID a temp file name under tmp/ carries as its owner: the first all-digit field between '-' of the
// name ("incoming-PID-...", "http-body-PID-...", "job-PID-ID"); 0 when it carries none.
long owner_pid_of_temp_name(const std::string& name);

// Whether the process `pid` still runs (kill(pid, 0) finds it). Thread-safe.
bool process_alive(long pid);

}  // namespace scalestain
