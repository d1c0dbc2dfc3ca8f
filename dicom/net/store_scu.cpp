#include "dicom/net/store_scu.hpp"

#include <algorithm>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <utility>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmnet/assoc.h>
#include <dcmtk/dcmnet/dimse.h>
#include <dcmtk/dcmtls/tlscond.h>

#include "dicom/core/dcmtk_util.hpp"
#include "dicom/net/dimse_status.hpp"
#include "dicom/core/instance_header.hpp"
#include "dicom/net/detail/presentation_context.hpp"
#include "dicom/net/detail/store_request.hpp"
#include "dicom/net/detail/tls_layer.hpp"
#include "dicom/net/detail/transcode.hpp"
#include "dicom/net/transfer_syntax_plan.hpp"

namespace scalestain {
namespace {

// Presentation context IDs are odd numbers 1..255 (PS3.8 9.3.2.2).
constexpr std::size_t kMaxContexts = 128;
constexpr long kMaxReceivePdu = ASC_MAXIMUMPDUSIZE;
constexpr std::size_t kMaxAeTitle = 16;

struct NetworkDeleter {
    void operator()(T_ASC_Network* network) const { ASC_dropNetwork(&network); }
};
using Network = std::unique_ptr<T_ASC_Network, NetworkDeleter>;

// Aborts the association unless it was released or never established, then frees it.
class Association {
public:
    explicit Association(T_ASC_Association* assoc) : assoc_(assoc) {}
    ~Association() {
        if (!assoc_) return;
        if (!finished_) ASC_abortAssociation(assoc_);
        ASC_destroyAssociation(&assoc_);
    }
    Association(const Association&) = delete;
    Association& operator=(const Association&) = delete;
    T_ASC_Association* get() const { return assoc_; }
    // After a rejection there is nothing to abort.
    void mark_not_established() { finished_ = true; }
    void release() {
        if (ASC_releaseAssociation(assoc_).bad()) ASC_abortAssociation(assoc_);
        finished_ = true;
    }

private:
    T_ASC_Association* assoc_;
    bool finished_ = false;
};

struct FileToSend {
    std::size_t index;  // into the results
    InstanceHeader header;
    std::vector<std::string> syntaxes;  // to propose, most wanted first
};

using ContextKey = std::pair<std::string, std::string>;  // (SOP class, transfer syntax)

std::set<ContextKey> contexts_of(const FileToSend& file) {
    std::set<ContextKey> keys;
    for (const std::string& syntax : file.syntaxes) keys.insert({file.header.sop_class_uid, syntax});
    return keys;
}

std::string peer_name(const StoreScuConfig& c) { return c.called_ae + "@" + c.host + ":" + std::to_string(c.port); }

std::string joined(const std::vector<std::string>& items) {
    std::string out;
    for (const std::string& item : items) out += (out.empty() ? "" : ", ") + item;
    return out;
}

class Sender {
public:
    Sender(const StoreScuConfig& config, std::vector<SendResult>& results)
        : config_(config), results_(results), peer_(peer_name(config)) {}

    void send_batch(const std::vector<FileToSend>& files, const std::set<ContextKey>& contexts) {
        // Declared before the network, which uses it until it is dropped.
        const std::unique_ptr<DcmTLSTransportLayer> tls =
            config_.tls ? make_tls_layer(*config_.tls, TlsRole::Client, config_.tls_config_key) : nullptr;
        T_ASC_Network* raw_network = nullptr;
        dcmtk::check(ASC_initializeNetwork(NET_REQUESTOR, 0, int(config_.connect_timeout.count()), &raw_network),
                     "DICOM network for " + peer_, ErrorCode::Io);
        const Network network(raw_network);
        if (tls)
            dcmtk::check(ASC_setTransportLayer(network.get(), tls.get(), 0), "TLS for " + peer_, ErrorCode::Internal);

        T_ASC_Parameters* params = nullptr;
        dcmtk::check(ASC_createAssociationParameters(&params, kMaxReceivePdu), "association to " + peer_,
                     ErrorCode::Io);
        if (tls) ASC_setTransportLayerType(params, OFTrue);
        ASC_setAPTitles(params, config_.calling_ae.c_str(), config_.called_ae.c_str(), nullptr);
        const std::string address = config_.host + ":" + std::to_string(config_.port);
        ASC_setPresentationAddresses(params, "localhost", address.c_str());
        T_ASC_PresentationContextID id = 1;
        for (const auto& [sop_class, syntax] : contexts) {
            // One syntax per context: the peer accepts or rejects each, so any of them can be chosen.
            const char* own[] = {syntax.c_str()};
            const OFCondition added = ASC_addPresentationContext(params, id, sop_class.c_str(), own, 1);
            if (added.bad()) {
                ASC_destroyAssociationParameters(&params);
                dcmtk::check(added, "proposing " + sop_class + " to " + peer_, ErrorCode::Internal);
            }
            id = T_ASC_PresentationContextID(id + 2);
        }

        T_ASC_Association* raw_assoc = nullptr;
        const OFCondition requested = ASC_requestAssociation(network.get(), params, &raw_assoc);
        if (raw_assoc == nullptr) ASC_destroyAssociationParameters(&params);
        Association assoc(raw_assoc);
        if (requested.bad()) {
            std::string why = requested.text();
            if (requested == DUL_ASSOCIATIONREJECTED) {
                assoc.mark_not_established();
                T_ASC_RejectParameters rejection;
                ASC_getRejectParameters(params, &rejection);
                OFString text;
                why = std::string("association rejected: ") + ASC_printRejectParameters(text, &rejection).c_str();
            } else if (is_tls_condition(requested)) {
                why = "TLS handshake failed: " + why;
                // A plain DICOM peer reads the ClientHello as a broken PDU and drops the connection.
                if (requested == DCMTLS_EC_OpenSSLIOError || requested == DCMTLS_EC_TLSConnectionClosedByPeer)
                    why += " (the peer closed the connection: does it speak DICOM TLS?)";
            } else if (!config_.tls && requested == DUL_PEERABORTEDASSOCIATION) {
                // What a TLS peer does with a plain A-ASSOCIATE-RQ: its handshake fails and it closes.
                why += " (no answer to the A-ASSOCIATE-RQ: does the peer expect DICOM TLS?)";
            }
            throw Error(ErrorCode::Io, "C-STORE to " + peer_ + ": " + why);
        }
        for (const FileToSend& file : files) send_one(assoc.get(), file);
        assoc.release();
    }

private:
    void send_one(T_ASC_Association* assoc, const FileToSend& file) {
        SendResult& result = results_[file.index];
        const std::string& stored = file.header.transfer_syntax_uid;
        const std::optional<SendSyntax> choice =
            choose_send_syntax(stored, file.syntaxes, [&](const std::string& syntax) {
                return accepted_context(assoc, file.header.sop_class_uid, {syntax}) != 0;
            });
        if (!choice) {
            result.failure = SendFailure::NoPresentationContext;
            result.message = peer_ + " accepted no presentation context for SOP class " + file.header.sop_class_uid +
                             " in any proposed transfer syntax (" + joined(file.syntaxes) + ")";
            return;
        }
        const T_ASC_PresentationContextID id = accepted_context(assoc, file.header.sop_class_uid, {choice->syntax});
        std::optional<OutgoingFile> outgoing;
        try {
            outgoing.emplace(result.path, stored, choice->syntax, config_.temp_directory);
        } catch (const Error& e) {
            result.failure = SendFailure::CannotTranscode;
            result.message = peer_ + " does not accept transfer syntax " + stored + " and the file cannot be " +
                             "decoded to " + choice->syntax + ": " + e.what();
            return;
        }
        T_DIMSE_C_StoreRQ request = store_request(*assoc, file.header.sop_class_uid, file.header.sop_instance_uid);
        T_DIMSE_C_StoreRSP response{};
        DcmDataset* raw_detail = nullptr;
        const OFCondition sent =
            DIMSE_storeUser(assoc, id, &request, outgoing->path().c_str(), nullptr, nullptr, nullptr, DIMSE_NONBLOCKING,
                            int(config_.dimse_timeout.count()), &response, &raw_detail);
        const std::unique_ptr<DcmDataset> detail(raw_detail);
        const std::string comment = detail ? dcmtk::get_string(*detail, DCM_ErrorComment) : std::string();
        if (sent.bad()) throw Error(ErrorCode::Io, "C-STORE of " + result.path + " to " + peer_ + ": " + sent.text());
        result.dimse_status = response.DimseStatus;
        result.ok = is_dimse_success(response.DimseStatus) || is_dimse_warning(response.DimseStatus);
        result.failure = result.ok ? SendFailure::None : SendFailure::Refused;
        result.transfer_syntax = choice->syntax;
        result.transcoded = choice->transcode;
        result.message = std::string(dimse_status_meaning(response.DimseStatus));
        if (!comment.empty()) result.message += ": " + comment;
    }

    const StoreScuConfig& config_;
    std::vector<SendResult>& results_;
    std::string peer_;
};

void validate(const StoreScuConfig& c) {
    for (const auto& [name, ae] : {std::pair{"calling", &c.calling_ae}, std::pair{"called", &c.called_ae}}) {
        if (ae->empty() || ae->size() > kMaxAeTitle)
            throw Error(ErrorCode::InvalidArgument,
                        std::string(name) + " AE title '" + *ae + "' must have 1 to 16 characters");
    }
    if (c.host.empty()) throw Error(ErrorCode::InvalidArgument, "C-STORE destination " + c.called_ae + " has no host");
}

}  // namespace

const char* to_string(SendFailure failure) noexcept {
    switch (failure) {
        case SendFailure::None:
            return "none";
        case SendFailure::Refused:
            return "refused";
        case SendFailure::Unreadable:
            return "unreadable";
        case SendFailure::NoPresentationContext:
            return "no_presentation_context";
        case SendFailure::CannotTranscode:
            return "cannot_transcode";
    }
    return "none";
}

bool is_permanent(SendFailure failure) noexcept {
    return failure == SendFailure::Unreadable || failure == SendFailure::NoPresentationContext ||
           failure == SendFailure::CannotTranscode;
}

void check_tls(const StoreScuConfig& config) {
    if (config.tls) make_tls_layer(*config.tls, TlsRole::Client, config.tls_config_key);
}

std::vector<SendResult> send_files(const StoreScuConfig& config, const std::vector<std::string>& paths) {
    validate(config);
    dcmtk::init_once();
    std::vector<SendResult> results(paths.size());
    std::vector<FileToSend> readable;
    for (std::size_t i = 0; i < paths.size(); ++i) {
        results[i].path = paths[i];
        try {
            InstanceHeader header = read_instance_header(paths[i]);
            std::vector<std::string> syntaxes =
                syntaxes_to_propose(header.transfer_syntax_uid, config.transfer_syntaxes);
            if (syntaxes.empty()) {
                results[i].failure = SendFailure::CannotTranscode;
                results[i].message = "stored in transfer syntax " + header.transfer_syntax_uid +
                                     ", it cannot be sent in any of the transfer syntaxes configured for " +
                                     peer_name(config) + " (" + joined(config.transfer_syntaxes) + ")";
                continue;
            }
            readable.push_back({i, std::move(header), std::move(syntaxes)});
        } catch (const Error& e) {
            results[i].failure = SendFailure::Unreadable;
            results[i].message = e.what();
        }
    }

    Sender sender(config, results);
    std::vector<FileToSend> batch;
    std::set<ContextKey> contexts;
    for (FileToSend& file : readable) {
        std::set<ContextKey> merged = contexts;
        const std::set<ContextKey> own = contexts_of(file);
        merged.insert(own.begin(), own.end());
        if (merged.size() > kMaxContexts && !batch.empty()) {
            sender.send_batch(batch, contexts);
            batch.clear();
            merged = own;
        }
        contexts = std::move(merged);
        batch.push_back(std::move(file));
    }
    if (!batch.empty()) sender.send_batch(batch, contexts);
    return results;
}

}  // namespace scalestain
