// Persistent queue of (instance, destination) sends. An entry stays pending until a sender reports it
// sent, or failed for good; nothing in memory is needed to resume after a restart.
//   pending --mark_sent--> sent
//   pending --mark_failed--> pending (retry after a backoff) | failed (max_attempts reached, or a permanent
//                                                                   failure: retrying cannot help)
// due() hands entries out on a lease, so two senders polling at once never get the same entry and an
// entry handed to a sender that then dies becomes due again when the lease ends (or at start-up).
#pragma once

#include <chrono>
#include <cstdint>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "service/common/index_time.hpp"
#include "service/common/index_db.hpp"

namespace scalestain {

struct OutboxPolicy {
    std::chrono::seconds retry_initial{30};  // delay after the first failure; doubles with each further one
    std::chrono::seconds retry_max{3600};    // the delay never exceeds this
    int max_attempts = 0;                    // failed for good after this many failures; 0 = keep retrying
    std::chrono::seconds lease{600};         // how long a sender may hold an entry handed out by due()
};

enum class OutboxState { Pending, Sent, Failed };

// "pending", "sent", "failed".
const char* to_string(OutboxState state) noexcept;

struct OutboxEntry {
    std::int64_t id = 0;
    std::string sop_instance_uid;
    std::string destination;
    OutboxState state = OutboxState::Pending;
    int attempts = 0;  // failures so far
    WallTime next_attempt_at;
    std::string last_error;
    std::string path;  // absolute path of the stored instance
};

// What became of the sends of a set of series to one destination (a job's deliveries).
struct DeliverySummary {
    std::string destination;
    std::int64_t pending = 0;
    std::int64_t sent = 0;
    std::int64_t failed = 0;
    std::string last_error;  // the most recent failure's reason ("" when none failed)

    bool operator==(const DeliverySummary&) const = default;
};

// Delay before the retry that follows failure number `failures` (>= 1): retry_initial * 2^(failures-1),
// capped at retry_max. Deterministic (no jitter), so a schedule can be predicted and tested. Pure.
std::chrono::seconds retry_delay(const OutboxPolicy& policy, int failures) noexcept;

class Outbox {
public:
    // Opens the index of the store at `index` (creating and migrating it if needed). Throws
    // Error(InvalidArgument) for a policy with retry_initial < 1 s, retry_max < retry_initial, a negative
    // max_attempts or a lease < 1 s, and what connect_index() throws.
    Outbox(const IndexLocation& index, const OutboxPolicy& policy);

    // Every method is thread-safe (calls serialise on an internal mutex) and throws Error(Io) when the
    // index fails, Error(ResourceExhausted) when the disk is full; methods taking an id throw
    // Error(NotFound) for an unknown one.

    // Queues the stored instance for `destination`, due at once. Idempotent: returns the id of the pending
    // entry for the same pair when there is one. Throws Error(NotFound) when the instance is not stored.
    std::int64_t enqueue(const std::string& sop_instance_uid, const std::string& destination, WallTime now);

    // Up to `limit` pending entries due at `now` and not leased, oldest due first; each is leased until
    // now + policy.lease.
    std::vector<OutboxEntry> due(WallTime now, std::size_t limit);

    // pending -> sent. Throws Error(InvalidArgument) when the entry is not pending.
    void mark_sent(std::int64_t id, WallTime now);

    // Counts a failed attempt: pending -> pending, due again after retry_delay(), or -> failed once
    // max_attempts failures are reached or at once when `permanent` (sending again cannot succeed). Returns
    // the entry as it is now. Throws Error(InvalidArgument) when the entry is not pending.
    OutboxEntry mark_failed(std::int64_t id, const std::string& error, WallTime now, bool permanent = false);

    // The entries of the instances of `series_instance_uids`, counted by destination (sorted by name) and
    // state; destinations without entries are left out.
    std::vector<DeliverySummary> deliveries(const std::vector<std::string>& series_instance_uids);

    // The destinations (sorted, once each) that hold or may hold one of the instances: an entry sent, or
    // pending and handed to a sender (leased) or tried before (an answer may have been lost after the peer
    // stored it); not one that ended failed. They are the ones a rejection note of the instances must reach.
    std::vector<std::string> recipients(const std::vector<std::string>& sop_instance_uids);

    // Deletes every entry of the instances, whatever its state, so that they can leave the store: a
    // pending send of a withdrawn instance is never made. Returns how many entries were deleted.
    std::size_t withdraw(const std::vector<std::string>& sop_instance_uids);

    // Ends every lease, so entries handed to senders of a previous run are due again. Call at start-up;
    // returns how many entries were released.
    std::size_t recover_at_startup();

    // Number of pending entries.
    std::int64_t depth();

    OutboxEntry get(std::int64_t id);

private:
    OutboxEntry load(std::int64_t id);

    std::string root_;
    OutboxPolicy policy_;
    std::mutex mutex_;
    Database db_;
};

}  // namespace scalestain
