// Sends what the outbox holds: a background thread takes due entries (Outbox::due), groups them by
// destination, sends each group over one C-STORE association (dicom/net/store_scu.hpp) and records the
// outcome of every entry (mark_sent, or mark_failed with the reason, which schedules the retry with the
// outbox's backoff, or ends the entry failed at once when retrying cannot help: the peer accepts no
// presentation context for it, it cannot be decoded to a syntax the peer accepts, it is unreadable). Nothing is kept in
// memory between passes: entries are only ever marked after the peer answered, so a stop or crash mid-send leaves them
// pending, to be sent again after their lease (or at start-up, Outbox::recover_at_startup).
//
// Logs event=send_ok (destination, sop, status, syntax, transcoded) per sent entry and event=send_failed
// (destination, reason, attempts, state, next_attempt_ms; sop for a file the peer refused, count when the
// association failed), at error level once an entry ends failed; keeps scalestain_outbox_depth,
// scalestain_send_failures_total and scalestain_outbox_failed_total{reason} (entries ended failed: the
// permanent failure's name, or max_attempts) up to date.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <map>
#include <mutex>
#include <string>
#include <thread>

#include "dicom/net/store_scu.hpp"
#include "service/forward/destination.hpp"
#include "service/forward/outbox.hpp"

namespace scalestain {

struct DaemonMetrics;

struct ForwarderOptions {
    std::string calling_ae = "SCALESTAIN";      // our AE title on outgoing associations
    std::chrono::milliseconds idle_poll{1000};  // how often to look for due retries when idle
    std::size_t batch_limit = 256;              // entries taken per pass
    std::chrono::seconds connect_timeout{30};
    std::chrono::seconds dimse_timeout{120};
    std::string temp_directory;  // where files a destination cannot take as stored are transcoded; "": system's
};

// Outcome of one pass, for tests and logs.
struct ForwardPass {
    std::size_t sent = 0;
    std::size_t failed = 0;
};

class Forwarder {
public:
    // Keeps references to `outbox` and `metrics`, which must outlive the forwarder. `destinations` are
    // the configured destinations by name (the name the outbox entries carry). Does not start the thread.
    Forwarder(Outbox& outbox, std::map<std::string, Destination> destinations, DaemonMetrics& metrics,
              ForwarderOptions options = {});
    ~Forwarder();  // stop()
    Forwarder(const Forwarder&) = delete;
    Forwarder& operator=(const Forwarder&) = delete;

    // Starts the sending thread. Throws Error(InvalidArgument) when already started.
    void start();
    // Asks the thread to end after the group being sent and waits for it. Idempotent; thread-safe.
    void stop();
    // Makes the thread look at the outbox now (call after Outbox::enqueue) instead of at its next poll.
    // Thread-safe, never blocks.
    void wake() noexcept;

    // One pass on the calling thread: sends every entry due at `now` (up to batch_limit) and records the
    // outcomes. Returns the counts. Throws Error(Io) when the outbox cannot be read or written (a failed
    // send is recorded, not thrown). Thread-safe with respect to the background thread (the outbox lease
    // keeps them from sending an entry twice).
    ForwardPass run_once(WallTime now);

private:
    void loop();
    void send_group(const std::string& destination, const std::vector<OutboxEntry>& entries, WallTime now,
                    ForwardPass& pass);
    // Marks `entry` failed; returns it as it is now. Counts it in scalestain_outbox_failed_total when it
    // ended failed.
    OutboxEntry record_failure(const OutboxEntry& entry, const std::string& reason, SendFailure failure, WallTime now,
                               bool log_each);

    Outbox& outbox_;
    std::map<std::string, Destination> destinations_;
    DaemonMetrics& metrics_;
    ForwarderOptions options_;

    std::mutex mutex_;
    std::condition_variable wakeup_;
    bool woken_ = false;
    bool stopping_ = false;
    std::thread thread_;
};

}  // namespace scalestain
