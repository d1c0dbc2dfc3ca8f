// The daemon's C-STORE service (dicom_server.hpp's StoreHandler): each received instance goes to the
// InstanceIntake; refusals and broken streams become log lines and metrics.
#pragma once

#include <string>

#include "dicom/net/dicom_server.hpp"
#include "service/jobs/instance_intake.hpp"

namespace scalestain {

struct DaemonMetrics;

// The label value of scalestain_instances_refused_total{reason} for a C-STORE failure status:
// "out_of_resources", "cannot_understand", "sop_class_not_supported", "data_set_mismatch",
// "duplicate_sop_instance" or "processing_failure". Pure.
std::string refusal_reason(std::uint16_t status) noexcept;

class IntakeStoreHandler final : public StoreHandler {
public:
    // Keeps references; `intake` and `metrics` must outlive this.
    IntakeStoreHandler(InstanceIntake& intake, DaemonMetrics& metrics);

    // Every method is thread-safe (called from one thread per association).

    // InstanceIntake::receive with the instance's SOP class required; its Error reaches the server,
    // whose dimse_status table answers it (ResourceExhausted: 0xA700; InstanceConflict, other content
    // under a stored SOP Instance UID: 0x0111, audited with outcome "conflict").
    StoreReply on_store(const IncomingInstance& instance) override;
    // Logs event=instance_refused (warn) with the SOP Instance UID, status and why, and counts it.
    void on_store_refused(const IncomingInstance& instance, std::uint16_t status, const std::string& why) override;
    // Counted as refused with reason stream_broken, logged as event=instance_aborted (no status was sent).
    void on_store_aborted(const IncomingInstance& instance, const std::string& why) override;

private:
    InstanceIntake& intake_;
    DaemonMetrics& metrics_;
};

}  // namespace scalestain
