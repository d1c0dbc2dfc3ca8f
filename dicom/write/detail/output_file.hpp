// Internal to dicom/: the stdio files the instance writers append raw bytes to, closed by RAII, with write
// errors turned into scalestain::Error by errno_code (a full disk is Error(ResourceExhausted), a storage that
// refuses writes Error(Unavailable), anything else Error(Io)).
// As thread-safe as the FILE it is given.
#pragma once

#include <cstddef>
#include <cstdio>
#include <memory>
#include <string>

namespace scalestain {

struct FileCloser {
    void operator()(std::FILE* f) const noexcept { std::fclose(f); }
};
using File = std::unique_ptr<std::FILE, FileCloser>;

// Opens `path` with fopen `mode`. Throws Error(Io) naming the file and the reason when it cannot.
File open_file(const std::string& path, const char* mode);

// Writes `size` bytes of `data` to `file` (the one at `path`, named in errors). Throws Error(ResourceExhausted)
// when the disk or quota is full, Error(Io) for another failure.
void write_bytes(std::FILE* file, const void* data, std::size_t size, const std::string& path);

// Moves the file position of `file` to `offset` from its start. Throws Error(Io) when it cannot.
void seek_to(std::FILE* file, long long offset, const std::string& path);
// Moves the file position of `file` to its end and returns that position. Throws Error(Io) when it cannot.
long long seek_to_end(std::FILE* file, const std::string& path);

// Closes `file` (reset afterwards; nothing when it is already closed). Throws Error(Io) when buffered
// data cannot be written out.
void close_file(File& file, const std::string& path);

}  // namespace scalestain
