#include "service/common/audit.hpp"

#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <mutex>
#include <string>
#include <string_view>
#include <unistd.h>

#include "pipeline/base/error.hpp"
#include "service/common/log.hpp"

namespace scalestain {

namespace {

struct AuditState {
    std::mutex mutex;
    int fd = -1;  // the audit file; -1: the normal log
    std::string path;
    bool write_failed_logged = false;
};

AuditState& state() {
    static AuditState s;
    return s;
}

// `value` cut to kAuditValueMaxBytes, the cut moved back to the start of a UTF-8 character so that the
// line stays valid text.
std::string bounded(std::string_view value) {
    if (value.size() <= kAuditValueMaxBytes) return std::string(value);
    std::size_t cut = kAuditValueMaxBytes;
    while (cut > 0 && (static_cast<unsigned char>(value[cut]) & 0xC0) == 0x80) --cut;
    return std::string(value.substr(0, cut)) + "...(truncated, " + std::to_string(value.size()) + " bytes)";
}

}  // namespace

void configure_audit(const std::string& path) {
    int fd = -1;
    if (!path.empty()) {
        fd = ::open(path.c_str(), O_WRONLY | O_APPEND | O_CREAT | O_CLOEXEC, 0600);
        if (fd < 0) throw Error(ErrorCode::Io, "cannot open audit file " + path + ": " + std::strerror(errno));
    }
    auto& s = state();
    std::lock_guard lock(s.mutex);
    if (s.fd >= 0) ::close(s.fd);
    s.fd = fd;
    s.path = path;
    s.write_failed_logged = false;
}

void audit(const AuditEvent& e) noexcept {
    try {
        // Every value bounded here, whichever front end filled it in.
        const LogFields fields = {{"who", bounded(e.who.empty() ? std::string_view("anonymous") : e.who)},
                                  {"how", bounded(e.how)},
                                  {"study", bounded(e.study)},
                                  {"series", bounded(e.series)},
                                  {"client", bounded(e.client)},
                                  {"outcome", bounded(e.outcome)},
                                  {"detail", bounded(e.detail)}};
        auto& s = state();
        std::unique_lock lock(s.mutex);
        if (s.fd < 0) {
            lock.unlock();
            log_info("audit", fields);
            return;
        }
        // One write(2) per line on an O_APPEND descriptor: concurrent lines never interleave.
        const std::string line = format_log_event(LogLevel::Info, "audit", fields) + '\n';
        if (::write(s.fd, line.data(), line.size()) != ssize_t(line.size()) && !s.write_failed_logged) {
            s.write_failed_logged = true;
            log_error("audit_write_failed", {{"path", s.path}, {"error", std::strerror(errno)}});
        }
    } catch (...) {
        // An audit line is never worth failing the access it records.
    }
}

}  // namespace scalestain
