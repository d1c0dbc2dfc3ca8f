// File-system steps of the durable store: flushing, durable folder creation and renames, free space, and
// content digests. Every function is thread-safe (no shared state) and throws scalestain::Error naming
// the path, with errno_code's code (pipeline/base/error.hpp): ResourceExhausted for a full disk, Unavailable for a
// storage that refuses writes, NotFound for ENOENT, Io otherwise.
#pragma once

#include <cstdint>
#include <string>

namespace scalestain {

// Throws the Error for a failed system call on `path`: "WHAT PATH: strerror(err)", with the code above.
[[noreturn]] void throw_errno(const std::string& what, const std::string& path, int err);

// Flushes a file or a folder (its entries) to disk.
void flush_path(const std::string& path);

// Creates `folder` and any missing parents, flushing the parent of each folder it creates, so the new
// folders survive a power loss. Does nothing for an existing folder.
void create_folders_durably(const std::string& folder);

// Renames `from` to `to` (replacing `to`), then flushes the folder of `to`. Both must be on one file
// system (EXDEV is Error(Io)).
void rename_durably(const std::string& from, const std::string& to);

// Bytes available to an unprivileged writer on the file system holding `path` (statvfs f_bavail).
std::uint64_t free_bytes(const std::string& path);

struct FileDigest {
    std::string sha256;  // 64 lower-case hexadecimal digits
    std::uint64_t size = 0;
};

// SHA-256 and size of the file's contents (read through a memory map, so a large slide is not copied).
FileDigest digest_file(const std::string& path);

}  // namespace scalestain
