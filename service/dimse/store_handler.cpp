#include "service/dimse/store_handler.hpp"

#include <cstdio>

#include "dicom/net/dimse_status.hpp"
#include "service/common/audit.hpp"
#include "service/common/log.hpp"
#include "service/common/metrics.hpp"

namespace scalestain {
namespace {

std::string hex_status(std::uint16_t status) {
    char buf[8];
    std::snprintf(buf, sizeof buf, "0x%04X", unsigned(status));
    return buf;
}

}  // namespace

std::string refusal_reason(std::uint16_t status) noexcept {
    switch (status) {
        case dimse::kOutOfResources:
            return "out_of_resources";
        case dimse::kCannotUnderstand:
            return "cannot_understand";
        case dimse::kSopClassNotSupported:
            return "sop_class_not_supported";
        case dimse::kDataSetMismatch:
            return "data_set_mismatch";
        case dimse::kDuplicateSopInstance:
            return "duplicate_sop_instance";
        default:
            return "processing_failure";
    }
}

IntakeStoreHandler::IntakeStoreHandler(InstanceIntake& intake, DaemonMetrics& metrics)
    : intake_(intake), metrics_(metrics) {}

StoreReply IntakeStoreHandler::on_store(const IncomingInstance& instance) {
    IntakeResult r;
    try {
        r = intake_.receive(instance.temp_path,
                            IntakeSource{instance.calling_ae, instance.peer_address, instance.association_id},
                            instance.sop_class_uid);
    } catch (const InstanceConflict& conflict) {
        // Patient data was received and kept (in conflicts/), though refused: audited like a store.
        audit({instance.calling_ae, "C-STORE", conflict.study_instance_uid(), conflict.series_instance_uid(),
               instance.peer_address, "conflict", instance.sop_instance_uid});
        throw;  // the server answers its code: 0x0111 (dimse_status.cpp)
    }
    // Who sent which instance of which study and series, from where: the UIDs as the intake read them.
    audit({instance.calling_ae, "C-STORE", r.study_instance_uid, r.series_instance_uid, instance.peer_address,
           r.outcome, instance.sop_instance_uid});
    return r.already_stored ? StoreReply::AlreadyStored : StoreReply::Stored;
}

void IntakeStoreHandler::on_store_refused(const IncomingInstance& instance, std::uint16_t status,
                                          const std::string& why) {
    const std::string reason = refusal_reason(status);
    metrics_.instances_refused.with({reason}).inc();
    log_warn("instance_refused", {{"sop", instance.sop_instance_uid},
                                  {"sop_class", instance.sop_class_uid},
                                  {"calling_ae", instance.calling_ae},
                                  {"association", instance.association_id},
                                  {"status", hex_status(status)},
                                  {"reason", reason},
                                  {"message", why}});
}

void IntakeStoreHandler::on_store_aborted(const IncomingInstance& instance, const std::string& why) {
    metrics_.instances_refused.with({"stream_broken"}).inc();
    log_warn("instance_aborted", {{"sop", instance.sop_instance_uid},
                                  {"sop_class", instance.sop_class_uid},
                                  {"calling_ae", instance.calling_ae},
                                  {"association", instance.association_id},
                                  {"message", why}});
}

}  // namespace scalestain
