#include "pipeline/base/file_io.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "pipeline/base/error.hpp"
#include "pipeline/base/scoped_fd.hpp"
#include "pipeline/base/storage_files.hpp"

namespace scalestain {

std::vector<std::uint8_t> read_file(const std::string& path) {
    ScopedFd f{::open(path.c_str(), O_RDONLY | O_CLOEXEC)};
    if (f.fd < 0) throw_errno("cannot open", path, errno);
    std::vector<std::uint8_t> bytes;
    std::uint8_t chunk[1 << 16];
    for (;;) {
        const ssize_t n = ::read(f.fd, chunk, sizeof chunk);
        if (n < 0) {
            if (errno == EINTR) continue;
            throw_errno("cannot read", path, errno);
        }
        if (n == 0) break;
        bytes.insert(bytes.end(), chunk, chunk + n);
    }
    return bytes;
}

void write_file_atomic(const std::string& path, std::span<const std::uint8_t> bytes) {
    const std::filesystem::path target(path);
    const std::filesystem::path dir = target.has_parent_path() ? target.parent_path() : ".";
    // A hidden sibling, so the rename stays on one file system; mkostemp fills in the X's. (Formatted
    // with snprintf: GCC 12 warns falsely about std::string concatenation here, bug 105329.)
    const std::string dir_name = dir.string();
    const std::string file_name = target.filename().string();
    std::vector<char> templ(dir_name.size() + file_name.size() + 16);
    std::snprintf(templ.data(), templ.size(), "%s/.%s.XXXXXX", dir_name.c_str(), file_name.c_str());
    std::string tmp(templ.data());
    ScopedFd f{::mkostemp(tmp.data(), O_CLOEXEC)};
    if (f.fd < 0) throw_errno("cannot create a temporary file in", dir.string(), errno);
    auto fail = [&](const char* what) {
        const int err = errno;
        ::unlink(tmp.c_str());
        throw_errno(what, path, err);
    };
    std::size_t done = 0;
    while (done < bytes.size()) {
        const ssize_t n = ::write(f.fd, bytes.data() + done, bytes.size() - done);
        if (n < 0) {
            if (errno == EINTR) continue;
            fail("cannot write");
        }
        done += std::size_t(n);
    }
    if (::fchmod(f.fd, 0644) != 0) fail("cannot set permissions of");
    if (::fsync(f.fd) != 0) fail("cannot flush");
    if (::rename(tmp.c_str(), path.c_str()) != 0) fail("cannot rename into");
    // The rename is durable only once the folder itself is flushed.
    ScopedFd d{::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC)};
    if (d.fd >= 0) ::fsync(d.fd);
}

}  // namespace scalestain

namespace scalestain {

void sync_file_and_folder(const std::string& path) {
    flush_path(path);
    const std::filesystem::path p(path);
    flush_path(p.has_parent_path() ? p.parent_path().string() : ".");
}

}  // namespace scalestain
