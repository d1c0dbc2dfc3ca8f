#include "dicom/core/uid_syntax.hpp"

#include <cstdio>

namespace scalestain {

bool is_valid_uid(std::string_view uid) noexcept {
    if (uid.empty() || uid.size() > 64) return false;
    std::size_t start = 0;  // of the current component
    for (std::size_t i = 0; i <= uid.size(); ++i) {
        if (i == uid.size() || uid[i] == '.') {
            const std::size_t length = i - start;
            if (length == 0 || (length > 1 && uid[start] == '0')) return false;
            start = i + 1;
        } else if (uid[i] < '0' || uid[i] > '9') {
            return false;
        }
    }
    return true;
}

std::string uid_syntax_problem(std::string_view uid) {
    if (uid.empty()) return "empty";
    if (uid.size() > 64) return "longer than 64 characters (" + std::to_string(uid.size()) + ")";
    std::size_t start = 0;
    for (std::size_t i = 0; i <= uid.size(); ++i) {
        if (i == uid.size() || uid[i] == '.') {
            const std::string_view component = uid.substr(start, i - start);
            if (component.empty()) return "empty component at " + std::to_string(start + 1);
            if (component.size() > 1 && component.front() == '0')
                return "component '" + std::string(component) + "' starts with 0";
            start = i + 1;
        } else if (uid[i] < '0' || uid[i] > '9') {
            char code[8];
            std::snprintf(code, sizeof code, "0x%02X", unsigned(static_cast<unsigned char>(uid[i])));
            return std::string("character ") + code + " at " + std::to_string(i + 1);
        }
    }
    return {};
}

}  // namespace scalestain
