// The daemon's answers to DICOM traffic (dicom_server.hpp's DicomHandlers): C-STORE goes to the
// InstanceIntake, association events and refusals become log lines and metrics, and C-FIND / C-MOVE /
// C-GET are delegated to an optional query handler (the Q/R side), absent meaning "not offered".
#pragma once

#include <string>

#include "dicom/net/dicom_server.hpp"
#include "service/jobs/instance_intake.hpp"

namespace scalestain {

struct DaemonMetrics;

// The label value of scalestain_instances_refused_total{reason} for a C-STORE failure status:
// "out_of_resources", "cannot_understand", "sop_class_not_supported", "data_set_mismatch" or
// "processing_failure". Pure.
std::string refusal_reason(std::uint16_t status) noexcept;

class StoreHandler final : public DicomHandlers {
public:
    // Keeps references; `intake`, `metrics` and `queries` (may be null) must outlive this.
    StoreHandler(InstanceIntake& intake, DaemonMetrics& metrics, DicomHandlers* queries = nullptr);

    // Every method is thread-safe (called from one thread per association).

    // InstanceIntake::receive with the instance's SOP class required; its Error reaches the server,
    // whose dimse_status table answers it (ResourceExhausted: 0xA700).
    StoreReply on_store(const IncomingInstance& instance) override;
    // Log event=association_started / association_ended / association_rejected and keep
    // scalestain_associations_active up to date.
    void on_association_started(const AssociationInfo& info) override;
    void on_association_ended(const AssociationInfo& info, const std::string& how) override;
    void on_association_rejected(const AssociationInfo& info, const std::string& reason) override;
    // Logs event=instance_refused (warn) with the SOP Instance UID, status and why, and counts it.
    void on_store_refused(const IncomingInstance& instance, std::uint16_t status, const std::string& why) override;
    // Counted as refused with reason stream_broken, logged as event=instance_aborted (no status was sent).
    void on_store_aborted(const IncomingInstance& instance, const std::string& why) override;

    // Forwarded to the query handler; without one, FIND and retrieve are not negotiated.
    bool supports_find() const override;
    void on_find(const Query& query, const MatchSink& sink) override;
    bool supports_retrieve() const override;
    std::vector<std::string> on_retrieve(const Query& query) override;
    std::optional<MoveDestination> resolve_move_destination(const std::string& ae_title) override;

private:
    InstanceIntake& intake_;
    DaemonMetrics& metrics_;
    DicomHandlers* queries_;
};

}  // namespace scalestain
