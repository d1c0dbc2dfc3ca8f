// C-STORE: the data set received straight to a file, checked, then handed to the StoreHandler.
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <memory>
#include <optional>
#include <system_error>

#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcostrmf.h>
#include <dcmtk/dcmnet/dul.h>

#include "dicom/core/dcmtk_util.hpp"
#include "dicom/core/uid_syntax.hpp"
#include "dicom/net/detail/association_scp.hpp"
#include "dicom/net/detail/dimse_refusal.hpp"
#include "dicom/net/detail/draining_file_stream.hpp"

namespace scalestain {
namespace {

namespace fs = std::filesystem;

// Values larger than this stay on disk while a received file is parsed: the check walks the whole data
// set (a truncated stream fails) without reading Pixel Data into memory, not even the fragments of glass
// tiles, which compress below 4 KB and would add up with the slide's size.
constexpr Uint32 kCheckMaxReadLength = 256;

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

// The data set PDVs of one message, up to the one marked last (PS3.8 E.2), into `stream`. DCMTK's
// DIMSE_receiveDataSetInFile stops at the first malformed PDV (an odd length, another presentation
// context), leaving the rest of the message unread, so that the association could only be aborted. Here
// the message is read to its end and the fault kept in `malformed`: that instance gets a failure status
// and the association goes on. A bad condition only when the stream itself breaks (a command PDV inside a
// data set, a timeout, a release or abort).
OFCondition receive_pdvs(T_ASC_Association* assoc, int timeout, T_ASC_PresentationContextID context_id,
                         DcmOutputStream& stream, std::string& malformed) {
    for (bool last = false; !last;) {
        DUL_PDV pdv;
        if (DUL_NextPDV(&assoc->DULassociation, &pdv).bad()) {
            // The PDVs of the PDU read last are used up: read the next PDU.
            if (!ASC_dataWaiting(assoc, timeout)) return DIMSE_NODATAAVAILABLE;
            const OFCondition read = DUL_ReadPDVs(&assoc->DULassociation, nullptr, DUL_NOBLOCK, timeout);
            if (read != DUL_PDATAPDUARRIVED) return read.bad() ? read : DIMSE_READPDVFAILED;
            const OFCondition next = DUL_NextPDV(&assoc->DULassociation, &pdv);
            if (next.bad()) return next;
        }
        if (pdv.pdvType != DUL_DATASETPDV) return DIMSE_UNEXPECTEDPDVTYPE;
        last = pdv.lastPDV;
        if (!malformed.empty()) continue;  // the rest of a refused data set is read and dropped
        if (pdv.presentationContextID != context_id) {
            malformed = "a data set PDV on presentation context " + std::to_string(pdv.presentationContextID) +
                        ", its command's is " + std::to_string(context_id);
        } else if (pdv.fragmentLength % 2 != 0) {
            // PS3.8 E.2 / PS3.5 7.1: data elements have even lengths, so fragments do too.
            malformed = "PDV fragment of odd length " + std::to_string(pdv.fragmentLength);
        } else if (pdv.fragmentLength > 0) {
            stream.write(pdv.data, pdv.fragmentLength);
        }
    }
    return EC_Normal;
}

void remove_quietly(const std::string& path) {
    std::error_code ec;
    fs::remove(path, ec);
}

}  // namespace

void AssociationScp::handleAssociation() {
    OFCondition cond = EC_Normal;
    while (cond.good()) {
        T_DIMSE_Message message;
        T_ASC_PresentationContextID context_id = 0;
        DcmDataset* raw_command = nullptr;  // a copy DCMTK makes before it parses the command
        cond = DIMSE_receiveCommand(assoc_, getConfig().getDIMSEBlockingMode(), getConfig().getDIMSETimeout(),
                                    &context_id, &message, nullptr, &raw_command);
        const std::unique_ptr<DcmDataset> command(raw_command);
        if (cond.good()) {
            DcmPresentationContextInfo context;
            getPresentationContextInfo(assoc_, context_id, context);
            cond = handleIncomingCommand(&message, context);
        } else if (command && cond.module() == OFM_dcmnet &&
                   (cond.code() == DIMSEC_PARSEFAILED || cond.code() == DIMSEC_BADMESSAGE) &&
                   refuse_unparsable_store(*command, context_id, cond)) {
            cond = EC_Normal;
        }
    }
    // As DcmSCP::handleAssociation ends an association.
    if (cond == DUL_PEERREQUESTEDRELEASE) {
        notifyReleaseRequest();
        ASC_acknowledgeRelease(assoc_);
    } else if (cond == DUL_PEERABORTEDASSOCIATION) {
        notifyAbortRequest();
    } else {
        notifyDIMSEError(cond);
        ASC_abortAssociation(assoc_);
    }
}

bool AssociationScp::refuse_unparsable_store(DcmDataset& command, T_ASC_PresentationContextID context_id,
                                             const OFCondition& why) {
    const auto field = dcmtk::get_int(command, DCM_CommandField);
    const auto message_id = dcmtk::get_int(command, DCM_MessageID);
    const auto data_set_type = dcmtk::get_int(command, DCM_CommandDataSetType);
    if (field != long(DIMSE_C_STORE_RQ) || !message_id || !data_set_type) return false;
    IncomingInstance instance;
    instance.calling_ae = info_.calling_ae;
    instance.peer_address = info_.peer_address;
    instance.association_id = info_.id;
    instance.sop_class_uid = dcmtk::get_uid(command, DCM_AffectedSOPClassUID);
    instance.sop_instance_uid = dcmtk::get_uid(command, DCM_AffectedSOPInstanceUID);
    // DCMTK returns no presentation context for a command it could not parse: the one accepted for the
    // command's SOP class carries it (the peer proposes one per class).
    if (context_id == 0) context_id = ASC_findAcceptedPresentationContextID(assoc_, instance.sop_class_uid.c_str());
    if (context_id == 0) return false;
    if (*data_set_type != DIMSE_DATASET_NULL) {
        DrainingFileStream dropped({}, EBADF);  // opens nothing: every byte is dropped
        std::string malformed;
        if (receive_pdvs(assoc_, int(config_.dimse_timeout.count()), context_id, dropped, malformed).bad())
            return false;
    }
    std::string reason = uid_syntax_problem(instance.sop_instance_uid);
    reason = reason.empty() ? std::string("the C-STORE command cannot be parsed: ") + why.text()
                            : "Affected SOP Instance UID (0000,1000): " + reason;
    const Refusal refusal{store_failure_status(ErrorCode::CorruptData).code, reason};
    if (services_.store) services_.store->on_store_refused(instance, refusal.status, refusal.why);
    DcmDataset detail = error_comment(refusal.why);
    // The response names the instance only when it has a valid UID: DCMTK's sendSTOREResponse always
    // includes the field, and refuses to send it empty.
    T_DIMSE_Message response{};
    response.CommandField = DIMSE_C_STORE_RSP;
    T_DIMSE_C_StoreRSP& rsp = response.msg.CStoreRSP;
    rsp.MessageIDBeingRespondedTo = Uint16(*message_id);
    rsp.DimseStatus = refusal.status;
    rsp.DataSetType = DIMSE_DATASET_NULL;
    rsp.opts = O_STORE_AFFECTEDSOPCLASSUID;
    OFStandard::strlcpy(rsp.AffectedSOPClassUID, instance.sop_class_uid.c_str(), sizeof(rsp.AffectedSOPClassUID));
    if (is_valid_uid(instance.sop_instance_uid)) {
        rsp.opts |= O_STORE_AFFECTEDSOPINSTANCEUID;
        OFStandard::strlcpy(rsp.AffectedSOPInstanceUID, instance.sop_instance_uid.c_str(),
                            sizeof(rsp.AffectedSOPInstanceUID));
    }
    const OFCondition sent =
        DIMSE_sendMessageUsingMemoryData(assoc_, context_id, &response, &detail, nullptr, nullptr, nullptr);
    return sent.good();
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
    std::string malformed;
    const OFCondition received =
        receive_data_set(request, context.presentationContextID, instance.temp_path, write_error, malformed);
    if (received.bad()) {
        // The DIMSE stream itself broke: no response can be sent and the association ends.
        remove_quietly(instance.temp_path);
        if (services_.store)
            services_.store->on_store_aborted(instance,
                                              std::string("receiving the data set failed: ") + received.text());
        return received;
    }

    std::optional<Refusal> refusal;
    if (!services_.store) {
        // The storage contexts are there for C-GET only.
        refusal = Refusal{dimse::kSopClassNotSupported, "this server does not store instances"};
    } else if (!malformed.empty()) {
        refusal = Refusal{store_failure_status(ErrorCode::CorruptData).code,
                          "data set cannot be parsed: " + malformed + " (instance " + instance.sop_instance_uid + ")"};
    } else if (write_error != 0) {
        refusal = write_refusal(write_error, instance, config_.temp_directory);
    } else {
        refusal = check_received(instance.temp_path, request, context.abstractSyntax.c_str());
    }
    if (!refusal) refusal = refusal_of([&] { services_.store->on_store(instance); }, store_failure_status);
    remove_quietly(instance.temp_path);
    if (!refusal) return sendSTOREResponse(context.presentationContextID, request, dimse::kSuccess);

    if (services_.store) services_.store->on_store_refused(instance, refusal->status, refusal->why);
    DcmDataset detail = error_comment(refusal->why);
    return sendSTOREResponse(context.presentationContextID, request.MessageID, request.AffectedSOPClassUID,
                             request.AffectedSOPInstanceUID, refusal->status, &detail);
}

OFCondition AssociationScp::receive_data_set(const T_DIMSE_C_StoreRQ& request, T_ASC_PresentationContextID context_id,
                                             const std::string& path, int& write_error, std::string& malformed) {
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
    const OFCondition received =
        receive_pdvs(assoc_, int(config_.dimse_timeout.count()), context_id, stream, malformed);
    stream.close();
    write_error = stream.error();
    return received;
}

}  // namespace scalestain
