// Internal to dicom/ (includes DCMTK): the lossy compression a source instance went through, for the
// General Image attributes of instances derived from it. "Lossy once, lossy forever" (PS3.3 C.7.6.1.1.5):
// a derived instance keeps Lossy Image Compression 01 and lists the source's compression steps, each with
// its method (0028,2114) and its ratio (0028,2112), in corresponding value order, before its own.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcitem.h>

namespace scalestain {

struct LossyHistory {
    bool lossy = false;
    std::vector<std::string> methods;  // Defined Terms of Lossy Image Compression Method
    std::vector<std::string> ratios;   // DS texts, one per method when both are known
};

// Lossy Image Compression Method of the compression a transfer syntax implies: ISO_10918_1 (JPEG baseline
// and extended), ISO_14495_1 (JPEG-LS near-lossless), ISO_15444_1 (JPEG 2000), ISO_15444_15 (HTJ2K);
// empty for native, lossless-only and unknown syntaxes. Never throws.
std::string_view lossy_method_of_transfer_syntax(std::string_view uid) noexcept;

// What `source` (stored with transfer syntax `transfer_syntax_uid` in a file of `file_bytes` bytes) says
// about its lossy compression, completed where it is silent: a source is lossy when Lossy Image Compression
// is 01 or its transfer syntax is JPEG baseline or extended (always lossy). A missing method is the one
// the transfer syntax implies; a missing ratio of a file stored in such a syntax is estimated as the
// uncompressed size of its frames (Rows x Columns x Samples per Pixel x bytes per sample x Number of
// Frames) over the file size, which counts the header with the pixels and so slightly understates it. A value is added
// only where the other attribute has at most one value, so that the two lists stay in step. Never throws.
LossyHistory source_lossy_history(DcmItem& source, std::string_view transfer_syntax_uid, std::uint64_t file_bytes);

}  // namespace scalestain
