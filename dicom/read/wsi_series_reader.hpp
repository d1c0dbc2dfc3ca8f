// Finds VL Whole Slide Microscopy instances among files and folders and describes them as series of
// pyramid levels (wsi_level.hpp). Only the attributes before Pixel Data are read: scanning a folder of
// gigabyte slides costs a few kilobytes per file.
#pragma once

#include <string>
#include <vector>

#include "dicom/core/wsi_level.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {

struct ScanOptions {
    // Optical Path Identifier to keep when a level has several; "" keeps the first one.
    std::string optical_path;
    // Focal plane to keep (0-based, planes ordered by Z offset) when a level has several.
    int focal_plane = 0;
};

// A file that was skipped, and why. `message` names the file ("FILE: reason" or "FILE is ...").
struct ScanProblem {
    std::string path;
    ErrorCode code = ErrorCode::CorruptData;
    std::string message;
};

struct ScanResult {
    std::vector<WsiSeries> series;      // in order of first appearance (paths sorted within folders)
    std::vector<ScanProblem> problems;  // unreadable, unsupported or duplicate files; the rest went on
};

// Scans files and folders (folders recursively, files sorted by path) and groups every VL WSI instance
// by Series Instance UID into levels. A file that cannot be used becomes a ScanProblem; the scan goes
// on. Throws Error(NotFound) only when a named path does not exist at all.
// Thread-safe (no shared state besides DCMTK's once-only codec registration).
ScanResult scan_paths(const std::vector<std::string>& files_or_folders, const ScanOptions& options = {});

// The one series found in `files_or_folders` (problems with other files are dropped: use scan_paths to
// see them). Throws, when no series was found, the first problem as an Error (same code and message) or
// Error(NotFound) if there was none; Error(InvalidArgument) when there are several series; and
// Error(Unsupported) when the series has no VOLUME level. Thread-safe.
WsiSeries read_single_series(const std::vector<std::string>& files_or_folders, const ScanOptions& options = {});

}  // namespace scalestain
