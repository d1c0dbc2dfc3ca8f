// Where a stored file's data set starts, and whether two files hold the same data set: the File Meta
// Information of a Part 10 file is written by whoever wrote the file (this node's receiver for a C-STORE,
// the client for a STOW-RS part), so the same instance sent both ways differs in its first bytes only.
// Pure byte reading (no DICOM parser); thread-safe.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

namespace scalestain {

// Offset of the data set in a file that begins with `head`: after the 128-byte preamble, "DICM" and the
// File Meta Information group (0002,xxxx, Explicit VR Little Endian, PS3.10 7.1), found by its Group
// Length (0002,0000) or else by walking its elements; 0 when `head` does not begin that way (a bare data
// set, or a meta group longer than `head`).
std::uint64_t data_set_offset(std::string_view head);

// Whether the files at `a` and `b` hold the same bytes from their data set offsets on. Throws Error(Io)
// (NotFound for a missing file) when one cannot be read.
bool same_data_set(const std::string& a, const std::string& b);

}  // namespace scalestain
