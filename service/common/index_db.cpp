#include "service/common/index_db.hpp"

#include <array>
#include <filesystem>
#include <regex>
#include <string_view>

#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

// Migration N brings the schema from version N to N+1. Only ever append: a released migration is never
// edited, because databases in the field have already run it.
//
// The text is SQLite's; for PostgreSQL, for_dialect() turns its column types into PostgreSQL's. A step
// that only one backend can take goes into `sqlite_only` (PostgreSQL databases start at the newest
// schema's tables, so they never hold the data such a step converts).
//
// Times are integer milliseconds since the Unix epoch (UTC). Paths are relative to the storage root so the
// store can be moved as a whole.
struct Migration {
    std::string_view sql;
    std::string_view sqlite_only = {};
};

constexpr std::array<Migration, kIndexSchemaVersion> kMigrations = {{
    {R"sql(
CREATE TABLE studies (
    study_instance_uid TEXT PRIMARY KEY,
    patient_id TEXT NOT NULL DEFAULT '',
    patient_name TEXT NOT NULL DEFAULT '',
    study_date TEXT NOT NULL DEFAULT '',
    study_time TEXT NOT NULL DEFAULT '',
    study_description TEXT NOT NULL DEFAULT '',
    accession_number TEXT NOT NULL DEFAULT ''
);
CREATE TABLE series (
    series_instance_uid TEXT PRIMARY KEY,
    study_instance_uid TEXT NOT NULL REFERENCES studies(study_instance_uid),
    modality TEXT NOT NULL DEFAULT '',
    series_description TEXT NOT NULL DEFAULT '',
    series_number INTEGER,
    origin TEXT NOT NULL CHECK (origin IN ('received', 'derived')),
    derived_from_series TEXT NOT NULL DEFAULT ''
);
CREATE INDEX series_by_study ON series(study_instance_uid);
CREATE TABLE instances (
    sop_instance_uid TEXT PRIMARY KEY,
    sop_class_uid TEXT NOT NULL,
    series_instance_uid TEXT NOT NULL REFERENCES series(series_instance_uid),
    instance_number INTEGER,
    transfer_syntax_uid TEXT NOT NULL DEFAULT '',
    path TEXT NOT NULL UNIQUE,
    size_bytes INTEGER NOT NULL,
    sha256 TEXT NOT NULL,
    received_at INTEGER NOT NULL,
    calling_ae TEXT NOT NULL DEFAULT '',
    origin TEXT NOT NULL CHECK (origin IN ('received', 'derived')),
    derived_from_series TEXT NOT NULL DEFAULT ''
);
CREATE INDEX instances_by_series ON instances(series_instance_uid, instance_number);
-- A different object sent under a SOP Instance UID already stored: kept for inspection, never served.
CREATE TABLE conflicts (
    id INTEGER PRIMARY KEY,
    sop_instance_uid TEXT NOT NULL,
    series_instance_uid TEXT NOT NULL DEFAULT '',
    study_instance_uid TEXT NOT NULL DEFAULT '',
    path TEXT NOT NULL UNIQUE,
    size_bytes INTEGER NOT NULL,
    sha256 TEXT NOT NULL,
    received_at INTEGER NOT NULL,
    calling_ae TEXT NOT NULL DEFAULT ''
);
CREATE INDEX conflicts_by_sop ON conflicts(sop_instance_uid);
-- Last instance time per series; generation counts instances recorded, so a job can say which set of
-- instances it covers.
CREATE TABLE series_activity (
    series_instance_uid TEXT PRIMARY KEY,
    last_instance_at INTEGER NOT NULL,
    generation INTEGER NOT NULL
);
CREATE TABLE jobs (
    id INTEGER PRIMARY KEY,
    series_instance_uid TEXT NOT NULL,
    state TEXT NOT NULL CHECK (state IN ('queued', 'running', 'done', 'failed', 'skipped')),
    attempts INTEGER NOT NULL DEFAULT 0,
    progress REAL NOT NULL DEFAULT 0 CHECK (progress >= 0 AND progress <= 1),
    error TEXT NOT NULL DEFAULT '',
    created_at INTEGER NOT NULL,
    started_at INTEGER,
    finished_at INTEGER,
    generation INTEGER NOT NULL DEFAULT 0,
    stain TEXT NOT NULL DEFAULT '',
    channel TEXT NOT NULL DEFAULT '',
    rule TEXT NOT NULL DEFAULT ''
);
-- At most one waiting job per series: new instances join it instead of queueing another.
CREATE UNIQUE INDEX jobs_one_queued_per_series ON jobs(series_instance_uid) WHERE state = 'queued';
CREATE UNIQUE INDEX jobs_one_running_per_series ON jobs(series_instance_uid) WHERE state = 'running';
CREATE INDEX jobs_by_state ON jobs(state, id);
CREATE INDEX jobs_by_series ON jobs(series_instance_uid, id);
CREATE TABLE job_derived_series (
    job_id INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
    series_instance_uid TEXT NOT NULL,
    PRIMARY KEY (job_id, series_instance_uid)
);
CREATE TABLE outbox (
    id INTEGER PRIMARY KEY,
    sop_instance_uid TEXT NOT NULL REFERENCES instances(sop_instance_uid),
    destination TEXT NOT NULL,
    state TEXT NOT NULL CHECK (state IN ('pending', 'sent', 'failed')),
    attempts INTEGER NOT NULL DEFAULT 0,
    next_attempt_at INTEGER NOT NULL,
    last_error TEXT NOT NULL DEFAULT '',
    created_at INTEGER NOT NULL,
    finished_at INTEGER,
    leased_until INTEGER  -- handed to a sender until then; NULL when not handed out
);
CREATE UNIQUE INDEX outbox_one_pending ON outbox(sop_instance_uid, destination) WHERE state = 'pending';
CREATE INDEX outbox_due ON outbox(state, next_attempt_at, id);
)sql"},
    // 1 -> 2: a job's importance mapping, from a processing rule that sets one; NULL: the workers' default.
    {R"sql(
ALTER TABLE jobs ADD COLUMN od_background REAL;
ALTER TABLE jobs ADD COLUMN od_full REAL;
)sql"},
    // 2 -> 3: runs of a job cut short by the daemon's end (kill, crash, power loss), counted apart from
    // attempts, which count the job's own failures; and the time before which a queued job is not claimed
    // (a series whose pyramid lacks levels waits for them); NULL: at once.
    {R"sql(
ALTER TABLE jobs ADD COLUMN interruptions INTEGER NOT NULL DEFAULT 0;
ALTER TABLE jobs ADD COLUMN not_before INTEGER;
)sql"},
    // 3 -> 4: a job's spatial gate, from a processing rule that sets one; NULL: the workers' default.
    {R"sql(
ALTER TABLE jobs ADD COLUMN gate TEXT;
ALTER TABLE jobs ADD COLUMN gate_size INTEGER;
ALTER TABLE jobs ADD COLUMN gate_floor REAL;
)sql"},
    // 4 -> 5: the order of a job's derived series, which SQLite kept as the rows' rowid and PostgreSQL has
    // no column for.
    {R"sql(
ALTER TABLE job_derived_series ADD COLUMN position INTEGER NOT NULL DEFAULT 0;
)sql",
     R"sql(
UPDATE job_derived_series SET position = rowid;
)sql"},
    // 5 -> 6: a job's estimates from the slide (1/0), from a processing rule that sets them; NULL: the
    // workers' default.
    {R"sql(
ALTER TABLE jobs ADD COLUMN estimate_vectors INTEGER;
ALTER TABLE jobs ADD COLUMN estimate_floor INTEGER;
)sql"},
}};

// SQLite's column types as PostgreSQL's: 64-bit integers (times are milliseconds), an integer primary key
// as an identity column (SQLite's rowid alias), REAL as double precision (SQLite's REAL is 8 bytes).
std::string for_dialect(std::string_view sql, Dialect dialect) {
    std::string text(sql);
    if (dialect == Dialect::Sqlite) return text;
    text = std::regex_replace(text, std::regex(R"(\bINTEGER PRIMARY KEY\b)"),
                              "BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY");
    text = std::regex_replace(text, std::regex(R"(\bINTEGER\b)"), "BIGINT");
    return std::regex_replace(text, std::regex(R"(\bREAL\b)"), "DOUBLE PRECISION");
}

int read_version(Database& db) {
    if (!db.has_table("schema_version")) return 0;
    Statement version = db.prepare("SELECT version FROM schema_version");
    return version.step() ? int(version.column_int64(0)) : 0;
}

}  // namespace

std::string index_path_for(const std::string& storage_root) {
    return (std::filesystem::path(storage_root) / "index.sqlite").string();
}

int schema_version(Database& db) { return read_version(db); }

Database open_index(const std::string& path) { return migrate_index(Database::open_sqlite(path)); }

Database connect_index(const IndexLocation& location) {
    const DatabaseSettings& settings = location.database;
    if (settings.url.empty()) return open_index(index_path_for(location.storage_root));
    return migrate_index(Database::open_postgres(settings.url, settings.password_file));
}

Database migrate_index(Database db) {
    for (;;) {
        Transaction tx(db);
        const int version = read_version(db);
        if (version > kIndexSchemaVersion) {
            throw Error(ErrorCode::Unsupported, "index " + db.name() + " has schema version " +
                                                    std::to_string(version) + ", newer than the supported " +
                                                    std::to_string(kIndexSchemaVersion) +
                                                    ": it was written by a newer scalestaind");
        }
        if (version == kIndexSchemaVersion) {
            tx.commit();
            return db;
        }
        const Migration& migration = kMigrations[std::size_t(version)];
        db.exec(for_dialect(migration.sql, db.dialect()));
        if (db.dialect() == Dialect::Sqlite && !migration.sqlite_only.empty()) db.exec(migration.sqlite_only);
        db.exec("CREATE TABLE IF NOT EXISTS schema_version (version INTEGER NOT NULL)");
        db.exec("DELETE FROM schema_version");
        db.prepare("INSERT INTO schema_version (version) VALUES (?)").bind(1, version + 1).run();
        tx.commit();
    }
}

}  // namespace scalestain
