#include "service/jobs/instance_intake.hpp"

#include <filesystem>
#include <system_error>

#include "dicom/read/instance_validator.hpp"
#include "service/store/instance_store.hpp"
#include "service/jobs/job_queue.hpp"
#include "service/common/log.hpp"
#include "service/common/metrics.hpp"

namespace scalestain {

InstanceMeta instance_meta(const InstanceHeader& h, const std::string& calling_ae) {
    InstanceMeta m;
    m.sop_class_uid = h.sop_class_uid;
    m.sop_instance_uid = h.sop_instance_uid;
    m.series_instance_uid = h.series_uid;
    m.study_instance_uid = h.study_uid;
    m.patient_id = h.patient_id;
    m.patient_name = h.patient_name;
    m.study_date = h.study_date;
    m.study_time = h.study_time;
    m.study_description = h.study_description;
    m.accession_number = h.accession_number;
    m.modality = h.modality;
    m.series_description = h.series_description;
    if (h.series_number) m.series_number = *h.series_number;
    if (h.instance_number) m.instance_number = *h.instance_number;
    m.transfer_syntax_uid = h.transfer_syntax_uid;
    m.calling_ae = calling_ae;
    return m;
}

InstanceMeta read_instance_meta(const std::string& path) { return instance_meta(read_instance_header(path), {}); }

InstanceConflict::InstanceConflict(const InstanceMeta& meta)
    // The reason first: a C-STORE's Error Comment keeps 64 characters.
    : Error(ErrorCode::Conflict, "other content is already stored under SOP Instance UID " + meta.sop_instance_uid),
      study_(meta.study_instance_uid),
      series_(meta.series_instance_uid) {}

InstanceIntake::InstanceIntake(InstanceStore& store, JobQueue& queue, DaemonMetrics& metrics)
    : store_(store), queue_(queue), metrics_(metrics) {}

IntakeResult InstanceIntake::receive(const std::string& temp_path, const IntakeSource& source,
                                     const std::string& required_sop_class) {
    InstanceMeta meta;
    try {
        meta = instance_meta(read_instance_header(temp_path, required_sop_class), source.calling_ae);
        // Before the store: a refused instance leaves nothing behind, and no job sees it.
        if (auto problem = validate_instance_file(temp_path)) throw InvalidInstance(std::move(*problem));
    } catch (...) {
        // The store takes over files only once it has their attributes; an unreadable one is ours to drop.
        std::error_code ec;
        std::filesystem::remove(temp_path, ec);
        throw;
    }
    const StoreResult stored = store_.store(temp_path, meta, Provenance{Origin::Received, {}});
    if (stored.outcome == StoreOutcome::Conflict) {
        // Refused like any other instance (not counted as received); its file stays for the administrator.
        log_warn("instance_conflict", {{"sop", meta.sop_instance_uid},
                                       {"series", meta.series_instance_uid},
                                       {"calling_ae", source.calling_ae},
                                       {"association", source.association_id},
                                       {"kept_as", stored.path},
                                       {"sha256", stored.sha256},
                                       {"reason", "different object under a stored SOP Instance UID: refused"}});
        throw InstanceConflict(meta);
    }

    IntakeResult result;
    result.outcome = to_string(stored.outcome);
    result.already_stored = stored.outcome == StoreOutcome::Duplicate;
    result.path = stored.path;
    result.size_bytes = stored.size_bytes;
    result.study_instance_uid = meta.study_instance_uid;
    result.series_instance_uid = meta.series_instance_uid;
    metrics_.instances_received.inc();
    metrics_.bytes_received.inc(double(stored.size_bytes));

    const LogFields fields = {{"sop", meta.sop_instance_uid},
                              {"series", meta.series_instance_uid},
                              {"study", meta.study_instance_uid},
                              {"calling_ae", source.calling_ae},
                              {"peer", source.peer_address},  // the DIMSE peer, or the HTTP client
                              {"association", source.association_id},
                              {"bytes", stored.size_bytes},
                              {"transfer_syntax", meta.transfer_syntax_uid}};
    switch (stored.outcome) {
        case StoreOutcome::Stored:
            // Only new instances change what the series' conversion would see.
            queue_.record_activity(meta.series_instance_uid, WallClock::now());
            log_info("instance_stored", fields);
            break;
        case StoreOutcome::Duplicate:
            log_info("instance_duplicate", fields);
            // Sending a series again is how a sender asks for it again: a failed conversion gets a new job.
            if (queue_.record_resend(meta.series_instance_uid, WallClock::now()))
                log_info("series_resent", {{"series", meta.series_instance_uid},
                                           {"reason", "its newest job failed: the series is converted again"}});
            break;
        case StoreOutcome::Conflict:  // thrown above
            break;
    }
    return result;
}

}  // namespace scalestain
