// C-MOVE and C-GET (Study Root and Patient Root): the files of the RetrieveHandler sent as C-STORE
// sub-operations, over a new association to the move destination (store_scu.hpp) or on this association
// (C-GET), as stored or transcoded (transcode.hpp), with pending responses counting them.
#include <algorithm>
#include <memory>
#include <optional>
#include <string_view>

#include <dcmtk/dcmdata/dcdeftag.h>

#include "dicom/core/instance_header.hpp"
#include "dicom/net/detail/association_scp.hpp"
#include "dicom/net/detail/dimse_refusal.hpp"
#include "dicom/net/detail/presentation_context.hpp"
#include "dicom/net/detail/query_dataset.hpp"
#include "dicom/net/detail/store_request.hpp"
#include "dicom/net/detail/transcode.hpp"
#include "dicom/net/store_scu.hpp"

namespace scalestain {
namespace {

// The status of a sub-operation whose file was not sent at all.
constexpr std::uint16_t kNotSent = dimse::kProcessingFailure;

// Counts of the C-STORE sub-operations of one C-MOVE or C-GET (PS3.4 C.4.2.3, C.4.3.3), and what failed.
struct SubOperations {
    std::size_t remaining = 0;
    RetrieveOutcome outcome;
    std::string first_comment;  // the Error Comment of the first failure

    void record(std::uint16_t status, const std::string& sop_instance_uid, const std::string& path,
                const std::string& comment, const std::string& reason) {
        if (remaining > 0) --remaining;
        if (is_dimse_success(status)) {
            ++outcome.completed;
        } else if (is_dimse_warning(status)) {
            ++outcome.warning;
        } else {
            ++outcome.failed;
            outcome.failures.push_back({sop_instance_uid, path, reason});
            if (first_comment.empty()) first_comment = comment.empty() ? reason : comment;
        }
    }

    // The final status: success when every sub-operation succeeded, 0xA702 when none did, 0xB000 for a
    // mix (PS3.4 C.4.2.1.5), Cancel when the peer cancelled.
    std::uint16_t final_status() const {
        if (outcome.cancelled) return dimse::kCancel;
        if (outcome.failed == 0 && outcome.warning == 0) return dimse::kSuccess;
        if (outcome.completed == 0 && outcome.warning == 0) return dimse::kUnableToPerformSubOperations;
        return dimse::kSubOperationsCompleteWithFailures;
    }

    // The identifier of a final response: the Failed SOP Instance UID List when some failed.
    std::unique_ptr<DcmDataset> identifier() const {
        std::string list;
        for (const RetrieveOutcome::Failure& f : outcome.failures)
            if (!f.sop_instance_uid.empty()) list += (list.empty() ? "" : "\\") + f.sop_instance_uid;
        if (list.empty()) return nullptr;
        auto out = std::make_unique<DcmDataset>();
        out->putAndInsertOFStringArray(DCM_FailedSOPInstanceUIDList, list.c_str());
        return out;
    }
};

// The response counts are US: a retrieve of more than 65535 instances reports the cap.
Uint16 count16(std::size_t n) { return Uint16(std::min<std::size_t>(n, 0xFFFF)); }

// What differs between the C-MOVE and the C-GET response.
OFCondition send_response(T_ASC_Association* assoc, T_ASC_PresentationContextID id, T_DIMSE_C_MoveRQ& request,
                          T_DIMSE_C_MoveRSP& rsp, DcmDataset* identifier, DcmDataset* detail) {
    rsp.opts = O_MOVE_NUMBEROFREMAININGSUBOPERATIONS | O_MOVE_NUMBEROFCOMPLETEDSUBOPERATIONS |
               O_MOVE_NUMBEROFFAILEDSUBOPERATIONS | O_MOVE_NUMBEROFWARNINGSUBOPERATIONS;
    return DIMSE_sendMoveResponse(assoc, id, &request, &rsp, identifier, detail);
}
OFCondition send_response(T_ASC_Association* assoc, T_ASC_PresentationContextID id, T_DIMSE_C_GetRQ& request,
                          T_DIMSE_C_GetRSP& rsp, DcmDataset* identifier, DcmDataset* detail) {
    rsp.opts = O_GET_NUMBEROFREMAININGSUBOPERATIONS | O_GET_NUMBEROFCOMPLETEDSUBOPERATIONS |
               O_GET_NUMBEROFFAILEDSUBOPERATIONS | O_GET_NUMBEROFWARNINGSUBOPERATIONS;
    return DIMSE_sendGetResponse(assoc, id, &request, &rsp, identifier, detail);
}

// A pending or final C-MOVE / C-GET response (Response: T_DIMSE_C_MoveRSP or T_DIMSE_C_GetRSP) with the
// sub-operation counts (no remaining count in a final one), the Failed SOP Instance UID List in a final
// one when `with_identifier`, and `why` as Error Comment when not empty.
template <typename Response, typename Request>
OFCondition respond(T_ASC_Association* assoc, T_ASC_PresentationContextID id, Request& request, std::uint16_t status,
                    const SubOperations& ops, bool pending, const std::string& why, bool with_identifier = true) {
    Response rsp{};
    rsp.DimseStatus = status;
    rsp.NumberOfRemainingSubOperations = pending ? count16(ops.remaining) : 0;
    rsp.NumberOfCompletedSubOperations = count16(ops.outcome.completed);
    rsp.NumberOfFailedSubOperations = count16(ops.outcome.failed);
    rsp.NumberOfWarningSubOperations = count16(ops.outcome.warning);
    const std::unique_ptr<DcmDataset> identifier = pending || !with_identifier ? nullptr : ops.identifier();
    DcmDataset detail = error_comment(why);
    return send_response(assoc, id, request, rsp, identifier.get(), why.empty() ? nullptr : &detail);
}

// The SOP Instance UID of a file that failed to go out, for the Failed SOP Instance UID List; "" when the
// file cannot even be read.
std::string instance_uid_of(const std::string& path) {
    try {
        return read_instance_header(path).sop_instance_uid;
    } catch (const Error&) {
        return {};
    }
}

// The Error Comment of a file that failed to go out: its SOP class and stored syntax, then what went wrong.
// The comment holds 64 characters: the UIDs lead so that a cut loses words, not the class.
std::string failure_comment(const InstanceHeader& header, std::string_view what) {
    return header.sop_class_uid + " " + header.transfer_syntax_uid + " " + std::string(what);
}

// A word for the Error Comment of a file the store SCU did not deliver.
std::string_view failure_word(SendFailure failure) {
    switch (failure) {
        case SendFailure::NoPresentationContext:
            return "no context";
        case SendFailure::CannotTranscode:
            return "no codec";
        case SendFailure::Refused:
            return "refused";
        case SendFailure::Unreadable:
        case SendFailure::None:
            break;
    }
    return "not sent";
}

// The files `identifier` asks for (in `query`, as the handler saw it), or why the request is refused.
std::vector<std::string> files_to_retrieve(RetrieveHandler& handler, DcmDataset& identifier, QueryModel model,
                                           const AssociationInfo& info, Query& query, std::optional<Refusal>& refusal) {
    std::vector<std::string> files;
    refusal = refusal_of(
        [&] {
            query = query_from_identifier(identifier);
            query.model = model;
            query.calling_ae = info.calling_ae;
            query.peer_address = info.peer_address;
            query.association_id = info.id;
            files = handler.on_retrieve(query);
        },
        query_failure_status);
    return files;
}

void report_finished(RetrieveHandler& handler, const Query& query, const SubOperations& ops) {
    try {
        handler.on_retrieve_finished(query, ops.outcome);
    } catch (...) {
        // A log or audit that fails must not break the association.
    }
}

// DCMTK's DcmSCU (getscu and every program built on it) never reads the data set of a C-GET response: the
// Failed SOP Instance UID List would stay unread on the association and its release fail ("DUL P-Data PDU
// arrived"). DCMTK names itself by its implementation class UID root.
bool reads_get_identifier(const T_ASC_Association& assoc) {
    const std::string_view implementation = assoc.params->theirImplementationClassUID;
    return !implementation.starts_with("1.2.276.0.7230010.3");
}

}  // namespace

OFCondition AssociationScp::handle_move(T_DIMSE_C_MoveRQ& request, T_ASC_PresentationContextID context_id,
                                        QueryModel model) {
    DcmDataset* received = nullptr;
    OFString destination_ae;
    const OFCondition cond = receiveMOVERequest(request, context_id, received, destination_ae);
    if (cond.bad()) return cond;
    const std::unique_ptr<DcmDataset> identifier(received);
    auto reply = [&](std::uint16_t status, const SubOperations& ops, bool pending, const std::string& why) {
        return respond<T_DIMSE_C_MoveRSP>(assoc_, context_id, request, status, ops, pending, why);
    };

    SubOperations ops;
    ops.outcome.move_destination = destination_ae.c_str();
    const std::optional<MoveDestination> destination =
        services_.retrieve->resolve_move_destination(destination_ae.c_str());
    if (!destination) {
        return reply(dimse::kMoveDestinationUnknown, ops, false,
                     "move destination '" + std::string(destination_ae.c_str()) + "' is unknown");
    }
    std::optional<Refusal> refusal;
    Query query;
    const std::vector<std::string> files =
        files_to_retrieve(*services_.retrieve, *identifier, model, info_, query, refusal);
    if (refusal) return reply(refusal->status, ops, false, refusal->why);
    ops.outcome.instances = files.size();
    if (files.empty()) {
        report_finished(*services_.retrieve, query, ops);
        return reply(dimse::kSuccess, ops, false, "");
    }

    ops.remaining = files.size();
    OFCondition sent = reply(dimse::kPending, ops, true, "");
    if (sent.bad()) {
        ops.outcome.broken = sent.text();
        report_finished(*services_.retrieve, query, ops);
        return sent;
    }

    StoreScuConfig scu;
    scu.calling_ae = config_.ae_title;
    scu.called_ae = destination_ae.c_str();
    scu.host = destination->host;
    scu.port = destination->port;
    scu.connect_timeout = config_.acse_timeout;
    scu.dimse_timeout = config_.dimse_timeout;
    scu.transfer_syntaxes = destination->transfer_syntaxes;
    scu.tls = destination->tls;
    scu.tls_config_key = destination->tls_config_key;
    scu.temp_directory = config_.temp_directory;
    try {
        for (const SendResult& result : send_files(scu, files)) {
            const std::uint16_t status = result.dimse_status != 0 || result.ok ? result.dimse_status : kNotSent;
            if (is_dimse_success(status) || is_dimse_warning(status)) {
                ops.record(status, "", result.path, "", "");
                continue;
            }
            std::optional<InstanceHeader> header;
            try {
                header = read_instance_header(result.path);
            } catch (const Error&) {
                // Unreadable: the reason says so, no UID to list.
            }
            ops.record(status, header ? header->sop_instance_uid : std::string(), result.path,
                       header ? failure_comment(*header, failure_word(result.failure)) : std::string(), result.message);
        }
    } catch (const Error& e) {
        // The destination could not be reached or broke off: whatever was not confirmed failed.
        ops.outcome.broken = e.what();
        for (const std::string& path : files) ops.record(kNotSent, instance_uid_of(path), path, "", e.what());
    }
    report_finished(*services_.retrieve, query, ops);
    return reply(ops.final_status(), ops, false, ops.first_comment);
}

AssociationScp::SubOperation AssociationScp::store_sub_operation(const std::string& path) {
    SubOperation out;
    InstanceHeader header;
    try {
        header = read_instance_header(path);
    } catch (const Error& e) {
        out.reason = e.what();
        return out;
    }
    out.sop_instance_uid = header.sop_instance_uid;
    const std::string& stored = header.transfer_syntax_uid;
    // As stored when the peer took its syntax, else transcoded to an uncompressed syntax it took.
    T_ASC_PresentationContextID id = accepted_context(assoc_, header.sop_class_uid, unchanged_syntaxes(stored));
    if (id == 0)
        id = accepted_context(assoc_, header.sop_class_uid, {kExplicitVrLittleEndian, kImplicitVrLittleEndian});
    if (id == 0) {
        out.comment = failure_comment(header, "no context");
        out.reason = "the peer accepted no presentation context for SOP class " + header.sop_class_uid + " in " +
                     stored + " or an uncompressed syntax it can be decoded to";
        return out;
    }
    T_ASC_PresentationContext context;
    ASC_findAcceptedPresentationContext(assoc_->params, id, &context);
    std::optional<OutgoingFile> outgoing;
    try {
        outgoing.emplace(path, stored, context.acceptedTransferSyntax, config_.temp_directory);
    } catch (const Error& e) {
        out.comment = failure_comment(header, "no codec");
        out.reason = std::string("cannot be decoded to ") + context.acceptedTransferSyntax + ": " + e.what();
        return out;
    }
    T_DIMSE_C_StoreRQ request = store_request(*assoc_, header.sop_class_uid, header.sop_instance_uid);
    T_DIMSE_C_StoreRSP response{};
    DcmDataset* raw_detail = nullptr;
    const OFCondition sent =
        DIMSE_storeUser(assoc_, id, &request, outgoing->path().c_str(), nullptr, nullptr, nullptr, DIMSE_NONBLOCKING,
                        int(config_.dimse_timeout.count()), &response, &raw_detail);
    const std::unique_ptr<DcmDataset> detail(raw_detail);
    if (sent.bad())
        throw Error(ErrorCode::Io, "C-GET sub-operation for " + header.sop_instance_uid + ": " + sent.text());
    out.status = response.DimseStatus;
    if (!is_dimse_success(response.DimseStatus)) {
        out.reason = "the peer answered " + std::string(dimse_status_meaning(response.DimseStatus));
        out.comment = failure_comment(header, "refused");
    }
    return out;
}

OFCondition AssociationScp::handle_get(T_DIMSE_C_GetRQ& request, T_ASC_PresentationContextID context_id,
                                       QueryModel model) {
    T_ASC_PresentationContextID data_context = context_id;
    DcmDataset* received = nullptr;
    const OFCondition cond = receiveDIMSEDataset(&data_context, &received);
    if (cond.bad()) return cond;
    const std::unique_ptr<DcmDataset> identifier(received);
    const bool with_identifier = reads_get_identifier(*assoc_);
    auto reply = [&](std::uint16_t status, const SubOperations& ops, bool pending, const std::string& why) {
        return respond<T_DIMSE_C_GetRSP>(assoc_, context_id, request, status, ops, pending, why, with_identifier);
    };

    SubOperations ops;
    std::optional<Refusal> refusal;
    Query query;
    const std::vector<std::string> files =
        files_to_retrieve(*services_.retrieve, *identifier, model, info_, query, refusal);
    if (refusal) return reply(refusal->status, ops, false, refusal->why);

    ops.outcome.instances = ops.remaining = files.size();
    for (const std::string& path : files) {
        if (checkForCANCEL(context_id, request.MessageID).good()) {
            ops.outcome.cancelled = true;
            break;
        }
        SubOperation sub;
        try {
            sub = store_sub_operation(path);
        } catch (const Error& e) {
            // The association broke: no response can be sent.
            ops.outcome.broken = e.what();
            report_finished(*services_.retrieve, query, ops);
            return makeOFCondition(OFM_dcmnet, 1, OF_error, e.what());
        }
        ops.record(sub.status, sub.sop_instance_uid.empty() ? instance_uid_of(path) : sub.sop_instance_uid, path,
                   sub.comment, sub.reason);
        if (ops.remaining > 0) {
            const OFCondition sent = reply(dimse::kPending, ops, true, "");
            if (sent.bad()) {
                ops.outcome.broken = sent.text();
                report_finished(*services_.retrieve, query, ops);
                return sent;
            }
        }
    }
    report_finished(*services_.retrieve, query, ops);
    return reply(ops.final_status(), ops, false, ops.first_comment);
}

}  // namespace scalestain
