#include "service/jobs/job_queue.hpp"

#include <array>

#include "pipeline/base/error.hpp"
#include "service/common/index_db.hpp"

namespace scalestain {
namespace {

constexpr std::array<const char*, 5> kStateNames = {"queued", "running", "done", "failed", "skipped"};

std::int64_t now() { return to_index_time(WallClock::now()); }

std::string not_found(std::int64_t id) { return "no job " + std::to_string(id); }

// Binds a plan's importance mapping to parameters `first` and `first + 1`: NULL, NULL when unset.
void bind_range(Statement& statement, int first, const std::optional<ImportanceRange>& range) {
    if (range) {
        statement.bind(first, range->od_background).bind(first + 1, range->od_full);
    } else {
        statement.bind_null(first).bind_null(first + 1);
    }
}

// Binds an optional flag to parameter `index`: NULL when unset.
void bind_flag(Statement& statement, int index, const std::optional<bool>& flag) {
    if (flag) statement.bind(index, std::int64_t(*flag));
    else statement.bind_null(index);
}

std::optional<bool> flag_column(Statement& row, int index) {
    if (row.column_is_null(index)) return std::nullopt;
    return row.column_int64(index) != 0;
}

// Binds a plan's gate to parameters `first` .. `first + 2`: NULLs when unset.
void bind_gate(Statement& statement, int first, const std::optional<ImportanceGate>& gate) {
    if (gate) {
        statement.bind(first, std::string(gate_kind_name(gate->kind)))
            .bind(first + 1, std::int64_t(gate->size))
            .bind(first + 2, gate->od_floor);
    } else {
        statement.bind_null(first).bind_null(first + 1).bind_null(first + 2);
    }
}

}  // namespace

const char* to_string(JobState state) noexcept { return kStateNames[std::size_t(state)]; }

JobState job_state_from(std::string_view text) {
    for (std::size_t i = 0; i < kStateNames.size(); ++i) {
        if (text == kStateNames[i]) return JobState(i);
    }
    throw Error(ErrorCode::InvalidArgument, "unknown job state \"" + std::string(text) + "\"");
}

JobQueue::JobQueue(const IndexLocation& index, int max_attempts, int max_interruptions)
    : max_attempts_(max_attempts), max_interruptions_(max_interruptions), db_(connect_index(index)) {
    if (max_attempts < 1) {
        throw Error(ErrorCode::InvalidArgument,
                    "jobs.max_attempts must be at least 1, not " + std::to_string(max_attempts));
    }
    if (max_interruptions < 1) {
        throw Error(ErrorCode::InvalidArgument,
                    "jobs.max_interruptions must be at least 1, not " + std::to_string(max_interruptions));
    }
}

JobState JobQueue::state_of(std::int64_t id) {
    Statement row = db_.prepare("SELECT state FROM jobs WHERE id = ?");
    row.bind(1, id);
    if (!row.step()) throw Error(ErrorCode::NotFound, not_found(id));
    return job_state_from(row.column_text(0));
}

void JobQueue::require_state(std::int64_t id, JobState actual, std::initializer_list<JobState> allowed,
                             const char* action) {
    for (JobState s : allowed) {
        if (s == actual) return;
    }
    throw Error(ErrorCode::InvalidArgument,
                std::string("cannot ") + action + " job " + std::to_string(id) + ": it is " + to_string(actual));
}

std::optional<std::int64_t> JobQueue::queued_job_of(const std::string& series_instance_uid) {
    Statement row = db_.prepare("SELECT id FROM jobs WHERE series_instance_uid = ? AND state = 'queued'");
    row.bind(1, series_instance_uid);
    if (!row.step()) return std::nullopt;
    return row.column_int64(0);
}

Job JobQueue::load(std::int64_t id) {
    Statement row = db_.prepare(
        "SELECT id, series_instance_uid, state, attempts, progress, error, created_at, started_at, finished_at,"
        " stain, channel, rule, od_background, od_full, interruptions, gate, gate_size, gate_floor,"
        " estimate_vectors, estimate_floor,"
        " coalesce((SELECT s.study_instance_uid FROM series s WHERE s.series_instance_uid = jobs.series_instance_uid),"
        " '') FROM jobs WHERE id = ?");
    row.bind(1, id);
    if (!row.step()) throw Error(ErrorCode::NotFound, not_found(id));
    Job job;
    job.id = row.column_int64(0);
    job.series_instance_uid = row.column_text(1);
    job.state = job_state_from(row.column_text(2));
    job.attempts = int(row.column_int64(3));
    job.progress = row.column_double(4);
    job.error = row.column_text(5);
    job.created_at = from_index_time(row.column_int64(6));
    if (auto t = row.column_optional_int64(7)) job.started_at = from_index_time(*t);
    if (auto t = row.column_optional_int64(8)) job.finished_at = from_index_time(*t);
    job.plan = {row.column_text(9), row.column_text(10), row.column_text(11), std::nullopt, std::nullopt};
    if (!row.column_is_null(12) && !row.column_is_null(13))
        job.plan.range = ImportanceRange{row.column_double(12), row.column_double(13)};
    job.interruptions = int(row.column_int64(14));
    if (!row.column_is_null(15) && !row.column_is_null(16) && !row.column_is_null(17)) {
        const std::optional<GateKind> kind = parse_gate_kind(row.column_text(15));
        if (!kind) throw Error(ErrorCode::CorruptData, "job " + std::to_string(id) + " has an unknown gate");
        job.plan.gate = ImportanceGate{*kind, int(row.column_int64(16)), row.column_double(17)};
    }
    job.plan.estimate_vectors = flag_column(row, 18);
    job.plan.estimate_floor = flag_column(row, 19);
    job.study_instance_uid = row.column_text(20);
    Statement derived =
        db_.prepare("SELECT series_instance_uid FROM job_derived_series WHERE job_id = ? ORDER BY position");
    derived.bind(1, id);
    while (derived.step()) job.derived_series.push_back(derived.column_text(0));
    return job;
}

std::int64_t JobQueue::enqueue_or_requeue(const std::string& series_instance_uid, const JobPlan& plan) {
    std::lock_guard lock(mutex_);
    Transaction tx(db_);
    std::int64_t id = 0;
    if (auto queued = queued_job_of(series_instance_uid)) {
        id = *queued;
        if (!plan.stain.empty() || !plan.channel.empty() || !plan.rule.empty() || plan.range || plan.gate ||
            plan.estimate_vectors || plan.estimate_floor) {
            Statement update = db_.prepare(
                "UPDATE jobs SET stain = ?, channel = ?, rule = ?, od_background = ?, od_full = ?, gate = ?,"
                " gate_size = ?, gate_floor = ?, estimate_vectors = ?, estimate_floor = ? WHERE id = ?");
            update.bind(1, plan.stain).bind(2, plan.channel).bind(3, plan.rule);
            bind_range(update, 4, plan.range);
            bind_gate(update, 6, plan.gate);
            bind_flag(update, 9, plan.estimate_vectors);
            bind_flag(update, 10, plan.estimate_floor);
            update.bind(11, id).run();
        }
    } else {
        Statement insert = db_.prepare(
            "INSERT INTO jobs (series_instance_uid, state, created_at, stain, channel, rule, od_background, od_full,"
            " gate, gate_size, gate_floor, estimate_vectors, estimate_floor)"
            " VALUES (?, 'queued', ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?) RETURNING id");
        insert.bind(1, series_instance_uid).bind(2, now()).bind(3, plan.stain).bind(4, plan.channel).bind(5, plan.rule);
        bind_range(insert, 6, plan.range);
        bind_gate(insert, 8, plan.gate);
        bind_flag(insert, 11, plan.estimate_vectors);
        bind_flag(insert, 12, plan.estimate_floor);
        insert.step();
        id = insert.column_int64(0);
        insert.reset();  // finishes the statement
    }
    tx.commit();
    return id;
}

std::optional<Job> JobQueue::claim_next() {
    std::lock_guard lock(mutex_);
    Transaction tx(db_);
    Statement next = db_.prepare(
        "SELECT id FROM jobs j WHERE state = 'queued' AND (not_before IS NULL OR not_before <= ?) AND NOT EXISTS"
        " (SELECT 1 FROM jobs r WHERE r.series_instance_uid = j.series_instance_uid AND r.state = 'running')"
        " ORDER BY id LIMIT 1");
    next.bind(1, now());
    if (!next.step()) return std::nullopt;
    const std::int64_t id = next.column_int64(0);
    db_.prepare(
           "UPDATE jobs SET state = 'running', attempts = attempts + 1, progress = 0, started_at = ?,"
           " finished_at = NULL, not_before = NULL, generation = coalesce((SELECT generation FROM series_activity a"
           " WHERE a.series_instance_uid = jobs.series_instance_uid), 0) WHERE id = ?")
        .bind(1, now())
        .bind(2, id)
        .run();
    Job job = load(id);
    tx.commit();
    return job;
}

void JobQueue::progress(std::int64_t id, double fraction) {
    if (!(fraction >= 0.0 && fraction <= 1.0)) {
        throw Error(ErrorCode::InvalidArgument,
                    "progress of job " + std::to_string(id) + " must be within 0..1, not " + std::to_string(fraction));
    }
    std::lock_guard lock(mutex_);
    Transaction tx(db_);
    require_state(id, state_of(id), {JobState::Running}, "record progress of");
    db_.prepare("UPDATE jobs SET progress = ? WHERE id = ?").bind(1, fraction).bind(2, id).run();
    tx.commit();
}

void JobQueue::complete(std::int64_t id, const std::vector<std::string>& derived_series) {
    std::lock_guard lock(mutex_);
    Transaction tx(db_);
    require_state(id, state_of(id), {JobState::Running}, "complete");
    db_.prepare("UPDATE jobs SET state = 'done', progress = 1, error = '', finished_at = ? WHERE id = ?")
        .bind(1, now())
        .bind(2, id)
        .run();
    Statement insert = db_.prepare(
        "INSERT INTO job_derived_series (job_id, series_instance_uid, position) VALUES (?, ?, ?) ON CONFLICT DO"
        " NOTHING");
    for (std::size_t i = 0; i < derived_series.size(); ++i) {
        insert.reset();
        insert.bind(1, id).bind(2, derived_series[i]).bind(3, std::int64_t(i)).run();
    }
    tx.commit();
}

JobState JobQueue::requeue_or_fail(std::int64_t id, const std::string& series, bool spent, const std::string& reason) {
    std::string error = reason;
    JobState next = spent ? JobState::Failed : JobState::Queued;
    if (next == JobState::Queued) {
        if (auto other = queued_job_of(series)) {
            next = JobState::Failed;
            error += " (superseded by queued job " + std::to_string(*other) + ")";
        }
    }
    db_.prepare("UPDATE jobs SET state = ?, error = ?, finished_at = ? WHERE id = ?")
        .bind(1, to_string(next))
        .bind(2, error)
        .bind(3, next == JobState::Failed ? std::optional<std::int64_t>(now()) : std::nullopt)
        .bind(4, id)
        .run();
    return next;
}

JobState JobQueue::fail(std::int64_t id, const std::string& reason) {
    std::lock_guard lock(mutex_);
    Transaction tx(db_);
    const Job job = load(id);
    require_state(id, job.state, {JobState::Running}, "fail");
    const JobState next = requeue_or_fail(id, job.series_instance_uid, job.attempts >= max_attempts_, reason);
    tx.commit();
    return next;
}

JobState JobQueue::release(std::int64_t id, const std::string& reason) {
    std::lock_guard lock(mutex_);
    Transaction tx(db_);
    const Job job = load(id);
    require_state(id, job.state, {JobState::Running}, "release");
    db_.prepare("UPDATE jobs SET attempts = attempts - 1 WHERE id = ? AND attempts > 0").bind(1, id).run();
    const JobState next = requeue_or_fail(id, job.series_instance_uid, false, reason);
    tx.commit();
    return next;
}

JobState JobQueue::defer(std::int64_t id, WallTime until, const std::string& reason) {
    std::lock_guard lock(mutex_);
    Transaction tx(db_);
    const Job job = load(id);
    require_state(id, job.state, {JobState::Running}, "defer");
    db_.prepare(
           "UPDATE jobs SET attempts = CASE WHEN attempts > 0 THEN attempts - 1 ELSE 0 END, progress = 0,"
           " not_before = ? WHERE id = ?")
        .bind(1, to_index_time(until))
        .bind(2, id)
        .run();
    const JobState next = requeue_or_fail(id, job.series_instance_uid, false, reason);
    tx.commit();
    return next;
}

std::optional<WallTime> JobQueue::last_activity(const std::string& series_instance_uid) {
    std::lock_guard lock(mutex_);
    Statement row = db_.prepare("SELECT last_instance_at FROM series_activity WHERE series_instance_uid = ?");
    row.bind(1, series_instance_uid);
    if (!row.step()) return std::nullopt;
    return from_index_time(row.column_int64(0));
}

void JobQueue::skip(std::int64_t id, const std::string& rule) {
    std::lock_guard lock(mutex_);
    Transaction tx(db_);
    require_state(id, state_of(id), {JobState::Queued, JobState::Running}, "skip");
    // A job skipped before it was claimed decided on the instances there now.
    db_.prepare(
           "UPDATE jobs SET state = 'skipped', rule = ?, finished_at = ?, generation = CASE WHEN state = 'queued'"
           " THEN coalesce((SELECT generation FROM series_activity a"
           " WHERE a.series_instance_uid = jobs.series_instance_uid), 0) ELSE generation END WHERE id = ?")
        .bind(1, rule)
        .bind(2, now())
        .bind(3, id)
        .run();
    tx.commit();
}

std::size_t JobQueue::recover_at_startup() {
    std::lock_guard lock(mutex_);
    Transaction tx(db_);
    std::vector<std::pair<std::int64_t, std::pair<std::string, int>>> running;
    Statement rows = db_.prepare("SELECT id, series_instance_uid, interruptions FROM jobs WHERE state = 'running'");
    while (rows.step()) {
        running.push_back({rows.column_int64(0), {rows.column_text(1), int(rows.column_int64(2))}});
    }
    for (const auto& [id, job] : running) {
        // The daemon ended under the job: not the job's failure, so its attempt is given back; but a slide
        // that crashes the process would come here every time, hence the bound on interruptions.
        const int interruptions = job.second + 1;
        db_.prepare(
               "UPDATE jobs SET attempts = CASE WHEN attempts > 0 THEN attempts - 1 ELSE 0 END, interruptions = ?,"
               " progress = 0 WHERE id = ?")
            .bind(1, interruptions)
            .bind(2, id)
            .run();
        const bool spent = interruptions >= max_interruptions_;
        requeue_or_fail(id, job.first, spent,
                        spent ? "interrupted " + std::to_string(interruptions) +
                                    " times by the daemon's end (a slide that crashes the daemon?)"
                              : std::string("interrupted by a restart"));
    }
    tx.commit();
    return running.size();
}

Job JobQueue::get(std::int64_t id) {
    std::lock_guard lock(mutex_);
    return load(id);
}

std::vector<Job> JobQueue::list(const JobFilter& filter, std::size_t limit) {
    std::lock_guard lock(mutex_);
    Statement rows = db_.prepare(
        "SELECT id FROM jobs WHERE (?1 = '' OR state = ?1) AND (?2 = '' OR series_instance_uid = ?2)"
        " ORDER BY id DESC LIMIT ?3");
    rows.bind(1, filter.state ? to_string(*filter.state) : "")
        .bind(2, filter.series_instance_uid)
        .bind(3, std::int64_t(std::min<std::size_t>(limit, INT64_MAX)));
    std::vector<std::int64_t> ids;
    while (rows.step()) ids.push_back(rows.column_int64(0));
    std::vector<Job> jobs;
    for (std::int64_t id : ids) jobs.push_back(load(id));
    return jobs;
}

std::map<JobState, std::int64_t> JobQueue::counts() {
    std::lock_guard lock(mutex_);
    std::map<JobState, std::int64_t> out;
    Statement rows = db_.prepare("SELECT state, count(*) FROM jobs GROUP BY state");
    while (rows.step()) out[job_state_from(rows.column_text(0))] = rows.column_int64(1);
    return out;
}

Job JobQueue::retry(std::int64_t id) {
    std::lock_guard lock(mutex_);
    Transaction tx(db_);
    const Job job = load(id);
    if (job.state != JobState::Failed)
        throw Error(ErrorCode::Conflict, "cannot retry job " + std::to_string(id) + ": it is " + to_string(job.state) +
                                             ", only a failed job is retried");
    if (auto other = queued_job_of(job.series_instance_uid))
        throw Error(ErrorCode::Conflict, "cannot retry job " + std::to_string(id) + ": its series has queued job " +
                                             std::to_string(*other) + ", which does the work");
    db_.prepare(
           "UPDATE jobs SET state = 'queued', attempts = 0, interruptions = 0, progress = 0, error = '',"
           " finished_at = NULL, not_before = NULL WHERE id = ?")
        .bind(1, id)
        .run();
    Job retried = load(id);
    tx.commit();
    return retried;
}

bool JobQueue::record_resend(const std::string& series_instance_uid, WallTime when) {
    std::lock_guard lock(mutex_);
    Statement newest = db_.prepare("SELECT state FROM jobs WHERE series_instance_uid = ? ORDER BY id DESC LIMIT 1");
    newest.bind(1, series_instance_uid);
    if (!newest.step() || job_state_from(newest.column_text(0)) != JobState::Failed) return false;
    record_activity_locked(series_instance_uid, when);
    return true;
}

void JobQueue::record_activity(const std::string& series_instance_uid, WallTime when) {
    std::lock_guard lock(mutex_);
    record_activity_locked(series_instance_uid, when);
}

void JobQueue::record_activity_locked(const std::string& series_instance_uid, WallTime when) {
    db_.prepare(
           "INSERT INTO series_activity (series_instance_uid, last_instance_at, generation) VALUES (?1, ?2, 1)"
           " ON CONFLICT (series_instance_uid) DO UPDATE SET"
           " last_instance_at = CASE WHEN excluded.last_instance_at > series_activity.last_instance_at"
           " THEN excluded.last_instance_at ELSE series_activity.last_instance_at END,"
           " generation = series_activity.generation + 1")
        .bind(1, series_instance_uid)
        .bind(2, to_index_time(when))
        .run();
}

// The series_activity rows (alias a) whose current instances no job has covered or will cover.
constexpr const char* kUncovered =
    " NOT EXISTS (SELECT 1 FROM jobs j WHERE j.series_instance_uid = a.series_instance_uid"
    "  AND (j.state = 'queued' OR j.generation >= a.generation))";

std::vector<std::string> JobQueue::due_series(WallTime now_time, std::chrono::seconds stable) {
    std::lock_guard lock(mutex_);
    Statement rows = db_.prepare(std::string("SELECT a.series_instance_uid FROM series_activity a"
                                             " WHERE a.last_instance_at <= ? AND") +
                                 kUncovered + " ORDER BY a.last_instance_at, a.series_instance_uid");
    rows.bind(1, to_index_time(now_time - stable));
    std::vector<std::string> out;
    while (rows.step()) out.push_back(rows.column_text(0));
    return out;
}

std::optional<WallTime> JobQueue::next_due(std::chrono::seconds stable) {
    std::lock_guard lock(mutex_);
    Statement row =
        db_.prepare(std::string("SELECT min(a.last_instance_at) FROM series_activity a WHERE") + kUncovered);
    if (!row.step()) return std::nullopt;
    const std::optional<std::int64_t> oldest = row.column_optional_int64(0);
    if (!oldest) return std::nullopt;
    return from_index_time(*oldest) + stable;
}

}  // namespace scalestain
