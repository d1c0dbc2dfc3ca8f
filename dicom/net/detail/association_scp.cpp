#include "dicom/net/detail/association_scp.hpp"

#include <sys/socket.h>

#include <algorithm>

#include <dcmtk/dcmnet/dcmtrans.h>
#include <dcmtk/dcmnet/dulstruc.h>

#include "dicom/net/detail/dimse_refusal.hpp"

namespace scalestain {

DcmDataset error_comment(const std::string& why) {
    // (0000,0902) Error Comment is LO: at most 64 characters.
    constexpr std::size_t kErrorCommentLength = 64;
    DcmDataset detail;
    detail.putAndInsertString(DCM_ErrorComment, why.substr(0, kErrorCommentLength).c_str());
    return detail;
}

AssociationScp::AssociationScp(const DicomServerConfig& config, const DicomServices& services, AssociationInfo info,
                               std::atomic<std::uint64_t>& file_counter)
    : config_(config), services_(services), info_(std::move(info)), file_counter_(file_counter) {}

void AssociationScp::serve(T_ASC_Association* assoc) {
    assoc_ = assoc;
    const OFCondition cond = run(assoc);
    assoc_ = nullptr;
    AssociationObserver* observer = services_.observer;
    if (!observer) return;
    if (!acknowledged_) {
        observer->on_association_rejected(
            info_, cond.good() ? "no acceptable presentation context" : std::string(cond.text()));
        return;
    }
    observer->on_association_ended(info_, end_.empty() ? std::string("ended") : end_);
}

void AssociationScp::notifyAssociationAcknowledge() {
    acknowledged_ = true;
    if (services_.observer) services_.observer->on_association_started(info_);
}

void AssociationScp::notifyReleaseRequest() { end_ = "released"; }

void AssociationScp::notifyAbortRequest() { end_ = "aborted"; }

namespace {

// DCMTK keeps the socket of a connection protected; a member pointer taken through a derived class is
// the standard way to read it without changing DCMTK.
struct ConnectionSocket : DcmTransportConnection {
    static DcmNativeSocketType of(DcmTransportConnection& connection) {
        return (connection.*(&ConnectionSocket::getSocket))();
    }
};

}  // namespace

void AssociationScp::notifyDIMSEError(const OFCondition& cond) {
    end_ = cond.text();
    // DcmSCP aborts the association next, and DCMTK's abort then waits for the peer to close, several
    // seconds more for a peer that stalled or broke the stream. The A-ABORT is still sent; nothing the
    // peer could send now matters, so its side is shut at once and the association ends without waiting.
    auto* key = assoc_ ? reinterpret_cast<PRIVATE_ASSOCIATIONKEY*>(assoc_->DULassociation) : nullptr;
    if (key != nullptr && key->connection != nullptr) ::shutdown(ConnectionSocket::of(*key->connection), SHUT_RD);
}

OFCondition AssociationScp::negotiateAssociation() {
    const OFCondition negotiated = DcmThreadSCP::negotiateAssociation();
    if (negotiated.bad()) return negotiated;
    T_ASC_Parameters* params = assoc_->params;
    const std::vector<std::string>& classes = config_.storage_sop_classes;
    const std::vector<std::string>& ours = config_.storage_transfer_syntaxes;
    for (int i = 0; i < ASC_countPresentationContexts(params); ++i) {
        T_ASC_PresentationContext proposed;
        if (ASC_getPresentationContext(params, i, &proposed).bad()) continue;
        if (proposed.proposedRole != ASC_SC_ROLE_SCP && proposed.proposedRole != ASC_SC_ROLE_SCUSCP) continue;
        if (std::find(classes.begin(), classes.end(), proposed.abstractSyntax) == classes.end()) continue;
        T_ASC_PresentationContext accepted;
        if (ASC_findAcceptedPresentationContext(params, proposed.presentationContextID, &accepted).bad()) continue;
        for (int k = 0; k < proposed.transferSyntaxCount; ++k) {
            const std::string wanted = proposed.proposedTransferSyntaxes[k];
            if (std::find(ours.begin(), ours.end(), wanted) == ours.end()) continue;
            if (wanted != accepted.acceptedTransferSyntax) {
                // Re-accepting replaces the syntax and keeps the role DCMTK negotiated.
                const OFCondition changed = ASC_acceptPresentationContext(
                    params, proposed.presentationContextID, wanted.c_str(), accepted.acceptedRole, OFTrue);
                if (changed.bad()) return changed;
            }
            break;
        }
    }
    return EC_Normal;
}

std::optional<QueryModel> query_model_of(const OFString& sop_class, const char* study_root, const char* patient_root) {
    if (sop_class == study_root) return QueryModel::StudyRoot;
    if (sop_class == patient_root) return QueryModel::PatientRoot;
    return std::nullopt;
}

OFCondition AssociationScp::handleIncomingCommand(T_DIMSE_Message* message, const DcmPresentationContextInfo& context) {
    switch (message->CommandField) {
        case DIMSE_C_STORE_RQ:
            return handle_store(message->msg.CStoreRQ, context);
        case DIMSE_C_FIND_RQ:
            if (const auto model =
                    query_model_of(context.abstractSyntax, kStudyRootFindSopClass, kPatientRootFindSopClass);
                model && services_.find)
                return handle_find(message->msg.CFindRQ, context.presentationContextID, *model);
            break;
        case DIMSE_C_MOVE_RQ:
            if (const auto model =
                    query_model_of(context.abstractSyntax, kStudyRootMoveSopClass, kPatientRootMoveSopClass);
                model && services_.retrieve)
                return handle_move(message->msg.CMoveRQ, context.presentationContextID, *model);
            break;
        case DIMSE_C_GET_RQ:
            if (const auto model =
                    query_model_of(context.abstractSyntax, kStudyRootGetSopClass, kPatientRootGetSopClass);
                model && services_.retrieve)
                return handle_get(message->msg.CGetRQ, context.presentationContextID, *model);
            break;
        default:
            break;
    }
    // C-ECHO, and anything not offered.
    return DcmThreadSCP::handleIncomingCommand(message, context);
}

}  // namespace scalestain
