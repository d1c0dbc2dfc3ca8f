#include "pipeline/base/storage_files.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string_view>
#include <vector>

#include "pipeline/base/sha256.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {

void throw_errno(const std::string& what, const std::string& path, int err) {
    throw Error(errno_code(err), what + " " + path + ": " + std::strerror(err));
}

namespace {

class Fd {
public:
    explicit Fd(int fd) : fd_(fd) {}
    ~Fd() {
        if (fd_ >= 0) ::close(fd_);
    }
    Fd(const Fd&) = delete;
    Fd& operator=(const Fd&) = delete;
    int get() const { return fd_; }

private:
    int fd_;
};

class Mapping {
public:
    Mapping(void* data, std::size_t size) : data_(data), size_(size) {}
    ~Mapping() {
        if (data_ != MAP_FAILED) ::munmap(data_, size_);
    }
    Mapping(const Mapping&) = delete;
    Mapping& operator=(const Mapping&) = delete;
    const char* data() const { return static_cast<const char*>(data_); }

private:
    void* data_;
    std::size_t size_;
};

std::string parent_of(const std::string& path) {
    const std::filesystem::path p(path);
    return p.has_parent_path() ? p.parent_path().string() : ".";
}

}  // namespace

void flush_path(const std::string& path) {
    Fd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
    if (fd.get() < 0) throw_errno("cannot open", path, errno);
    if (::fsync(fd.get()) != 0) throw_errno("cannot flush", path, errno);
}

void create_folders_durably(const std::string& folder) {
    // Collect the missing folders from the innermost outwards, then create them outermost first.
    std::vector<std::filesystem::path> missing;
    std::error_code ec;  // an unreadable parent shows up as a failing mkdir below, with its errno
    for (std::filesystem::path p(folder); !p.empty() && !std::filesystem::exists(p, ec); p = p.parent_path()) {
        missing.push_back(p);
        if (p == p.parent_path()) break;
    }
    for (auto it = missing.rbegin(); it != missing.rend(); ++it) {
        if (::mkdir(it->c_str(), 0755) != 0 && errno != EEXIST)
            throw_errno("cannot create folder", it->string(), errno);
        flush_path(it->has_parent_path() ? it->parent_path().string() : ".");
    }
}

void rename_durably(const std::string& from, const std::string& to) {
    if (::rename(from.c_str(), to.c_str()) != 0) throw_errno("cannot rename " + from + " to", to, errno);
    flush_path(parent_of(to));
}

std::uint64_t free_bytes(const std::string& path) {
    struct statvfs info {};
    if (::statvfs(path.c_str(), &info) != 0) throw_errno("cannot read free space of", path, errno);
    return std::uint64_t(info.f_bavail) * std::uint64_t(info.f_frsize);
}

FileDigest digest_file(const std::string& path) {
    Fd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
    if (fd.get() < 0) throw_errno("cannot open", path, errno);
    struct stat info {};
    if (::fstat(fd.get(), &info) != 0) throw_errno("cannot read the size of", path, errno);
    const auto size = std::size_t(info.st_size);
    if (size == 0) return {to_hex(sha256({})), 0};
    Mapping map(::mmap(nullptr, size, PROT_READ, MAP_PRIVATE, fd.get(), 0), size);
    if (map.data() == MAP_FAILED) throw_errno("cannot map", path, errno);
    ::madvise(const_cast<char*>(map.data()), size, MADV_SEQUENTIAL);
    return {to_hex(sha256(std::string_view(map.data(), size))), size};
}

}  // namespace scalestain
