#include "service/store/store_lock.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <system_error>

#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

// The holder's PID as written in the lock file, "" when it cannot be read.
std::string holder_of(int fd) {
    char buffer[32] = {};
    const ssize_t n = ::pread(fd, buffer, sizeof buffer - 1, 0);
    if (n <= 0) return {};
    std::string text(buffer, std::size_t(n));
    while (!text.empty() && (text.back() == '\n' || text.back() == ' ')) text.pop_back();
    return text;
}

}  // namespace

StoreLock::StoreLock(const std::string& root) : path_((std::filesystem::path(root) / kStoreLockFile).string()) {
    std::error_code ec;
    std::filesystem::create_directories(root, ec);
    if (ec) throw Error(errno_code(ec.value()), "cannot create storage folder " + root + ": " + ec.message());
    fd_ = ::open(path_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd_ < 0) {
        const int err = errno;
        throw Error(errno_code(err), "cannot open lock file " + path_ + ": " + std::strerror(err));
    }
    if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
        const int err = errno;
        const std::string holder = err == EWOULDBLOCK ? holder_of(fd_) : std::string();
        ::close(fd_);
        fd_ = -1;
        if (err == EWOULDBLOCK)
            throw Error(ErrorCode::Unavailable, "storage " + root + " is in use by process " +
                                                    (holder.empty() ? std::string("(unknown PID)") : holder) +
                                                    " (lock file " + path_ + ")");
        throw Error(errno_code(err), "cannot lock " + path_ + ": " + std::strerror(err));
    }
    const std::string pid = std::to_string(::getpid()) + "\n";
    if (::ftruncate(fd_, 0) != 0 || ::pwrite(fd_, pid.data(), pid.size(), 0) != ssize_t(pid.size())) {
        const int err = errno;
        ::close(fd_);
        fd_ = -1;
        throw Error(errno_code(err), "cannot write lock file " + path_ + ": " + std::strerror(err));
    }
}

StoreLock::~StoreLock() {
    if (fd_ >= 0) ::close(fd_);  // closing the descriptor releases the flock
}

long owner_pid_of_temp_name(const std::string& name) {
    std::size_t start = 0;
    while (start <= name.size()) {
        std::size_t end = name.find_first_of("-.", start);
        if (end == std::string::npos) end = name.size();
        const std::string field = name.substr(start, end - start);
        if (!field.empty() && field.size() <= 9 && field.find_first_not_of("0123456789") == std::string::npos)
            return std::stol(field);
        if (end == name.size() || name[end] == '.') break;  // the PID comes before any extension
        start = end + 1;
    }
    return 0;
}

bool process_alive(long pid) {
    if (pid <= 0) return false;
    // EPERM: it exists but belongs to someone else.
    return ::kill(pid_t(pid), 0) == 0 || errno == EPERM;
}

}  // namespace scalestain
