// A strict JSON (RFC 8259) well-formedness check for tests of answers that must stay valid JSON whatever
// the request was: one value, nothing after it, strings without raw control characters.
#pragma once

#include <cctype>
#include <cstring>
#include <string>
#include <string_view>

namespace scalestain::test {

class JsonChecker {
public:
    explicit JsonChecker(std::string_view text) : s_(text) {}

    // True when the whole text is one JSON value (surrounding white space allowed).
    bool valid() {
        space();
        if (!value(0)) return false;
        space();
        return at_ == s_.size();
    }

private:
    bool value(int depth) {
        if (depth > 256 || at_ >= s_.size()) return false;
        switch (s_[at_]) {
            case '{':
                return object(depth);
            case '[':
                return array(depth);
            case '"':
                return string();
            case 't':
                return word("true");
            case 'f':
                return word("false");
            case 'n':
                return word("null");
            default:
                return number();
        }
    }

    bool object(int depth) {
        ++at_;
        space();
        if (peek('}')) return ++at_, true;
        for (;;) {
            space();
            if (!peek('"') || !string()) return false;
            space();
            if (!peek(':')) return false;
            ++at_;
            space();
            if (!value(depth + 1)) return false;
            space();
            if (peek('}')) return ++at_, true;
            if (!peek(',')) return false;
            ++at_;
        }
    }

    bool array(int depth) {
        ++at_;
        space();
        if (peek(']')) return ++at_, true;
        for (;;) {
            space();
            if (!value(depth + 1)) return false;
            space();
            if (peek(']')) return ++at_, true;
            if (!peek(',')) return false;
            ++at_;
        }
    }

    bool string() {
        ++at_;
        while (at_ < s_.size()) {
            const unsigned char c = static_cast<unsigned char>(s_[at_++]);
            if (c == '"') return true;
            if (c < 0x20) return false;
            if (c != '\\') continue;
            if (at_ >= s_.size()) return false;
            const char e = s_[at_++];
            if (e == 'u') {
                for (int i = 0; i < 4; ++i)
                    if (at_ >= s_.size() || !std::isxdigit(static_cast<unsigned char>(s_[at_++]))) return false;
            } else if (!std::strchr("\"\\/bfnrt", e)) {
                return false;
            }
        }
        return false;
    }

    bool number() {
        const std::size_t start = at_;
        if (peek('-')) ++at_;
        if (peek('0')) ++at_;
        else if (!digits()) return false;
        if (peek('.') && (++at_, !digits())) return false;
        if (peek('e') || peek('E')) {
            ++at_;
            if (peek('+') || peek('-')) ++at_;
            if (!digits()) return false;
        }
        return at_ > start;
    }

    bool digits() {
        const std::size_t start = at_;
        while (at_ < s_.size() && std::isdigit(static_cast<unsigned char>(s_[at_]))) ++at_;
        return at_ > start;
    }

    bool word(const char* w) {
        const std::size_t n = std::strlen(w);
        if (s_.substr(at_, n) != w) return false;
        at_ += n;
        return true;
    }

    bool peek(char c) const { return at_ < s_.size() && s_[at_] == c; }
    void space() {
        while (at_ < s_.size() && std::strchr(" \t\r\n", s_[at_]) && s_[at_]) ++at_;
    }

    std::string_view s_;
    std::size_t at_ = 0;
};

inline bool valid_json(std::string_view text) { return JsonChecker(text).valid(); }

}  // namespace scalestain::test
