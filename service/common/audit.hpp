// The audit trail of access to patient data, in the spirit of IHE ATNA: one line per access, event=audit,
// saying who (a token name, or the calling AE title), how (WADO, QIDO, STOW, C-FIND, C-MOVE, C-GET,
// C-STORE), what (study and series UIDs; empty when the request named none) and the outcome. Lines go to
// the normal log, or, once configure_audit named a file, only to that file (appended, one line per event,
// in the log's format). Every value is cut to kAuditValueMaxBytes (a peer's 100 KB C-FIND identifier must
// not make a line of megabytes). Thread-safe.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace scalestain {

// The longest value an audit line holds; a longer one keeps its first bytes (whole UTF-8 characters)
// followed by "...(truncated, N bytes)", N its full length.
inline constexpr std::size_t kAuditValueMaxBytes = 1024;

struct AuditEvent {
    std::string_view who;      // token name or calling AE title; "anonymous" when HTTP has no tokens
    std::string_view how;      // "WADO", "QIDO", "STOW", "C-FIND", "C-MOVE", "C-GET", "C-STORE"
    std::string_view study;    // Study Instance UID(s) the access named
    std::string_view series;   // Series Instance UID(s)
    std::string_view client;   // the peer's address
    std::string_view outcome;  // an HTTP status or "success" / "refused"
    std::string_view detail;   // what else matters: the C-MOVE destination, the SOP Instance UID stored
};

// Audit lines to `path` (opened for appending, created 0600) from now on; empty: back to the normal log.
// Throws Error(Io) naming the path when it cannot be opened.
void configure_audit(const std::string& path);

// Writes one audit line. Never throws: a failing write is reported once in the normal log.
void audit(const AuditEvent& event) noexcept;

}  // namespace scalestain
