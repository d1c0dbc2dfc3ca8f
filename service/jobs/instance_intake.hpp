// The store side of receiving one DICOM instance, independent of how it arrived: read its header, file
// it in the InstanceStore, count it, log it, and note the series' activity so that the scheduler
// converts the series once it is stable. The DICOM front end (store_handler.hpp) calls this per C-STORE.
#pragma once

#include <cstdint>
#include <string>

#include "dicom/core/instance_header.hpp"
#include "pipeline/base/error.hpp"
#include "service/store/instance_records.hpp"

namespace scalestain {

class InstanceStore;
class JobQueue;
struct DaemonMetrics;

// The index's attributes of an instance from its header, with the calling AE that sent it. Pure.
InstanceMeta instance_meta(const InstanceHeader& header, const std::string& calling_ae);

// Reads the index attributes of a stored file (InstanceStore::recover's HeaderReader). Throws what
// read_instance_header throws. Thread-safe.
InstanceMeta read_instance_meta(const std::string& path);

struct IntakeResult {
    const char* outcome = "stored";  // "stored" or "duplicate" (to_string of the store's outcome)
    bool already_stored = false;     // duplicate: the same data set was stored before
    std::string path;                // the authoritative copy
    std::uint64_t size_bytes = 0;
    std::string study_instance_uid, series_instance_uid;  // as read from the instance, for the audit line
};

// What receive() throws for an instance whose SOP Instance UID is stored with other content:
// ErrorCode::Conflict, which every front end answers as a refusal (C-STORE status 0x0111, the same STOW-RS
// Failure Reason; dicom/net/dimse_status.hpp). The object itself is kept in conflicts/ for the administrator.
class InstanceConflict : public Error {
public:
    explicit InstanceConflict(const InstanceMeta& meta);
    // As read from the instance, for the audit line.
    const std::string& study_instance_uid() const noexcept { return study_; }
    const std::string& series_instance_uid() const noexcept { return series_; }

private:
    std::string study_, series_;
};

// Where the instance came from, for logs and the index.
struct IntakeSource {
    std::string calling_ae;
    std::string peer_address;
    std::uint64_t association_id = 0;
};

class InstanceIntake {
public:
    // Keeps references; all three must outlive this.
    InstanceIntake(InstanceStore& store, JobQueue& queue, DaemonMetrics& metrics);

    // Takes over the complete file at `temp_path` (in the store's tmp folder): on return or throw it no
    // longer exists there. Only `required_sop_class` is accepted when it is not empty. Returns once the
    // instance is durable (see InstanceStore::store). A new instance counts in instances_received and
    // bytes_received, logs event=instance_stored and marks its series active; a duplicate counts as
    // received and logs event=instance_duplicate (and, when the series' newest job failed, makes the
    // series due again: JobQueue::record_resend); a conflict (another data set under a stored SOP Instance
    // UID) is kept apart in conflicts/, logs event=instance_conflict at warn level with the kept file and
    // the reason, and is refused: InstanceConflict. Otherwise throws
    // Error(CorruptData) for a file that is not DICOM or lacks its UIDs, Error(Unsupported) for another
    // SOP class, InvalidInstance for one that fails validate_instance_file (dicom/read/instance_validator.hpp),
    // Error(InvalidArgument) for malformed UIDs, Error(ResourceExhausted) when storage is full, Error(Io) otherwise.
    // Refusals are not logged here (the caller knows the status it answers). Thread-safe.
    IntakeResult receive(const std::string& temp_path, const IntakeSource& source,
                         const std::string& required_sop_class = {});

private:
    InstanceStore& store_;
    JobQueue& queue_;
    DaemonMetrics& metrics_;
};

}  // namespace scalestain
