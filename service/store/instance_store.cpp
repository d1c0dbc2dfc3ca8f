#include "service/store/instance_store.hpp"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <optional>
#include <utility>

#include "pipeline/base/error.hpp"
#include "service/common/index_db.hpp"
#include "service/store/data_set_bytes.hpp"
#include "service/store/storage_layout.hpp"

namespace scalestain {
namespace {

namespace fs = std::filesystem;

std::int64_t now_ms() {
    return std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch())
        .count();
}

std::string prepare_root(const std::string& root) {
    if (root.empty()) throw Error(ErrorCode::InvalidArgument, "storage path is empty");
    for (const char* folder : {kInstancesFolder, kConflictsFolder, kTempFolder}) {
        create_folders_durably((fs::path(root) / folder).string());
    }
    return root;
}

// Deletes the temp file when the store gives up on it; released once the file has been renamed into place.
class TempFileGuard {
public:
    explicit TempFileGuard(const std::string& path) : path_(path) {}
    ~TempFileGuard() {
        if (!released_) ::unlink(path_.c_str());
    }
    TempFileGuard(const TempFileGuard&) = delete;
    TempFileGuard& operator=(const TempFileGuard&) = delete;
    void release() noexcept { released_ = true; }

private:
    std::string path_;
    bool released_ = false;
};

// Moves the temp file to `absolute` durably as the last step of the open index transaction `tx`, whose
// rows name the file: committed only once the file is in place, and if the commit fails the file is
// removed again, so a failed store leaves nothing that recovery would later mistake for an acknowledged
// instance. A crash between the rename and the commit leaves the file without its row, which recovery
// indexes as received, as the sender was never told.
void place_and_commit(const std::string& temp_path, const std::string& absolute, TempFileGuard& guard,
                      Transaction& tx) {
    create_folders_durably(fs::path(absolute).parent_path().string());
    rename_durably(temp_path, absolute);
    guard.release();
    try {
        tx.commit();
    } catch (...) {
        ::unlink(absolute.c_str());
        throw;
    }
}

}  // namespace

const char* to_string(Origin origin) noexcept { return origin == Origin::Derived ? "derived" : "received"; }

const char* to_string(StoreOutcome outcome) noexcept {
    switch (outcome) {
        case StoreOutcome::Stored:
            return "stored";
        case StoreOutcome::Duplicate:
            return "duplicate";
        case StoreOutcome::Conflict:
            return "conflict";
    }
    return "stored";
}

InstanceStore::InstanceStore(const IndexLocation& index, std::uint64_t min_free_bytes)
    : root_(prepare_root(index.storage_root)), min_free_bytes_(min_free_bytes), db_(connect_index(index)) {}

std::string InstanceStore::new_temp_path() {
    static std::atomic<std::uint64_t> counter{0};
    return (fs::path(root_) / kTempFolder /
            ("incoming-" + std::to_string(::getpid()) + "-" + std::to_string(now_ms()) + "-" +
             std::to_string(counter.fetch_add(1)) + ".part"))
        .string();
}

StoreResult InstanceStore::store(const std::string& temp_path, const InstanceMeta& meta, const Provenance& provenance) {
    TempFileGuard guard(temp_path);
    check_uids(meta);
    const std::uint64_t available = free_bytes(root_);
    if (available < min_free_bytes_) {
        throw Error(ErrorCode::ResourceExhausted, "storage " + root_ + " has " + std::to_string(available) +
                                                      " bytes free, below the minimum of " +
                                                      std::to_string(min_free_bytes_));
    }
    const FileDigest digest = digest_file(temp_path);
    flush_path(temp_path);

    std::lock_guard lock(mutex_);
    // The index's write lock from the check of the UID to the commit of its row, the rename into place in
    // between: whichever store takes it first wins the UID, also against another connection to the index,
    // and no file replaces one whose row names other bytes.
    Transaction tx(db_);
    std::optional<std::pair<std::string, std::string>> known;  // sha256, relative path of the stored copy
    {
        Statement existing = db_.prepare("SELECT sha256, path FROM instances WHERE sop_instance_uid = ?");
        existing.bind(1, meta.sop_instance_uid);
        if (existing.step()) known.emplace(existing.column_text(0), existing.column_text(1));
    }
    const std::string stored_absolute = known ? (fs::path(root_) / known->second).string() : std::string();
    // The same data set under another File Meta Information header (the instance sent once by C-STORE and
    // once by STOW-RS) is the same instance. Compared only when the hashes differ: a conflict or such a
    // re-send, both rare; a different length or an early differing byte ends the comparison at once.
    std::error_code ec;
    if (known && (known->first == digest.sha256 ||
                  (fs::is_regular_file(stored_absolute, ec) && same_data_set(temp_path, stored_absolute)))) {
        const std::string& absolute = stored_absolute;
        // An identical re-send heals an authoritative copy lost to outside damage.
        if (!fs::is_regular_file(absolute, ec)) {
            create_folders_durably(fs::path(absolute).parent_path().string());
            rename_durably(temp_path, absolute);
            guard.release();
        }
        return {StoreOutcome::Duplicate, absolute, digest.sha256, digest.size};
    }
    if (known) {
        const std::string relative = conflict_relative_path(meta.sop_instance_uid, digest.sha256);
        const std::string absolute = (fs::path(root_) / relative).string();
        Statement kept = db_.prepare("SELECT 1 FROM conflicts WHERE path = ?");
        kept.bind(1, relative);
        // The same conflicting object sent again is kept once; the guard deletes the repeat.
        if (!kept.step()) {
            insert_conflict_rows(relative, meta, digest);
            place_and_commit(temp_path, absolute, guard, tx);
        }
        return {StoreOutcome::Conflict, absolute, digest.sha256, digest.size};
    }
    const std::string relative = instance_relative_path(meta);
    const std::string absolute = (fs::path(root_) / relative).string();
    insert_instance_rows(relative, meta, provenance, digest);
    place_and_commit(temp_path, absolute, guard, tx);
    return {StoreOutcome::Stored, absolute, digest.sha256, digest.size};
}

std::size_t InstanceStore::remove(const std::vector<std::string>& sop_instance_uids) {
    std::lock_guard lock(mutex_);
    std::vector<std::pair<std::string, std::string>> found;  // sop, relative path
    for (const std::string& sop : sop_instance_uids) {
        Statement row = db_.prepare("SELECT path FROM instances WHERE sop_instance_uid = ?");
        row.bind(1, sop);
        if (row.step()) found.push_back({sop, row.column_text(0)});
    }
    std::vector<std::string> folders;
    for (const auto& [sop, relative] : found) {
        const fs::path absolute = fs::path(root_) / relative;
        std::error_code ec;
        fs::remove(absolute, ec);
        if (ec) throw Error(ErrorCode::Io, "cannot remove " + absolute.string() + ": " + ec.message());
        folders.push_back(absolute.parent_path().string());
    }
    std::sort(folders.begin(), folders.end());
    folders.erase(std::unique(folders.begin(), folders.end()), folders.end());
    for (const std::string& folder : folders) flush_path(folder);
    Transaction tx(db_);
    for (const auto& [sop, relative] : found) {
        db_.prepare("DELETE FROM instances WHERE sop_instance_uid = ?").bind(1, sop).run();
    }
    db_.exec(
        "DELETE FROM series WHERE NOT EXISTS (SELECT 1 FROM instances i WHERE i.series_instance_uid ="
        " series.series_instance_uid)");
    tx.commit();
    return found.size();
}

void InstanceStore::insert_instance(const std::string& relative_path, const InstanceMeta& meta,
                                    const Provenance& provenance, const FileDigest& digest) {
    Transaction tx(db_);
    insert_instance_rows(relative_path, meta, provenance, digest);
    tx.commit();
}

void InstanceStore::insert_instance_rows(const std::string& relative_path, const InstanceMeta& meta,
                                         const Provenance& provenance, const FileDigest& digest) {
    db_.prepare(
           "INSERT INTO studies (study_instance_uid, patient_id, patient_name, study_date, study_time,"
           " study_description, accession_number) VALUES (?, ?, ?, ?, ?, ?, ?) ON CONFLICT DO NOTHING")
        .bind(1, meta.study_instance_uid)
        .bind(2, meta.patient_id)
        .bind(3, meta.patient_name)
        .bind(4, meta.study_date)
        .bind(5, meta.study_time)
        .bind(6, meta.study_description)
        .bind(7, meta.accession_number)
        .run();
    db_.prepare(
           "INSERT INTO series (series_instance_uid, study_instance_uid, modality, series_description,"
           " series_number, origin, derived_from_series) VALUES (?, ?, ?, ?, ?, ?, ?) ON CONFLICT DO NOTHING")
        .bind(1, meta.series_instance_uid)
        .bind(2, meta.study_instance_uid)
        .bind(3, meta.modality)
        .bind(4, meta.series_description)
        .bind(5, meta.series_number)
        .bind(6, to_string(provenance.origin))
        .bind(7, provenance.derived_from_series)
        .run();
    db_.prepare(
           "INSERT INTO instances (sop_instance_uid, sop_class_uid, series_instance_uid, instance_number,"
           " transfer_syntax_uid, path, size_bytes, sha256, received_at, calling_ae, origin, derived_from_series)"
           " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)")
        .bind(1, meta.sop_instance_uid)
        .bind(2, meta.sop_class_uid)
        .bind(3, meta.series_instance_uid)
        .bind(4, meta.instance_number)
        .bind(5, meta.transfer_syntax_uid)
        .bind(6, relative_path)
        .bind(7, std::int64_t(digest.size))
        .bind(8, digest.sha256)
        .bind(9, now_ms())
        .bind(10, meta.calling_ae)
        .bind(11, to_string(provenance.origin))
        .bind(12, provenance.derived_from_series)
        .run();
}

void InstanceStore::insert_conflict(const std::string& relative_path, const InstanceMeta& meta,
                                    const FileDigest& digest) {
    Transaction tx(db_);
    insert_conflict_rows(relative_path, meta, digest);
    tx.commit();
}

void InstanceStore::insert_conflict_rows(const std::string& relative_path, const InstanceMeta& meta,
                                         const FileDigest& digest) {
    db_.prepare(
           "INSERT INTO conflicts (sop_instance_uid, series_instance_uid, study_instance_uid, path, size_bytes,"
           " sha256, received_at, calling_ae) VALUES (?, ?, ?, ?, ?, ?, ?, ?)")
        .bind(1, meta.sop_instance_uid)
        .bind(2, meta.series_instance_uid)
        .bind(3, meta.study_instance_uid)
        .bind(4, relative_path)
        .bind(5, std::int64_t(digest.size))
        .bind(6, digest.sha256)
        .bind(7, now_ms())
        .bind(8, meta.calling_ae)
        .run();
}

StorageUsage InstanceStore::usage() {
    std::lock_guard lock(mutex_);
    Statement used = db_.prepare(
        "SELECT (SELECT coalesce(sum(size_bytes), 0) FROM instances) +"
        " (SELECT coalesce(sum(size_bytes), 0) FROM conflicts)");
    used.step();
    return {std::uint64_t(used.column_int64(0)), free_bytes(root_)};
}

}  // namespace scalestain
