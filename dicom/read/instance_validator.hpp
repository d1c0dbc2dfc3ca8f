// The intake check of a received VL Whole Slide Microscopy instance: what the pipeline needs of its IOD
// (dimensions, bits, photometric, tiling, frames against their pixel data), its encoding against the
// transfer syntax it came in, and its UIDs (PS3.5 9.1). Run before the success status of a C-STORE or a
// STOW-RS part, so that nothing the conversion would fail on, or misread, is acknowledged. The first
// problem found is returned as a typed reason; dicom/net/dimse_status.hpp maps its fault to a status.
// Pure (reads, never changes the input) and thread-safe.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>

#include "dicom/core/invalid_instance.hpp"

namespace scalestain {

// The largest frame (Rows, Columns) and total pixel matrix side read: beyond them one frame or one strip of
// a level would take gigabytes.
inline constexpr long kMaxFrameSide = 16384;
inline constexpr long kMaxTotalPixelMatrixSide = 1L << 19;  // 524288: a 75 mm slide at 0.14 um per pixel

// The problem of the Part 10 file at `path`, its transfer syntax that of its File Meta Information (the
// accepted one, for a received instance), or nullopt when it passes. A file DCMTK cannot parse is
// CannotUnderstand. Reads the attributes, not the pixel values. Throws only std::bad_alloc.
std::optional<InstanceProblem> validate_instance_file(const std::string& path);

// The same for a Part 10 file (or bare data set) held in memory: the fuzz target's entry point. Throws
// std::bad_alloc also when no in-memory file can be made.
std::optional<InstanceProblem> validate_instance_bytes(const std::uint8_t* data, std::size_t size);

// The size limits alone, for readers that take files without the full intake check (the CLI):
// IodViolation for a side below 1, Unsupported above the limits.
std::optional<InstanceProblem> check_image_size(long rows, long columns, long total_rows, long total_columns);

}  // namespace scalestain
