#include "service/common/glob_match.hpp"

#include <cctype>

namespace scalestain {
namespace {

char fold(char c, bool ignore_case) noexcept {
    return ignore_case ? char(std::tolower(static_cast<unsigned char>(c))) : c;
}

}  // namespace

bool glob_match(std::string_view pattern, std::string_view text, bool ignore_case) noexcept {
    std::size_t p = 0, t = 0, star = std::string_view::npos, resume = 0;
    while (t < text.size()) {
        if (p < pattern.size() && (pattern[p] == '?' || fold(pattern[p], ignore_case) == fold(text[t], ignore_case))) {
            ++p;
            ++t;
        } else if (p < pattern.size() && pattern[p] == '*') {
            star = p++;
            resume = t;
        } else if (star != std::string_view::npos) {
            p = star + 1;
            t = ++resume;
        } else {
            return false;
        }
    }
    while (p < pattern.size() && pattern[p] == '*') ++p;
    return p == pattern.size();
}

}  // namespace scalestain
