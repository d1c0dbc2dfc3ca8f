#include "service/forward/outbox.hpp"

#include <filesystem>
#include <map>
#include <set>

#include "pipeline/base/error.hpp"
#include "service/common/index_db.hpp"

namespace scalestain {
namespace {

OutboxState state_from(const std::string& text) {
    if (text == "sent") return OutboxState::Sent;
    if (text == "failed") return OutboxState::Failed;
    return OutboxState::Pending;
}

const OutboxPolicy& checked(const OutboxPolicy& policy) {
    if (policy.retry_initial < std::chrono::seconds(1) || policy.retry_max < policy.retry_initial ||
        policy.max_attempts < 0 || policy.lease < std::chrono::seconds(1)) {
        throw Error(ErrorCode::InvalidArgument,
                    "outbox policy needs retry_initial >= 1 s (is " + std::to_string(policy.retry_initial.count()) +
                        "), retry_max >= retry_initial (is " + std::to_string(policy.retry_max.count()) +
                        "), max_attempts >= 0 (is " + std::to_string(policy.max_attempts) + ") and lease >= 1 s");
    }
    return policy;
}

std::string not_found(std::int64_t id) { return "no outbox entry " + std::to_string(id); }

}  // namespace

const char* to_string(OutboxState state) noexcept {
    switch (state) {
        case OutboxState::Pending:
            return "pending";
        case OutboxState::Sent:
            return "sent";
        case OutboxState::Failed:
            return "failed";
    }
    return "pending";
}

std::chrono::seconds retry_delay(const OutboxPolicy& policy, int failures) noexcept {
    std::chrono::seconds delay = policy.retry_initial;
    // Doubling stops at the cap, so large failure counts cannot overflow.
    for (int i = 1; i < failures && delay < policy.retry_max; ++i) delay *= 2;
    return std::min(delay, policy.retry_max);
}

Outbox::Outbox(const IndexLocation& index, const OutboxPolicy& policy)
    : root_(index.storage_root), policy_(checked(policy)), db_(connect_index(index)) {}

OutboxEntry Outbox::load(std::int64_t id) {
    Statement row = db_.prepare(
        "SELECT o.id, o.sop_instance_uid, o.destination, o.state, o.attempts, o.next_attempt_at, o.last_error,"
        " i.path FROM outbox o JOIN instances i USING (sop_instance_uid) WHERE o.id = ?");
    row.bind(1, id);
    if (!row.step()) throw Error(ErrorCode::NotFound, not_found(id));
    return {row.column_int64(0),      row.column_text(1),
            row.column_text(2),       state_from(row.column_text(3)),
            int(row.column_int64(4)), from_index_time(row.column_int64(5)),
            row.column_text(6),       (std::filesystem::path(root_) / row.column_text(7)).string()};
}

std::int64_t Outbox::enqueue(const std::string& sop_instance_uid, const std::string& destination, WallTime now) {
    std::lock_guard lock(mutex_);
    Transaction tx(db_);
    Statement stored = db_.prepare("SELECT 1 FROM instances WHERE sop_instance_uid = ?");
    stored.bind(1, sop_instance_uid);
    if (!stored.step()) {
        throw Error(ErrorCode::NotFound,
                    "cannot queue " + sop_instance_uid + " for " + destination + ": no such instance is stored");
    }
    Statement pending =
        db_.prepare("SELECT id FROM outbox WHERE sop_instance_uid = ? AND destination = ? AND state = 'pending'");
    pending.bind(1, sop_instance_uid).bind(2, destination);
    if (pending.step()) return pending.column_int64(0);
    Statement insert = db_.prepare(
        "INSERT INTO outbox (sop_instance_uid, destination, state, next_attempt_at, created_at)"
        " VALUES (?1, ?2, 'pending', ?3, ?3) RETURNING id");
    insert.bind(1, sop_instance_uid).bind(2, destination).bind(3, to_index_time(now)).step();
    const std::int64_t id = insert.column_int64(0);
    insert.reset();  // finishes the statement
    tx.commit();
    return id;
}

std::vector<OutboxEntry> Outbox::due(WallTime now, std::size_t limit) {
    std::lock_guard lock(mutex_);
    Transaction tx(db_);
    const std::int64_t at = to_index_time(now);
    Statement rows = db_.prepare(
        "SELECT id FROM outbox WHERE state = 'pending' AND next_attempt_at <= ?1"
        " AND (leased_until IS NULL OR leased_until <= ?1) ORDER BY next_attempt_at, id LIMIT ?2");
    rows.bind(1, at).bind(2, std::int64_t(std::min<std::size_t>(limit, INT64_MAX)));
    std::vector<std::int64_t> ids;
    while (rows.step()) ids.push_back(rows.column_int64(0));
    Statement lease = db_.prepare("UPDATE outbox SET leased_until = ? WHERE id = ?");
    std::vector<OutboxEntry> out;
    for (std::int64_t id : ids) {
        lease.reset();
        lease.bind(1, to_index_time(now + policy_.lease)).bind(2, id).run();
        out.push_back(load(id));
    }
    tx.commit();
    return out;
}

void Outbox::mark_sent(std::int64_t id, WallTime now) {
    std::lock_guard lock(mutex_);
    Transaction tx(db_);
    const OutboxEntry entry = load(id);
    if (entry.state != OutboxState::Pending) {
        throw Error(ErrorCode::InvalidArgument,
                    "cannot mark outbox entry " + std::to_string(id) + " sent: it is " + to_string(entry.state));
    }
    db_.prepare("UPDATE outbox SET state = 'sent', finished_at = ?, leased_until = NULL WHERE id = ?")
        .bind(1, to_index_time(now))
        .bind(2, id)
        .run();
    tx.commit();
}

OutboxEntry Outbox::mark_failed(std::int64_t id, const std::string& error, WallTime now, bool permanent) {
    std::lock_guard lock(mutex_);
    Transaction tx(db_);
    const OutboxEntry entry = load(id);
    if (entry.state != OutboxState::Pending) {
        throw Error(ErrorCode::InvalidArgument,
                    "cannot mark outbox entry " + std::to_string(id) + " failed: it is " + to_string(entry.state));
    }
    const int failures = entry.attempts + 1;
    const bool give_up = permanent || (policy_.max_attempts > 0 && failures >= policy_.max_attempts);
    db_.prepare(
           "UPDATE outbox SET attempts = ?, last_error = ?, state = ?, next_attempt_at = ?, finished_at = ?,"
           " leased_until = NULL WHERE id = ?")
        .bind(1, failures)
        .bind(2, error)
        .bind(3, give_up ? "failed" : "pending")
        .bind(4, to_index_time(give_up ? now : now + retry_delay(policy_, failures)))
        .bind(5, give_up ? std::optional<std::int64_t>(to_index_time(now)) : std::nullopt)
        .bind(6, id)
        .run();
    OutboxEntry updated = load(id);
    tx.commit();
    return updated;
}

std::vector<std::string> Outbox::recipients(const std::vector<std::string>& sop_instance_uids) {
    std::lock_guard lock(mutex_);
    std::set<std::string> out;
    Statement rows = db_.prepare(
        "SELECT DISTINCT destination FROM outbox WHERE sop_instance_uid = ? AND (state = 'sent' OR"
        " (state = 'pending' AND (attempts > 0 OR leased_until IS NOT NULL)))");
    for (const std::string& sop : sop_instance_uids) {
        rows.reset();
        rows.bind(1, sop);
        while (rows.step()) out.insert(rows.column_text(0));
    }
    return {out.begin(), out.end()};
}

std::size_t Outbox::withdraw(const std::vector<std::string>& sop_instance_uids) {
    std::lock_guard lock(mutex_);
    Transaction tx(db_);
    std::size_t deleted = 0;
    Statement remove = db_.prepare("DELETE FROM outbox WHERE sop_instance_uid = ?");
    for (const std::string& sop : sop_instance_uids) {
        remove.reset();
        remove.bind(1, sop).run();
        deleted += std::size_t(db_.changes());
    }
    tx.commit();
    return deleted;
}

std::vector<DeliverySummary> Outbox::deliveries(const std::vector<std::string>& series_instance_uids) {
    std::lock_guard lock(mutex_);
    std::map<std::string, DeliverySummary> by_destination;
    std::map<std::string, std::int64_t> last_failure_at;
    Statement rows = db_.prepare(
        "SELECT o.destination, o.state, count(*),"
        " max(CASE WHEN o.last_error != '' AND o.state != 'sent' THEN o.id END) FROM outbox o JOIN instances i USING "
        "(sop_instance_uid)"
        " WHERE i.series_instance_uid = ? GROUP BY o.destination, o.state");
    Statement error = db_.prepare("SELECT last_error FROM outbox WHERE id = ?");
    for (const std::string& series : series_instance_uids) {
        rows.reset();
        rows.bind(1, series);
        while (rows.step()) {
            DeliverySummary& summary = by_destination[rows.column_text(0)];
            summary.destination = rows.column_text(0);
            const OutboxState state = state_from(rows.column_text(1));
            const std::int64_t count = rows.column_int64(2);
            (state == OutboxState::Sent     ? summary.sent
             : state == OutboxState::Failed ? summary.failed
                                            : summary.pending) += count;
            if (rows.column_is_null(3)) continue;
            const std::int64_t id = rows.column_int64(3);
            std::int64_t& latest = last_failure_at[summary.destination];
            if (id <= latest) continue;
            latest = id;
            error.reset();
            error.bind(1, id);
            if (error.step()) summary.last_error = error.column_text(0);
        }
    }
    std::vector<DeliverySummary> out;
    for (auto& [name, summary] : by_destination) out.push_back(std::move(summary));
    return out;
}

std::size_t Outbox::recover_at_startup() {
    std::lock_guard lock(mutex_);
    db_.exec("UPDATE outbox SET leased_until = NULL WHERE state = 'pending' AND leased_until IS NOT NULL");
    return std::size_t(db_.changes());
}

std::int64_t Outbox::depth() {
    std::lock_guard lock(mutex_);
    Statement count = db_.prepare("SELECT count(*) FROM outbox WHERE state = 'pending'");
    count.step();
    return count.column_int64(0);
}

OutboxEntry Outbox::get(std::int64_t id) {
    std::lock_guard lock(mutex_);
    return load(id);
}

}  // namespace scalestain
