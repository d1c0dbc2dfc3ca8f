// The durable store of DICOM instances: files under a storage root plus their rows in the index
// (index_db.hpp). Layout under the root:
//   instances/<study uid>/<series uid>/<sop uid>.dcm   the authoritative copy of each SOP Instance
//   conflicts/<sop uid>.<sha256 prefix>.dcm            different objects sent later under a stored SOP UID
//   tmp/                                               files being received (see new_temp_path)
//   index.sqlite                                       the index (unless database.url names another)
// One InstanceStore per storage root and process: the daemon owns the root.
#pragma once

#include <cstdint>
#include <functional>
#include <mutex>
#include <string>
#include <vector>

#include "service/store/instance_records.hpp"
#include "service/common/index_db.hpp"
#include "pipeline/base/storage_files.hpp"

namespace scalestain {

enum class StoreOutcome {
    Stored,     // new instance, now durable
    Duplicate,  // the same data set (the bytes after the File Meta Information, data_set_bytes.hpp) is
                // stored under this SOP Instance UID: nothing stored twice (unless the stored copy had gone
                // missing: a byte-identical re-send then takes its place)
    Conflict,   // different bytes under a stored SOP Instance UID: kept apart in conflicts/ (indexed there),
                // the first stays authoritative; the intake refuses such an instance (instance_intake.hpp)
};

// "stored" / "duplicate" / "conflict".
const char* to_string(StoreOutcome outcome) noexcept;

struct StoreResult {
    StoreOutcome outcome = StoreOutcome::Stored;
    std::string path;  // absolute path of the authoritative copy (Stored, Duplicate) or of the conflict copy
    std::string sha256;
    std::uint64_t size_bytes = 0;
};

// Reads the identifying attributes from a stored file; throws scalestain::Error when it cannot.
using HeaderReader = std::function<InstanceMeta(const std::string& path)>;

struct RecoveryReport {
    std::size_t temp_files_removed = 0;
    std::vector<std::string> reindexed;    // relative paths of files found without an index row, now indexed
    std::vector<std::string> unindexable;  // relative paths of files left in place: unreadable or misplaced
    std::vector<std::string> missing;      // SOP Instance UIDs whose indexed file is gone
};

struct StorageUsage {
    std::uint64_t used_bytes = 0;  // sum of the indexed instance and conflict sizes
    std::uint64_t free_bytes = 0;  // available on the storage file system
};

class InstanceStore {
public:
    // Opens (creating and migrating as needed) the store at `index.storage_root`, its index where `index`
    // says. Stores are refused while the file system has fewer than `min_free_bytes` available. Throws
    // Error(Io) when the root cannot be created, and what connect_index() throws.
    explicit InstanceStore(const IndexLocation& index, std::uint64_t min_free_bytes = 0);

    // A fresh unique path in <root>/tmp (the file is not created) for a receiver to write an incoming
    // instance to; only files there can be renamed into the store atomically. Thread-safe.
    std::string new_temp_path();

    // Takes ownership of the complete file at `temp_path` and makes it part of the store: on return or
    // throw the temp file no longer exists (it was moved into place or deleted). Success is returned only
    // once the file, its folder and the index row are on disk. Returns the outcome (see StoreOutcome).
    // Throws Error(InvalidArgument) for a missing or malformed UID (UIDs become path components),
    // Error(ResourceExhausted) when free space is below the limit or the disk fills up (nothing already
    // stored is touched), Error(Io) for other failures. Thread-safe: of concurrent stores under one SOP
    // Instance UID exactly one wins (Stored), the others are Duplicate or Conflict, and the file in place is
    // always the one whose hash the index holds: the check of the UID, the rename and the index rows are one
    // index transaction (also against another connection to the index). Hashing and flushing of concurrent
    // stores overlap.
    StoreResult store(const std::string& temp_path, const InstanceMeta& meta, const Provenance& provenance = {});

    // Brings the store back to a consistent state after a crash; call once at start-up before serving.
    // Deletes leftover temp files, indexes files that were moved into place but never indexed (reading
    // their attributes with `read_header`; they are taken as received), and reports index rows whose file
    // is missing. Throws Error(Io) when the folders cannot be read. Thread-safe.
    RecoveryReport recover(const HeaderReader& read_header);

    // Withdraws stored instances (the derived series a rerun replaced): their files are deleted and their
    // folders flushed first, then their index rows, and the rows of series left without instances, in one
    // transaction. In that order a crash in between leaves rows whose file is missing (recover() reports
    // them; the caller redoes the removal), never a file that recovery would index again as received.
    // Unknown UIDs are ignored. Rows of other tables referring to the instances (the outbox) must be gone
    // before. Returns how many instances were removed. Throws Error(Io). Thread-safe.
    std::size_t remove(const std::vector<std::string>& sop_instance_uids);

    // Bytes used (from the index) and free (from the file system). Thread-safe.
    StorageUsage usage();

    const std::string& root() const noexcept { return root_; }

private:
    // Each in a transaction of its own (recovery indexes files found in place).
    void insert_instance(const std::string& relative_path, const InstanceMeta& meta, const Provenance& provenance,
                         const FileDigest& digest);
    void insert_conflict(const std::string& relative_path, const InstanceMeta& meta, const FileDigest& digest);
    // The same rows, in the caller's open transaction.
    void insert_instance_rows(const std::string& relative_path, const InstanceMeta& meta, const Provenance& provenance,
                              const FileDigest& digest);
    void insert_conflict_rows(const std::string& relative_path, const InstanceMeta& meta, const FileDigest& digest);

    std::string root_;
    std::uint64_t min_free_bytes_;
    std::mutex mutex_;  // guards db_ and the check-rename-insert sequence
    Database db_;
};

}  // namespace scalestain
