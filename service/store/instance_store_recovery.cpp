// Start-up recovery of the store. A crash can leave three kinds of debris, each from a known step of
// store(): a temp file not yet renamed (never acknowledged: deleted), a renamed file whose index row was
// not committed (not acknowledged either, but complete and flushed: indexed, as if the store had finished)
// and, only through outside damage, an index row whose file is gone (reported, never silently dropped).
// Temp files carry their writer's PID in their name (store_lock.hpp): one whose writer still runs is left
// alone, so that even a second process on the store (which the store lock keeps from starting) could not
// delete a file being received. This process writes none before recovery, so its own PID there is a
// previous process's that had the same PID (a container restarted).
#include <unistd.h>

#include <filesystem>
#include <optional>
#include <set>
#include <system_error>

#include "pipeline/base/error.hpp"
#include "service/common/log.hpp"
#include "service/store/instance_store.hpp"
#include "service/store/storage_layout.hpp"
#include "service/store/store_lock.hpp"

namespace scalestain {
namespace {

namespace fs = std::filesystem;

std::set<std::string> indexed_paths(Database& db, const char* sql) {
    std::set<std::string> paths;
    Statement rows = db.prepare(sql);
    while (rows.step()) paths.insert(rows.column_text(0));
    return paths;
}

// Regular files under root/folder, as paths relative to root.
std::vector<std::string> files_under(const fs::path& root, const char* folder) {
    std::vector<std::string> files;
    std::error_code ec;
    for (fs::recursive_directory_iterator it(root / folder, ec), end; !ec && it != end; it.increment(ec)) {
        if (it->is_regular_file()) files.push_back(fs::relative(it->path(), root).generic_string());
    }
    if (ec) throw Error(ErrorCode::Io, "cannot list " + (root / folder).string() + ": " + ec.message());
    return files;
}

// The header of a file found on disk, or nothing when it cannot be read as a stored instance.
std::optional<InstanceMeta> try_read(const HeaderReader& read_header, const std::string& path) {
    try {
        InstanceMeta meta = read_header(path);
        check_uids(meta);
        return meta;
    } catch (const std::exception&) {
        return std::nullopt;
    }
}

// Whether the temp file at `relative` (tmp/NAME or tmp/FOLDER/...) belongs to another process that still runs.
bool owned_by_live_process(const fs::path& relative) {
    auto part = relative.begin();
    if (part == relative.end() || ++part == relative.end()) return false;
    const long owner = owner_pid_of_temp_name(part->string());
    return owner != 0 && owner != long(::getpid()) && process_alive(owner);
}

bool is_indexed(Database& db, const std::string& sop_instance_uid) {
    Statement known = db.prepare("SELECT 1 FROM instances WHERE sop_instance_uid = ?");
    known.bind(1, sop_instance_uid);
    return known.step();
}

}  // namespace

RecoveryReport InstanceStore::recover(const HeaderReader& read_header) {
    std::lock_guard lock(mutex_);
    RecoveryReport report;
    const fs::path root(root_);

    for (const std::string& relative : files_under(root, kTempFolder)) {
        if (owned_by_live_process(relative)) {
            log_warn("temp_file_kept", {{"path", relative}, {"reason", "its writer process still runs"}});
            continue;
        }
        std::error_code ec;
        if (fs::remove(root / relative, ec)) ++report.temp_files_removed;
    }

    const std::set<std::string> instances = indexed_paths(db_, "SELECT path FROM instances");
    for (const std::string& relative : files_under(root, kInstancesFolder)) {
        if (instances.count(relative)) continue;
        const std::string absolute = (root / relative).string();
        const std::optional<InstanceMeta> meta = try_read(read_header, absolute);
        // A file whose name does not match its header, or whose SOP Instance is indexed elsewhere, would
        // give one SOP Instance two copies: it is left for an operator.
        if (!meta || instance_relative_path(*meta) != relative || is_indexed(db_, meta->sop_instance_uid)) {
            report.unindexable.push_back(relative);
            continue;
        }
        insert_instance(relative, *meta, Provenance{}, digest_file(absolute));
        report.reindexed.push_back(relative);
    }

    const std::set<std::string> conflicts = indexed_paths(db_, "SELECT path FROM conflicts");
    for (const std::string& relative : files_under(root, kConflictsFolder)) {
        if (conflicts.count(relative)) continue;
        const std::string absolute = (root / relative).string();
        const std::optional<InstanceMeta> meta = try_read(read_header, absolute);
        if (!meta) {
            report.unindexable.push_back(relative);
            continue;
        }
        const FileDigest digest = digest_file(absolute);
        if (conflict_relative_path(meta->sop_instance_uid, digest.sha256) != relative) {
            report.unindexable.push_back(relative);
            continue;
        }
        insert_conflict(relative, *meta, digest);
        report.reindexed.push_back(relative);
    }

    Statement rows = db_.prepare("SELECT sop_instance_uid, path FROM instances ORDER BY sop_instance_uid");
    while (rows.step()) {
        std::error_code ec;
        if (!fs::is_regular_file(root / rows.column_text(1), ec)) report.missing.push_back(rows.column_text(0));
    }
    return report;
}

}  // namespace scalestain
