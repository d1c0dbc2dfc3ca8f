// C-FIND (Study Root, Patient Root): each match of the FindHandler as a pending response, C-CANCEL between matches.
#include <memory>

#include "dicom/net/detail/association_scp.hpp"
#include "dicom/net/detail/dimse_refusal.hpp"
#include "dicom/net/detail/query_dataset.hpp"

namespace scalestain {

OFCondition AssociationScp::handle_find(T_DIMSE_C_FindRQ& request, T_ASC_PresentationContextID context_id,
                                        QueryModel model) {
    DcmDataset* received = nullptr;
    const OFCondition cond = receiveFINDRequest(request, context_id, received);
    if (cond.bad()) return cond;
    const std::unique_ptr<DcmDataset> identifier(received);
    const OFString sop_class = request.AffectedSOPClassUID;

    bool cancelled = false;
    OFCondition send_failure = EC_Normal;
    const std::optional<Refusal> refusal = refusal_of(
        [&] {
            Query query = query_from_identifier(*identifier);
            query.model = model;
            query.calling_ae = info_.calling_ae;
            query.peer_address = info_.peer_address;
            query.association_id = info_.id;
            services_.find->on_find(query, [&](const QueryMatch& match) {
                if (cancelled || send_failure.bad()) return false;
                if (checkForCANCEL(context_id, request.MessageID).good()) {
                    cancelled = true;
                    return false;
                }
                DcmDataset response;
                write_match_identifier(match, query.level, response);
                send_failure = sendFINDResponse(context_id, request.MessageID, sop_class, &response, dimse::kPending);
                return send_failure.good();
            });
        },
        query_failure_status);
    if (send_failure.bad()) return send_failure;
    if (!refusal) {
        return sendFINDResponse(context_id, request.MessageID, sop_class, nullptr,
                                cancelled ? dimse::kCancel : dimse::kSuccess);
    }
    DcmDataset detail = error_comment(refusal->why);
    return sendFINDResponse(context_id, request.MessageID, sop_class, nullptr, refusal->status, &detail);
}

}  // namespace scalestain
