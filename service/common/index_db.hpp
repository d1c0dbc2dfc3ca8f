// The daemon's index: one SQLite file under the storage root holding what is stored (studies, series,
// instances, conflicts), what is to be done (jobs) and what is to be sent (outbox). Its schema is
// versioned: a file is brought up to kIndexSchemaVersion by running, in order, every migration it has not
// had yet, each in its own transaction, so an interrupted upgrade resumes where it stopped.
#pragma once

#include <string>

#include "service/common/sqlite.hpp"

namespace scalestain {

inline constexpr int kIndexSchemaVersion = 4;

// Where the index lives under a storage root: "<root>/index.sqlite".
std::string index_path_for(const std::string& storage_root);

// Opens the index at `path` (creating the file if needed) and migrates it to kIndexSchemaVersion.
// Returns the open connection (see sqlite.hpp for its thread model). Throws Error(Unsupported) when the
// file was written by a newer version of the schema, Error(CorruptData) when it is not a database,
// Error(Io) for other SQLite failures. Safe to call from several threads or processes at once: the
// migration runs under the write lock and rechecks the version there.
Database open_index(const std::string& path);

// The schema version recorded in `db` (0 for a file never migrated).
int schema_version(Database& db);

}  // namespace scalestain
