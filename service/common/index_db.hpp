// The daemon's index: what is stored (studies, series, instances, conflicts), what is to be done (jobs) and
// what is to be sent (outbox). It lives in one SQLite file under the storage root (the default) or in a
// PostgreSQL database (database.url). Its schema is versioned: a database is brought up to
// kIndexSchemaVersion by running, in order, every migration it has not had yet, each in its own
// transaction, so an interrupted upgrade resumes where it stopped.
#pragma once

#include <string>

#include "service/common/database.hpp"

namespace scalestain {

inline constexpr int kIndexSchemaVersion = 6;

// The daemon's `database` settings.
struct DatabaseSettings {
    std::string url;            // postgresql://USER@HOST:PORT/DB; empty: the SQLite file under the storage root
    std::string password_file;  // its first line is the PostgreSQL password; empty: none or libpq's own

    bool operator==(const DatabaseSettings&) const = default;
};

// Where a store's index is: its storage root (the files, and the SQLite index unless database.url is set)
// and the database settings. Converts from a storage root alone: the SQLite index there.
struct IndexLocation {
    IndexLocation(std::string root, DatabaseSettings settings = {})  // NOLINT: a root alone means SQLite
        : storage_root(std::move(root)), database(std::move(settings)) {}
    std::string storage_root;
    DatabaseSettings database;
};

// Where the SQLite index lives under a storage root: "<root>/index.sqlite".
std::string index_path_for(const std::string& storage_root);

// Opens the SQLite index at `path` (creating the file if needed) and migrates it to kIndexSchemaVersion.
// Returns the open connection (see database.hpp for its thread model). Throws Error(Unsupported) when the
// database was written by a newer version of the schema, Error(CorruptData) when it is not a database,
// Error(Io) for other failures. Safe to call from several threads or processes at once: the migration runs
// under the write lock and rechecks the version there.
Database open_index(const std::string& path);

// Opens the index at `location` (the SQLite file under its root, or the PostgreSQL database of its
// settings) and migrates it as open_index() does; throws what Database::open_sqlite/open_postgres and
// open_index() throw.
Database connect_index(const IndexLocation& location);

// Brings an open database to kIndexSchemaVersion (see open_index); returns it.
Database migrate_index(Database db);

// The schema version recorded in `db` (0 for a database never migrated).
int schema_version(Database& db);

}  // namespace scalestain
