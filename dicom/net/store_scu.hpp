// C-STORE SCU: sends DICOM files to a peer. Used by the outbox forwarder and by C-MOVE. For each file the
// stored transfer syntax and the uncompressed ones are proposed, each in its own presentation context
// (dicom/net/transfer_syntax_plan.hpp); a file goes out exactly as stored when the peer accepts its syntax,
// else decoded frame by frame to an accepted uncompressed syntax in a temporary file (never re-compressed,
// never held whole in memory; dicom/read/instance_transcoder.hpp).
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/base/tls_settings.hpp"

namespace scalestain {

struct StoreScuConfig {
    std::string calling_ae = "SCALESTAIN";
    std::string called_ae;
    std::string host;
    std::uint16_t port = 104;
    std::chrono::seconds connect_timeout{30};  // TCP connect and association negotiation
    std::chrono::seconds dimse_timeout{120};   // waiting for each C-STORE response
    // Transfer syntax UIDs to propose, most wanted first (transfer_syntaxes_from_names); empty: each file's
    // own syntax, then Explicit and Implicit VR Little Endian. See syntaxes_to_propose.
    std::vector<std::string> transfer_syntaxes;
    // DICOM TLS (PS3.15 B.9-B.11) when set: the peer's certificate must verify against
    // tls->trusted_certificates (required), tls->certificate is presented when the peer asks for one, and
    // tls->profile limits protocol versions and cipher suites. Nothing is ever sent to an unverified peer.
    std::optional<TlsSettings> tls;
    std::string tls_config_key;  // the configuration table of `tls` ("destinations.pacs"), named in errors
    // Where a file the peer does not take as stored is transcoded to before it is sent (one file at a time,
    // removed after its C-STORE); empty: the system's temporary folder.
    std::string temp_directory;
};

// Why a file was not sent. The permanent ones do not change by sending again to the same peer.
enum class SendFailure {
    None,                   // sent: the peer answered success or a warning
    Refused,                // the peer answered a failure status
    Unreadable,             // the file is not readable DICOM (permanent)
    NoPresentationContext,  // the peer accepted none of the transfer syntaxes proposed for it (permanent)
    CannotTranscode,        // the peer takes only syntaxes the file cannot be decoded to (permanent)
};

// "none", "refused", "unreadable", "no_presentation_context", "cannot_transcode" (metric labels, logs).
const char* to_string(SendFailure failure) noexcept;
bool is_permanent(SendFailure failure) noexcept;

struct SendResult {
    std::string path;
    bool ok = false;                 // the peer answered success or a warning
    std::uint16_t dimse_status = 0;  // the peer's status; 0 with ok == false when nothing was sent
    std::string message;             // status meaning and the peer's Error Comment, or why it was not sent
    SendFailure failure = SendFailure::None;
    std::string transfer_syntax;  // the syntax it went out in; "" when not sent
    bool transcoded = false;      // decoded from its stored syntax to `transfer_syntax`
};

// Sends `paths` in order, over as few associations as possible (one presentation context per distinct
// (SOP class, proposed transfer syntax) pair, at most 128 per association). Returns one result per path, in
// order: a file that cannot be read as DICOM, for which the peer accepted no presentation context or which
// cannot be decoded to the syntax the peer accepted is reported (failure says which), not thrown. Throws Error(Io)
// naming the peer when it cannot be reached, rejects the association or the connection fails mid-way;
// Error(InvalidArgument) for an empty host, called AE or an AE title over 16 characters. Thread-safe
// (each call has its own network and association).
// A failed TLS handshake (the peer's certificate not trusted, our certificate refused, a peer that speaks no
// TLS) is such an Error(Io) too, its message saying "TLS handshake ... failed"; a TLS file that cannot be
// loaded is Error(InvalidArgument) (see check_tls).
std::vector<SendResult> send_files(const StoreScuConfig& config, const std::vector<std::string>& paths);

// Loads the TLS files of `config` (nothing without tls) as send_files would, throwing
// Error(InvalidArgument) naming tls_config_key, the setting and the file that fail: for start-up, so that a
// broken destination stops a daemon at once rather than at its first send.
void check_tls(const StoreScuConfig& config);

}  // namespace scalestain
