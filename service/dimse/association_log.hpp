// The daemon's view of DICOM associations (dicom_server.hpp's AssociationObserver): log lines and the
// scalestain_associations_active gauge.
#pragma once

#include <string>

#include "dicom/net/dicom_server.hpp"

namespace scalestain {

struct DaemonMetrics;

class AssociationLog final : public AssociationObserver {
public:
    // Keeps a reference to `metrics`, which must outlive this. Every method is thread-safe.
    explicit AssociationLog(DaemonMetrics& metrics) : metrics_(metrics) {}

    // Log event=association_started / association_ended / association_rejected and keep
    // scalestain_associations_active up to date.
    void on_association_started(const AssociationInfo& info) override;
    void on_association_ended(const AssociationInfo& info, const std::string& how) override;
    void on_association_rejected(const AssociationInfo& info, const std::string& reason) override;
    // Logs event=association_failed (error) with what ended the association's service.
    void on_association_failed(const AssociationInfo& info, const std::string& what) override;

private:
    DaemonMetrics& metrics_;
};

}  // namespace scalestain
