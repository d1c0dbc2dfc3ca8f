#include "service/common/access_tokens.hpp"

#include <cctype>
#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <set>
#include <sstream>
#include <unistd.h>

#include "pipeline/base/error.hpp"
#include "pipeline/base/file_io.hpp"
#include "pipeline/base/random_bytes.hpp"

namespace scalestain {

namespace {

constexpr std::string_view kHashPrefix = "sha256:";
constexpr std::string_view kSubjectPrefix = "subject:";

std::string_view trim(std::string_view s) {
    while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
    while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
    return s;
}

bool valid_name(std::string_view name) {
    if (name.empty() || name.size() > 64) return false;
    for (const char c : name)
        if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-')) return false;
    return true;
}

int hex_value(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    return -1;
}

bool parse_hash(std::string_view text, Sha256Digest& out) {
    if (text.substr(0, kHashPrefix.size()) != kHashPrefix) return false;
    text.remove_prefix(kHashPrefix.size());
    if (text.size() != 2 * out.size()) return false;
    for (std::size_t i = 0; i < out.size(); ++i) {
        const int hi = hex_value(text[2 * i]), lo = hex_value(text[2 * i + 1]);
        if (hi < 0 || lo < 0) return false;
        out[i] = std::uint8_t(hi * 16 + lo);
    }
    return true;
}

// Differences OR-ed together over the whole digest: no early exit.
bool digests_equal(const Sha256Digest& a, const Sha256Digest& b) noexcept {
    std::uint8_t diff = 0;
    for (std::size_t i = 0; i < a.size(); ++i) diff |= std::uint8_t(a[i] ^ b[i]);
    return diff == 0;
}

}  // namespace

std::string_view to_string(AccessRole role) noexcept {
    switch (role) {
        case AccessRole::Ops:
            return "ops";
        case AccessRole::Viewer:
            return "viewer";
        case AccessRole::Ingest:
            return "ingest";
    }
    return "viewer";
}

AccessRole access_role_from_string(std::string_view name) {
    for (const AccessRole r : {AccessRole::Ops, AccessRole::Viewer, AccessRole::Ingest})
        if (to_string(r) == name) return r;
    throw Error(ErrorCode::InvalidArgument, "unknown role '" + std::string(name) + "' (ops, viewer, ingest)");
}

std::vector<AccessToken> parse_token_file(std::string_view text, std::string_view origin) {
    std::vector<AccessToken> tokens;
    std::set<std::string> names, subjects;
    std::istringstream in{std::string(text)};
    std::string line;
    for (int number = 1; std::getline(in, line); ++number) {
        const auto where = [&] { return std::string(origin) + ":" + std::to_string(number) + ": "; };
        std::istringstream words(line);
        std::string name, role;
        if (!(words >> name) || name.front() == '#') continue;
        // The credential is the rest of the line: a subject may hold spaces.
        std::string rest;
        if (words >> role) std::getline(words, rest);
        const std::string_view credential = trim(rest);
        const bool is_subject = credential.substr(0, kSubjectPrefix.size()) == kSubjectPrefix;
        if (role.empty() || credential.empty() ||
            (!is_subject && credential.find_first_of(" \t") != std::string_view::npos))
            throw Error(ErrorCode::InvalidArgument, where() + "expected NAME ROLE sha256:HEX or NAME ROLE subject:DN");
        if (!valid_name(name))
            throw Error(ErrorCode::InvalidArgument,
                        where() + "token name '" + name + "' has characters outside [A-Za-z0-9._-]");
        AccessToken t;
        t.name = name;
        try {
            t.role = access_role_from_string(role);
        } catch (const Error& e) {
            throw Error(ErrorCode::InvalidArgument, where() + e.what());
        }
        if (is_subject) {
            t.subject = std::string(trim(credential.substr(kSubjectPrefix.size())));
            if (t.subject.empty())
                throw Error(ErrorCode::InvalidArgument, where() + "expected a certificate subject after subject:");
            if (!subjects.insert(t.subject).second)
                throw Error(ErrorCode::InvalidArgument, where() + "subject '" + t.subject + "' is given twice");
        } else if (!parse_hash(credential, t.hash)) {
            throw Error(ErrorCode::InvalidArgument, where() + "expected sha256: and 64 lower-case hex digits");
        }
        if (!names.insert(name).second)
            throw Error(ErrorCode::InvalidArgument, where() + "token name '" + name + "' is given twice");
        tokens.push_back(std::move(t));
    }
    return tokens;
}

std::vector<AccessToken> read_token_file(const std::string& path) {
    const std::vector<std::uint8_t> bytes = read_file(path);
    return parse_token_file(std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()), path);
}

std::string generate_token() {
    static constexpr char kHex[] = "0123456789abcdef";
    const std::string bytes = random_bytes(32);
    std::string out;
    for (const unsigned char c : bytes) {
        out += kHex[c >> 4];
        out += kHex[c & 15];
    }
    return out;
}

std::string token_file_line(std::string_view name, AccessRole role, std::string_view token) {
    if (!valid_name(name))
        throw Error(ErrorCode::InvalidArgument,
                    "token name '" + std::string(name) + "' must be 1 to 64 of [A-Za-z0-9._-]");
    return std::string(name) + " " + std::string(to_string(role)) + " " + std::string(kHashPrefix) +
           to_hex(sha256(token));
}

std::string certificate_file_line(std::string_view name, AccessRole role, std::string_view subject) {
    if (!valid_name(name))
        throw Error(ErrorCode::InvalidArgument,
                    "certificate name '" + std::string(name) + "' must be 1 to 64 of [A-Za-z0-9._-]");
    subject = trim(subject);
    if (subject.empty() || subject.find('\n') != std::string_view::npos)
        throw Error(ErrorCode::InvalidArgument, "a certificate subject must be one non-empty line");
    return std::string(name) + " " + std::string(to_string(role)) + " " + std::string(kSubjectPrefix) +
           std::string(subject);
}

void append_token_line(const std::string& path, const std::string& line) {
    const int fd = ::open(path.c_str(), O_WRONLY | O_APPEND | O_CREAT | O_CLOEXEC, 0600);
    if (fd < 0) throw Error(ErrorCode::Io, "cannot open token file " + path + ": " + std::strerror(errno));
    const std::string text = line + "\n";
    const bool ok = ::write(fd, text.data(), text.size()) == ssize_t(text.size()) && ::fsync(fd) == 0;
    const int err = errno;
    ::close(fd);
    if (!ok) throw Error(ErrorCode::Io, "cannot write token file " + path + ": " + std::strerror(err));
}

const AccessToken* find_token(const std::vector<AccessToken>& tokens, std::string_view presented) {
    const Sha256Digest digest = sha256(presented);
    const AccessToken* found = nullptr;
    for (const AccessToken& t : tokens)
        if (digests_equal(t.hash, digest) && t.subject.empty() && !found) found = &t;
    return found;
}

const AccessToken* find_certificate(const std::vector<AccessToken>& tokens, std::string_view subject) {
    if (subject.empty()) return nullptr;
    for (const AccessToken& t : tokens)
        if (t.subject == subject) return &t;
    return nullptr;
}

}  // namespace scalestain
