// Deterministic DICOM UIDs. Converting the same source with the same parameters twice must give the same
// Series, SOP Instance, Pyramid and Concatenation UIDs, so that a re-run replaces instances instead of
// duplicating them. A UID here is "2.25." followed by the decimal value of a 128-bit UUID (ISO/IEC 9834-8,
// PS3.5 B.2) whose bits come from SHA-256 of the inputs, marked as a version 8 (custom) RFC 9562 UUID.
// Every function is pure and thread-safe. The hash is pipeline/base/sha256.hpp's.
#pragma once

#include <initializer_list>
#include <string>
#include <string_view>

namespace scalestain {

// A UID derived from `parts`. Each part is hashed with its length in front, so ("ab", "c") and ("a", "bc")
// give different UIDs. Put a purpose word first ("series", "instance", ...) so that UIDs of different
// roles never coincide. Returns a valid UID of at most 44 characters: "2.25." then up to 39 digits
// without leading zeros. Throws only what sha256() throws, and std::bad_alloc.
std::string derive_uid(std::initializer_list<std::string_view> parts);

}  // namespace scalestain
