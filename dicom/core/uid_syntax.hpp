// The syntax of a DICOM UID (PS3.5 9.1), checked on the value exactly as it arrived: a UID that breaks it
// is refused, never repaired (two different malformed UIDs must not become one). Pure, thread-safe.
#pragma once

#include <string>
#include <string_view>

namespace scalestain {

// True for a DICOM UID: 1 to 64 characters of digits and dots, components that are not empty and do not
// start with 0 unless they are "0". Such a string cannot climb out of a folder.
bool is_valid_uid(std::string_view uid) noexcept;

// Why `uid` is not a valid UID ("empty", "longer than 64 characters", "character ' ' at 4", "component
// '02' starts with 0", ...), or "" when it is one.
std::string uid_syntax_problem(std::string_view uid);

}  // namespace scalestain
