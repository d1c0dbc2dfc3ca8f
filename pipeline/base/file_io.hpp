// Whole-file reads and writes for the CLI and the daemon. pipeline/ never touches files; this is where
// bytes come from and go to.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace scalestain {

// Reads the whole file. Throws Error(NotFound) when it does not exist, Error(Io) when it cannot be read.
std::vector<std::uint8_t> read_file(const std::string& path);

// Writes `bytes` to `path` through a temporary file in the same folder, fsynced and renamed into place,
// so a reader never sees a half-written file. Throws Error(Io), or Error(ResourceExhausted) when the disk
// is full.
void write_file_atomic(const std::string& path, std::span<const std::uint8_t> bytes);

}  // namespace scalestain

namespace scalestain {

// Flushes a written file, then its folder, to disk. Throws Error(Io) naming the path.
void sync_file_and_folder(const std::string& path);

}  // namespace scalestain
