// Wildcard matching shared by the processing rules (description globs) and C-FIND (PS3.4 C.2.2.2.4):
// '*' matches any run of characters, '?' any one character.
#pragma once

#include <string_view>

namespace scalestain {

// True when `text` matches `pattern` whole. ASCII case is ignored when ignore_case is set. Iterative with
// one backtrack point (the last '*'): linear in practice, never exponential. Thread-safe.
bool glob_match(std::string_view pattern, std::string_view text, bool ignore_case = true) noexcept;

}  // namespace scalestain
