#include "dicom/net/detail/association_scp.hpp"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <memory>
#include <optional>
#include <system_error>

#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcostrmf.h>
#include <dcmtk/dcmdata/dcxfer.h>
#include <dcmtk/dcmnet/diutil.h>

#include "dicom/core/dcmtk_util.hpp"
#include "dicom/net/dimse_status.hpp"
#include "dicom/net/detail/draining_file_stream.hpp"
#include "dicom/core/instance_header.hpp"
#include "dicom/net/detail/presentation_context.hpp"
#include "dicom/net/detail/query_dataset.hpp"
#include "dicom/net/detail/store_request.hpp"
#include "dicom/net/store_scu.hpp"

namespace scalestain {
namespace {

namespace fs = std::filesystem;

// Values larger than this stay on disk while a received file is parsed: the check walks the whole data
// set (a truncated stream fails) without reading Pixel Data into memory, not even the fragments of glass
// tiles, which compress below 4 KB and would add up with the slide's size.
constexpr Uint32 kCheckMaxReadLength = 256;
// (0000,0902) Error Comment is LO: at most 64 characters.
constexpr std::size_t kErrorCommentLength = 64;

struct Refusal {
    std::uint16_t status;
    std::string why;
};

// Why the file just received cannot be handed to the store handler, or nullopt when it can.
std::optional<Refusal> check_received(const std::string& path, const T_DIMSE_C_StoreRQ& request,
                                      const std::string& negotiated_class) {
    const std::string command_class = request.AffectedSOPClassUID;
    const std::string command_instance = request.AffectedSOPInstanceUID;
    if (command_class != negotiated_class) {
        return Refusal{dimse::kSopClassNotSupported,
                       "C-STORE of SOP class " + command_class + " on a presentation context for " + negotiated_class};
    }
    DcmFileFormat file;
    const OFCondition loaded =
        file.loadFile(path.c_str(), EXS_Unknown, EGL_noChange, kCheckMaxReadLength, ERM_fileOnly);
    if (loaded.bad()) {
        const DimseStatus status = store_failure_status(ErrorCode::CorruptData);
        // The reason first: the Error Comment keeps 64 characters, the log line has the instance anyway.
        return Refusal{status.code, std::string("data set cannot be parsed: ") + loaded.text() + " (instance " +
                                        command_instance + ")"};
    }
    DcmDataset& ds = *file.getDataset();
    const std::string data_class = dcmtk::get_string(ds, DCM_SOPClassUID);
    const std::string data_instance = dcmtk::get_string(ds, DCM_SOPInstanceUID);
    if (data_class != command_class || data_instance != command_instance) {
        return Refusal{dimse::kDataSetMismatch, "data set does not match the C-STORE command: it has SOP class '" +
                                                    data_class + "' and instance '" + data_instance +
                                                    "', the command " + command_class + " / " + command_instance};
    }
    return std::nullopt;
}

// The refusal of an instance whose file could not be written: out of resources for a full disk or quota
// (the peer may retry later or elsewhere), a processing failure for anything else.
Refusal write_refusal(int error, const IncomingInstance& instance, const std::string& folder) {
    const bool full = error == ENOSPC || error == EDQUOT;
    const DimseStatus status = store_failure_status(full ? ErrorCode::ResourceExhausted : ErrorCode::Io);
    return Refusal{status.code, std::string(full ? "no space left" : "cannot write") + " receiving " +
                                    instance.sop_instance_uid + " into " + folder + ": " + std::strerror(error)};
}

void remove_quietly(const std::string& path) {
    std::error_code ec;
    fs::remove(path, ec);
}

DcmDataset error_comment(const std::string& why) {
    DcmDataset detail;
    detail.putAndInsertString(DCM_ErrorComment, why.substr(0, kErrorCommentLength).c_str());
    return detail;
}

// store_sub_operation(): the file was not sent at all.
constexpr std::uint16_t kNotSent = dimse::kProcessingFailure;

// Counts of the C-STORE sub-operations of one C-MOVE or C-GET (PS3.4 C.4.2.3, C.4.3.3).
struct SubOperations {
    std::size_t remaining = 0, completed = 0, failed = 0, warning = 0;
    std::vector<std::string> failed_uids;
    bool cancelled = false;

    void record(std::uint16_t status, const std::string& sop_instance_uid) {
        if (remaining > 0) --remaining;
        if (is_dimse_success(status)) {
            ++completed;
        } else if (is_dimse_warning(status)) {
            ++warning;
        } else {
            ++failed;
            if (!sop_instance_uid.empty()) failed_uids.push_back(sop_instance_uid);
        }
    }

    // The final status: success when every sub-operation succeeded, 0xA702 when none did, 0xB000 for a
    // mix (PS3.4 C.4.2.1.5), Cancel when the peer cancelled.
    std::uint16_t final_status() const {
        if (cancelled) return dimse::kCancel;
        if (failed == 0 && warning == 0) return dimse::kSuccess;
        if (completed == 0 && warning == 0) return kUnableToPerformSubOperations;
        return kSubOperationsCompleteWithFailures;
    }

    // The identifier of a final response: the Failed SOP Instance UID List when some failed.
    std::unique_ptr<DcmDataset> identifier() const {
        if (failed_uids.empty()) return nullptr;
        std::string list;
        for (const std::string& uid : failed_uids) list += (list.empty() ? "" : "\\") + uid;
        auto out = std::make_unique<DcmDataset>();
        out->putAndInsertOFStringArray(DCM_FailedSOPInstanceUIDList, list.c_str());
        return out;
    }

    static constexpr std::uint16_t kUnableToPerformSubOperations = 0xA702;
    static constexpr std::uint16_t kSubOperationsCompleteWithFailures = 0xB000;
};

// The response counts are US: a retrieve of more than 65535 instances reports the cap.
Uint16 count16(std::size_t n) { return Uint16(std::min<std::size_t>(n, 0xFFFF)); }

template <typename Response>
void fill_counts(Response& rsp, const SubOperations& ops, bool pending) {
    rsp.NumberOfRemainingSubOperations = pending ? count16(ops.remaining) : 0;
    rsp.NumberOfCompletedSubOperations = count16(ops.completed);
    rsp.NumberOfFailedSubOperations = count16(ops.failed);
    rsp.NumberOfWarningSubOperations = count16(ops.warning);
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

}  // namespace

AssociationScp::AssociationScp(const DicomServerConfig& config, DicomHandlers& handlers, AssociationInfo info,
                               std::atomic<std::uint64_t>& file_counter)
    : config_(config), handlers_(handlers), info_(std::move(info)), file_counter_(file_counter) {}

void AssociationScp::serve(T_ASC_Association* assoc) {
    assoc_ = assoc;
    const OFCondition cond = run(assoc);
    assoc_ = nullptr;
    if (!acknowledged_) {
        handlers_.on_association_rejected(
            info_, cond.good() ? "no acceptable presentation context" : std::string(cond.text()));
        return;
    }
    handlers_.on_association_ended(info_, end_.empty() ? std::string("ended") : end_);
}

void AssociationScp::notifyAssociationAcknowledge() {
    acknowledged_ = true;
    handlers_.on_association_started(info_);
}

void AssociationScp::notifyReleaseRequest() { end_ = "released"; }

void AssociationScp::notifyAbortRequest() { end_ = "aborted"; }

void AssociationScp::notifyDIMSEError(const OFCondition& cond) { end_ = cond.text(); }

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

OFCondition AssociationScp::handleIncomingCommand(T_DIMSE_Message* message, const DcmPresentationContextInfo& context) {
    if (message->CommandField == DIMSE_C_STORE_RQ) return handle_store(message->msg.CStoreRQ, context);
    if (message->CommandField == DIMSE_C_FIND_RQ && context.abstractSyntax == kStudyRootFindSopClass &&
        handlers_.supports_find())
        return handle_find(message->msg.CFindRQ, context.presentationContextID);
    if (message->CommandField == DIMSE_C_MOVE_RQ && context.abstractSyntax == kStudyRootMoveSopClass &&
        handlers_.supports_retrieve())
        return handle_move(message->msg.CMoveRQ, context.presentationContextID);
    if (message->CommandField == DIMSE_C_GET_RQ && context.abstractSyntax == kStudyRootGetSopClass &&
        handlers_.supports_retrieve())
        return handle_get(message->msg.CGetRQ, context.presentationContextID);
    return DcmThreadSCP::handleIncomingCommand(message, context);
}

std::string AssociationScp::temp_file_name() {
    // The process id keeps names unique across restarts sharing the folder; leftovers of a crash are
    // never mistaken for a file being received.
    return (fs::path(config_.temp_directory) /
            ("incoming-" + std::to_string(::getpid()) + "-" + std::to_string(info_.id) + "-" +
             std::to_string(++file_counter_) + ".part"))
        .string();
}

OFCondition AssociationScp::handle_store(T_DIMSE_C_StoreRQ& request, const DcmPresentationContextInfo& context) {
    IncomingInstance instance;
    instance.temp_path = temp_file_name();
    instance.calling_ae = info_.calling_ae;
    instance.peer_address = info_.peer_address;
    instance.association_id = info_.id;
    instance.sop_class_uid = request.AffectedSOPClassUID;
    instance.sop_instance_uid = request.AffectedSOPInstanceUID;
    instance.transfer_syntax_uid = context.acceptedTransferSyntax.c_str();

    int write_error = 0;
    const OFCondition received =
        receive_data_set(request, context.presentationContextID, instance.temp_path, write_error);
    if (received.bad()) {
        // The DIMSE stream itself broke: no response can be sent and the association ends.
        remove_quietly(instance.temp_path);
        handlers_.on_store_aborted(instance, std::string("receiving the data set failed: ") + received.text());
        return received;
    }

    std::optional<Refusal> refusal = write_error != 0
                                         ? write_refusal(write_error, instance, config_.temp_directory)
                                         : check_received(instance.temp_path, request, context.abstractSyntax.c_str());
    if (!refusal) {
        try {
            handlers_.on_store(instance);
        } catch (const Error& e) {
            refusal = Refusal{store_failure_status(e.code()).code, e.what()};
        } catch (const std::exception& e) {
            refusal = Refusal{store_failure_status(ErrorCode::Internal).code, e.what()};
        }
    }
    remove_quietly(instance.temp_path);
    if (!refusal) return sendSTOREResponse(context.presentationContextID, request, dimse::kSuccess);

    handlers_.on_store_refused(instance, refusal->status, refusal->why);
    DcmDataset detail = error_comment(refusal->why);
    return sendSTOREResponse(context.presentationContextID, request.MessageID, request.AffectedSOPClassUID,
                             request.AffectedSOPInstanceUID, refusal->status, &detail);
}

OFCondition AssociationScp::receive_data_set(const T_DIMSE_C_StoreRQ& request, T_ASC_PresentationContextID context_id,
                                             const std::string& path, int& write_error) {
    if (request.DataSetType == DIMSE_DATASET_NULL) return DIMSE_BADMESSAGE;
    // DCMTK writes the file meta information; its own stream would end the association on a failed
    // write, so the data set goes through one that drains the network whatever the disk does.
    // DcmOutputFileStream reports no error of its closing flush: errno tells a full disk there, and a meta
    // header cut short any other way fails the parse check after receiving.
    DcmOutputFileStream* created_stream = nullptr;
    errno = 0;
    const OFCondition created =
        DIMSE_createFilestream(path.c_str(), &request, assoc_, context_id, OFTrue, &created_stream);
    std::unique_ptr<DcmOutputFileStream> meta(created_stream);
    if (meta) meta->flush();
    const bool meta_written = created.good() && meta && meta->good();
    meta.reset();  // closes the file
    const int meta_error =
        !meta_written ? (errno != 0 ? errno : EIO) : (errno == ENOSPC || errno == EDQUOT ? errno : 0);

    DrainingFileStream stream(path, meta_error);
    T_ASC_PresentationContextID data_context = context_id;
    const OFCondition received = DIMSE_receiveDataSetInFile(
        assoc_, DIMSE_NONBLOCKING, int(config_.dimse_timeout.count()), &data_context, &stream, nullptr, nullptr);
    stream.close();
    write_error = stream.error();
    if (received.bad()) return received;
    if (data_context != context_id)
        return makeDcmnetCondition(DIMSEC_INVALIDPRESENTATIONCONTEXTID, OF_error,
                                   "the C-STORE data set arrived on another presentation context than its command");
    return EC_Normal;
}

OFCondition AssociationScp::handle_find(T_DIMSE_C_FindRQ& request, T_ASC_PresentationContextID context_id) {
    DcmDataset* received = nullptr;
    const OFCondition cond = receiveFINDRequest(request, context_id, received);
    if (cond.bad()) return cond;
    const std::unique_ptr<DcmDataset> identifier(received);
    const OFString sop_class = request.AffectedSOPClassUID;

    std::uint16_t final_status = dimse::kSuccess;
    std::string why;
    bool cancelled = false;
    OFCondition send_failure = EC_Normal;
    try {
        Query query = query_from_identifier(*identifier);
        query.calling_ae = info_.calling_ae;
        query.association_id = info_.id;
        handlers_.on_find(query, [&](const QueryMatch& match) {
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
        if (cancelled) final_status = dimse::kCancel;
    } catch (const Error& e) {
        final_status = query_failure_status(e.code()).code;
        why = e.what();
    } catch (const std::exception& e) {
        final_status = query_failure_status(ErrorCode::Internal).code;
        why = e.what();
    }
    if (send_failure.bad()) return send_failure;
    if (why.empty()) return sendFINDResponse(context_id, request.MessageID, sop_class, nullptr, final_status);
    DcmDataset detail = error_comment(why);
    return sendFINDResponse(context_id, request.MessageID, sop_class, nullptr, final_status, &detail);
}

}  // namespace scalestain

namespace scalestain {

namespace {

// The failure of a retrieve request before any sub-operation: the status and why.
struct RetrieveRefusal {
    std::uint16_t status;
    std::string why;
};

// The files `identifier` asks for, or why the request is refused.
std::vector<std::string> files_to_retrieve(DicomHandlers& handlers, DcmDataset& identifier, const AssociationInfo& info,
                                           std::optional<RetrieveRefusal>& refusal) {
    try {
        Query query = query_from_identifier(identifier);
        query.calling_ae = info.calling_ae;
        query.association_id = info.id;
        return handlers.on_retrieve(query);
    } catch (const Error& e) {
        refusal = RetrieveRefusal{query_failure_status(e.code()).code, e.what()};
    } catch (const std::exception& e) {
        refusal = RetrieveRefusal{query_failure_status(ErrorCode::Internal).code, e.what()};
    }
    return {};
}

// The instance at `path` decoded by DCMTK into the uncompressed syntax `target`, or nullptr when DCMTK
// cannot read or decode it. Held whole in memory: only files a C-GET peer cannot take as stored come here.
std::unique_ptr<DcmFileFormat> decoded_instance(const std::string& path, E_TransferSyntax target) {
    auto file = std::make_unique<DcmFileFormat>();
    if (file->loadFile(path.c_str()).bad()) return nullptr;
    DcmDataset& ds = *file->getDataset();
    if (ds.chooseRepresentation(target, nullptr).bad() || !ds.canWriteXfer(target)) return nullptr;
    return file;
}

}  // namespace

OFCondition AssociationScp::handle_move(T_DIMSE_C_MoveRQ& request, T_ASC_PresentationContextID context_id) {
    DcmDataset* received = nullptr;
    OFString destination_ae;
    const OFCondition cond = receiveMOVERequest(request, context_id, received, destination_ae);
    if (cond.bad()) return cond;
    const std::unique_ptr<DcmDataset> identifier(received);

    auto respond = [&](std::uint16_t status, const SubOperations& ops, bool pending, const std::string& why) {
        T_DIMSE_C_MoveRSP rsp{};
        rsp.DimseStatus = status;
        fill_counts(rsp, ops, pending);
        rsp.opts = O_MOVE_NUMBEROFREMAININGSUBOPERATIONS | O_MOVE_NUMBEROFCOMPLETEDSUBOPERATIONS |
                   O_MOVE_NUMBEROFFAILEDSUBOPERATIONS | O_MOVE_NUMBEROFWARNINGSUBOPERATIONS;
        const std::unique_ptr<DcmDataset> ids = pending ? nullptr : ops.identifier();
        DcmDataset detail = error_comment(why);
        return DIMSE_sendMoveResponse(assoc_, context_id, &request, &rsp, ids.get(), why.empty() ? nullptr : &detail);
    };

    SubOperations ops;
    const std::optional<MoveDestination> destination = handlers_.resolve_move_destination(destination_ae.c_str());
    if (!destination) {
        return respond(dimse::kMoveDestinationUnknown, ops, false,
                       "move destination '" + std::string(destination_ae.c_str()) + "' is unknown");
    }
    std::optional<RetrieveRefusal> refusal;
    const std::vector<std::string> files = files_to_retrieve(handlers_, *identifier, info_, refusal);
    if (refusal) return respond(refusal->status, ops, false, refusal->why);
    if (files.empty()) return respond(dimse::kSuccess, ops, false, "");

    ops.remaining = files.size();
    OFCondition sent = respond(dimse::kPending, ops, true, "");
    if (sent.bad()) return sent;

    StoreScuConfig scu;
    scu.calling_ae = config_.ae_title;
    scu.called_ae = destination_ae.c_str();
    scu.host = destination->host;
    scu.port = destination->port;
    scu.connect_timeout = config_.acse_timeout;
    scu.dimse_timeout = config_.dimse_timeout;
    scu.transfer_syntaxes = destination->transfer_syntaxes;
    std::string why;
    try {
        for (const SendResult& result : send_files(scu, files)) {
            const std::uint16_t status = result.dimse_status != 0 || result.ok ? result.dimse_status : kNotSent;
            ops.record(status, is_dimse_success(status) || is_dimse_warning(status) ? std::string()
                                                                                    : instance_uid_of(result.path));
            if (why.empty() && !result.ok) why = result.message;
        }
    } catch (const Error& e) {
        // The destination could not be reached or broke off: whatever was not confirmed failed.
        why = e.what();
        for (const std::string& path : files) ops.record(kNotSent, instance_uid_of(path));
    }
    return respond(ops.final_status(), ops, false, why);
}

std::uint16_t AssociationScp::store_sub_operation(const std::string& path, std::string& sop_instance_uid,
                                                  std::string& why) {
    InstanceHeader header;
    try {
        header = read_instance_header(path);
    } catch (const Error& e) {
        why = e.what();
        return kNotSent;
    }
    sop_instance_uid = header.sop_instance_uid;
    T_ASC_PresentationContextID id =
        accepted_context(assoc_, header.sop_class_uid, unchanged_syntaxes(header.transfer_syntax_uid));
    std::unique_ptr<DcmFileFormat> decoded;
    if (id == 0 && DcmXfer(header.transfer_syntax_uid.c_str()).isLossless()) {
        id = accepted_context(assoc_, header.sop_class_uid, {kExplicitVrLittleEndian, kImplicitVrLittleEndian});
        if (id != 0) {
            T_ASC_PresentationContext context;
            ASC_findAcceptedPresentationContext(assoc_->params, id, &context);
            decoded = decoded_instance(path, DcmXfer(context.acceptedTransferSyntax).getXfer());
            if (!decoded) id = 0;
        }
    }
    if (id == 0) {
        // The Error Comment holds 64 characters: the UIDs lead so that a cut loses words, not the class.
        why = header.sop_class_uid + " " + header.transfer_syntax_uid + " no context";
        return kNotSent;
    }
    T_DIMSE_C_StoreRQ request = store_request(*assoc_, header.sop_class_uid, header.sop_instance_uid);
    T_DIMSE_C_StoreRSP response{};
    DcmDataset* detail = nullptr;
    const OFCondition sent = DIMSE_storeUser(assoc_, id, &request, decoded ? nullptr : path.c_str(),
                                             decoded ? decoded->getDataset() : nullptr, nullptr, nullptr,
                                             DIMSE_NONBLOCKING, int(config_.dimse_timeout.count()), &response, &detail);
    delete detail;
    if (sent.bad())
        throw Error(ErrorCode::Io, "C-GET sub-operation for " + header.sop_instance_uid + ": " + sent.text());
    if (!is_dimse_success(response.DimseStatus))
        why = "the peer answered " + std::string(dimse_status_meaning(response.DimseStatus)) + " for " +
              header.sop_instance_uid;
    return response.DimseStatus;
}

OFCondition AssociationScp::handle_get(T_DIMSE_C_GetRQ& request, T_ASC_PresentationContextID context_id) {
    T_ASC_PresentationContextID data_context = context_id;
    DcmDataset* received = nullptr;
    const OFCondition cond = receiveDIMSEDataset(&data_context, &received);
    if (cond.bad()) return cond;
    const std::unique_ptr<DcmDataset> identifier(received);

    auto respond = [&](std::uint16_t status, const SubOperations& ops, bool pending, const std::string& why) {
        T_DIMSE_C_GetRSP rsp{};
        rsp.DimseStatus = status;
        fill_counts(rsp, ops, pending);
        rsp.opts = O_GET_NUMBEROFREMAININGSUBOPERATIONS | O_GET_NUMBEROFCOMPLETEDSUBOPERATIONS |
                   O_GET_NUMBEROFFAILEDSUBOPERATIONS | O_GET_NUMBEROFWARNINGSUBOPERATIONS;
        const std::unique_ptr<DcmDataset> ids = pending ? nullptr : ops.identifier();
        DcmDataset detail = error_comment(why);
        return DIMSE_sendGetResponse(assoc_, context_id, &request, &rsp, ids.get(), why.empty() ? nullptr : &detail);
    };

    SubOperations ops;
    std::optional<RetrieveRefusal> refusal;
    const std::vector<std::string> files = files_to_retrieve(handlers_, *identifier, info_, refusal);
    if (refusal) return respond(refusal->status, ops, false, refusal->why);

    ops.remaining = files.size();
    std::string first_why;
    for (const std::string& path : files) {
        if (checkForCANCEL(context_id, request.MessageID).good()) {
            ops.cancelled = true;
            break;
        }
        std::string uid, why;
        std::uint16_t status = kNotSent;
        try {
            status = store_sub_operation(path, uid, why);
        } catch (const Error& e) {
            // The association broke: no response can be sent.
            return makeOFCondition(OFM_dcmnet, 1, OF_error, e.what());
        }
        ops.record(status, uid.empty() ? instance_uid_of(path) : uid);
        if (first_why.empty()) first_why = why;
        if (ops.remaining > 0) {
            const OFCondition sent = respond(dimse::kPending, ops, true, "");
            if (sent.bad()) return sent;
        }
    }
    return respond(ops.final_status(), ops, false, first_why);
}

}  // namespace scalestain
