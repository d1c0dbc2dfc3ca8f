// Private to the dicom/ module (includes DCMTK): the service of one accepted association, run on its own
// thread by DicomServer: a DcmThreadSCP, DCMTK's class for serving one association, which negotiates with the
// shared configuration and answers C-ECHO itself. The services it adds are each in their own unit:
//   store_scp.cpp     C-STORE received to a file (a full disk refuses the instance, not the association),
//                     checked before the StoreHandler sees it;
//   find_scp.cpp      C-FIND (Study Root, Patient Root) with pending responses and C-CANCEL;
//   retrieve_scp.cpp  C-MOVE (C-STORE sub-operations over a new association to the destination,
//                     store_scu.hpp) and C-GET (sub-operations on this association, in the storage contexts
//                     the peer proposed with the SCP role).
// A service whose handler is absent from DicomServices is not negotiated, and its requests go to DCMTK's
// default handling.
#pragma once

#include <atomic>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmnet/scpthrd.h>

#include "dicom/net/dicom_server.hpp"
#include "dicom/net/dimse_status.hpp"

namespace scalestain {

// The query/retrieve model of `sop_class` when it is one of the pair given, else nullopt.
std::optional<QueryModel> query_model_of(const OFString& sop_class, const char* study_root, const char* patient_root);

class AssociationScp : public DcmThreadSCP {
public:
    // `file_counter` numbers temporary files uniquely across the server's associations.
    AssociationScp(const DicomServerConfig& config, const DicomServices& services, AssociationInfo info,
                   std::atomic<std::uint64_t>& file_counter);

    // Negotiates and serves `assoc` (an A-ASSOCIATE-RQ already received; ownership passes) until it is
    // released or aborted, then reports its end to the observer. Not thread-safe: one call per object.
    void serve(T_ASC_Association* assoc);

protected:
    // DCMTK's negotiation, then, for each storage context the peer proposed with the SCP role for itself
    // (C-GET), the peer's most wanted transfer syntax among ours instead of our own preference: getscu
    // offers one context per SOP class, so the syntax it leads with is the one it can receive files in.
    OFCondition negotiateAssociation() override;
    OFCondition handleIncomingCommand(T_DIMSE_Message* message, const DcmPresentationContextInfo& context) override;
    void notifyAssociationAcknowledge() override;
    void notifyReleaseRequest() override;
    void notifyAbortRequest() override;
    void notifyDIMSEError(const OFCondition& cond) override;
    // DCMTK's command loop (DcmSCP::handleAssociation), but for a C-STORE-RQ whose command DCMTK refuses to
    // parse (an empty or over-long Affected SOP Instance UID): its data set is read and dropped and the
    // instance refused with a status (store_scp.cpp), where DCMTK would abort the association.
    void handleAssociation() override;

private:
    // The answer to a C-STORE-RQ command that DCMTK could not parse (`why`): true when one was sent (the
    // association goes on), false when the command is no C-STORE-RQ or the stream broke.
    bool refuse_unparsable_store(DcmDataset& command, T_ASC_PresentationContextID context_id, const OFCondition& why);
    OFCondition handle_store(T_DIMSE_C_StoreRQ& request, const DcmPresentationContextInfo& context);
    // Receives the data set of `request` into a new Part 10 file at `path` (meta header by DCMTK, data set
    // bytes as received). A failed write (full disk) does not end the association: the rest of the data
    // set is read and dropped, and `write_error` is set to its errno. So is a malformed PDV (odd length,
    // another context), `malformed` then saying why. Returns a bad condition only when the DIMSE stream
    // itself fails, after which no response can be sent.
    OFCondition receive_data_set(const T_DIMSE_C_StoreRQ& request, T_ASC_PresentationContextID context_id,
                                 const std::string& path, int& write_error, std::string& malformed);
    OFCondition handle_find(T_DIMSE_C_FindRQ& request, T_ASC_PresentationContextID context_id, QueryModel model);
    OFCondition handle_move(T_DIMSE_C_MoveRQ& request, T_ASC_PresentationContextID context_id, QueryModel model);
    OFCondition handle_get(T_DIMSE_C_GetRQ& request, T_ASC_PresentationContextID context_id, QueryModel model);
    // One C-STORE sub-operation of a C-GET: its status (0x0110 Processing failure when nothing was sent),
    // the Error Comment for the final response (at most 64 characters, SOP class and transfer syntax first)
    // and the whole reason, for the log.
    struct SubOperation {
        std::uint16_t status = dimse::kProcessingFailure;
        std::string sop_instance_uid, comment, reason;
    };
    // Sends the file at `path` as a C-STORE sub-operation of a C-GET on this association: in its own
    // transfer syntax (an uncompressed file also in Explicit/Implicit VR Little Endian) when the peer
    // accepted a context for it, else transcoded (transcode.hpp) to an uncompressed syntax the peer
    // accepted; a failed sub-operation when it cannot be read, the peer accepted no usable context or it
    // cannot be decoded. Throws Error(Io) when the association breaks.
    SubOperation store_sub_operation(const std::string& path);
    std::string temp_file_name();

    const DicomServerConfig& config_;
    DicomServices services_;
    AssociationInfo info_;
    std::atomic<std::uint64_t>& file_counter_;
    T_ASC_Association* assoc_ = nullptr;  // the association being served (owned by DcmSCP)
    bool acknowledged_ = false;
    std::string end_;  // how the association ended
};

}  // namespace scalestain
