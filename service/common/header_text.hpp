// Text helpers for HTTP and MIME header fields (RFC 9110 5.5, RFC 2045): names compare case-insensitively,
// values carry optional whitespace around them.
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace scalestain {

// ASCII lower case (header names, media types, parameter names); other bytes unchanged.
std::string ascii_lower(std::string_view s);
// Without the spaces and tabs around it, and a trailing CR (a line of a CRLF-framed header block).
std::string_view trim_header_space(std::string_view s);
// The elements of a comma-separated list field (RFC 9110 5.6.1; several fields of one name arrive joined by
// ", "), each trimmed, empty ones kept: whether they are ignored or refused is the caller's to say.
std::vector<std::string_view> header_list_elements(std::string_view value);

}  // namespace scalestain
