// The one JSON string spelling of the code base (RFC 8259 7), for every layer that writes JSON by hand:
// the service's logs, error bodies and job API, the DICOM JSON of dicom/core, the DICOMweb answers.
// Thread-safe (a pure function).
#pragma once

#include <string>
#include <string_view>

namespace scalestain {

// `text` as a JSON string literal with its quotes: '"' and '\' escaped, control characters (< 0x20) as \b,
// \f, \n, \r, \t or \u00XX. Bytes >= 0x80 pass through unchanged (UTF-8 stays UTF-8), as does DEL (0x7F,
// which JSON allows).
std::string json_quote(std::string_view text);

}  // namespace scalestain
