// Who may use scalestaind's HTTP port: the file http.tokens_file names holds one line per bearer token or
// client certificate,
//   NAME ROLE sha256:HEX          a bearer token: HEX is the lower-case SHA-256 of the token's text
//   NAME ROLE subject:SUBJECT     a client certificate verified against http.tls.trusted_certificates whose
//                                 subject, in RFC 4514 form, is SUBJECT (the rest of the line, spaces
//                                 included: `openssl x509 -noout -subject -nameopt RFC2253` prints it)
// (NAME: letters, digits, '.', '_', '-', unique in the file; ROLE: ops, viewer or ingest), '#' comment lines
// and blank lines. The token itself is never stored: a stolen file grants nothing. `scalestain token add`
// writes the lines.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "pipeline/base/sha256.hpp"

namespace scalestain {

// One role per token; the roles are disjoint (least privilege: the monitoring token reads no patient data,
// a viewer cannot store, an ingest node cannot read). A client that needs two roles holds two tokens.
enum class AccessRole {
    Ops,     // /metrics and the job API /api/...
    Viewer,  // DICOMweb reads (QIDO-RS, WADO-RS)
    Ingest,  // DICOMweb STOW-RS
};

std::string_view to_string(AccessRole role) noexcept;
// The role named `name` (as to_string). Throws Error(InvalidArgument) listing the names.
AccessRole access_role_from_string(std::string_view name);

// One line of the file: a bearer token (subject empty) or a client certificate subject.
struct AccessToken {
    std::string name;
    AccessRole role = AccessRole::Viewer;
    Sha256Digest hash{};  // of a bearer token
    std::string subject;  // of a client certificate (RFC 4514); empty for a bearer token
};

// The tokens of a token file's text; `origin` names it in errors. Throws Error(InvalidArgument) naming the
// line for a malformed line, an unknown role, a hash that is not 64 hex digits, an empty subject, or a name
// or subject given twice.
std::vector<AccessToken> parse_token_file(std::string_view text, std::string_view origin);
// parse_token_file of the file at `path`. Throws Error(Io) when it cannot be read.
std::vector<AccessToken> read_token_file(const std::string& path);

// A new token: 32 random bytes as 64 hex digits.
std::string generate_token();
// The file line of `token` under `name` and `role` (without newline). Throws Error(InvalidArgument) for a
// name outside the allowed characters.
std::string token_file_line(std::string_view name, AccessRole role, std::string_view token);
// The file line of a client certificate whose subject is `subject` (RFC 4514). Throws
// Error(InvalidArgument) for a bad name or an empty subject.
std::string certificate_file_line(std::string_view name, AccessRole role, std::string_view subject);
// Appends `line` to the token file at `path`, creating it with mode 0600, and fsyncs it. Throws Error(Io).
void append_token_line(const std::string& path, const std::string& line);

// The token whose hash is SHA-256(`presented`), or nullptr. Every stored hash is compared in full, in time
// independent of where (or whether) the digests differ, so timing tells nothing about stored hashes.
// Certificate lines never match.
const AccessToken* find_token(const std::vector<AccessToken>& tokens, std::string_view presented);
// The certificate line whose subject is exactly `subject`, or nullptr (also for an empty subject).
const AccessToken* find_certificate(const std::vector<AccessToken>& tokens, std::string_view subject);

}  // namespace scalestain
