// The query string of an HTTP request, as every route reads it.
#pragma once

#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace scalestain {

// Query string pairs in order, keys and values percent-decoded ('+' as space); empty pairs are skipped.
// Throws Error(InvalidArgument) for a malformed escape. Pure.
std::vector<std::pair<std::string, std::string>> parse_query(std::string_view query);

}  // namespace scalestain
