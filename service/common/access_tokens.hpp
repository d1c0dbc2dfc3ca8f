// HTTP bearer tokens at rest: the file http.tokens_file names holds one line per token,
//   NAME ROLE sha256:HEX
// (NAME: letters, digits, '.', '_', '-'; ROLE: ops, viewer or ingest; HEX: the lower-case SHA-256 of the
// token's text), '#' comment lines and blank lines. The token itself is never stored: a stolen file grants
// nothing. `scalestain token add` writes the lines.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "platform/sha256.hpp"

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

struct AccessToken {
    std::string name;
    AccessRole role = AccessRole::Viewer;
    Sha256Digest hash{};
};

// The tokens of a token file's text; `origin` names it in errors. Throws Error(InvalidArgument) naming the
// line for a malformed line, an unknown role, a hash that is not 64 hex digits, or a name given twice.
std::vector<AccessToken> parse_token_file(std::string_view text, std::string_view origin);
// parse_token_file of the file at `path`. Throws Error(Io) when it cannot be read.
std::vector<AccessToken> read_token_file(const std::string& path);

// A new token: 32 random bytes as 64 hex digits.
std::string generate_token();
// The file line of `token` under `name` and `role` (without newline). Throws Error(InvalidArgument) for a
// name outside the allowed characters.
std::string token_file_line(std::string_view name, AccessRole role, std::string_view token);
// Appends `line` to the token file at `path`, creating it with mode 0600, and fsyncs it. Throws Error(Io).
void append_token_line(const std::string& path, const std::string& line);

// The token whose hash is SHA-256(`presented`), or nullptr. Every stored hash is compared in full, in time
// independent of where (or whether) the digests differ, so timing tells nothing about stored hashes.
const AccessToken* find_token(const std::vector<AccessToken>& tokens, std::string_view presented);

}  // namespace scalestain
