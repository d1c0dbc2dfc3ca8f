// How the pixel data of a transfer syntax is stored, which decides how FrameSource decodes a frame.
#pragma once

#include <string_view>

namespace scalestain {

enum class PixelEncoding {
    Native,        // Implicit/Explicit VR Little Endian, Deflated: raw samples, frame after frame
    JpegBaseline,  // 1.2.840.10008.1.2.4.50 (and .51, extended 8-bit)
    Jpeg2000,      // 1.2.840.10008.1.2.4.90 / .91
    Htj2k,         // 1.2.840.10008.1.2.4.201 / .202 / .203 (High-Throughput JPEG 2000, ISO 15444-15)
    JpegLs,        // 1.2.840.10008.1.2.4.80 / .81
    Rle,           // 1.2.840.10008.1.2.5
    Unsupported,
};

// The encoding of transfer syntax `uid`; Unsupported for anything not listed above. Thread-safe.
PixelEncoding transfer_syntax_kind(std::string_view uid) noexcept;

// The HTJ2K transfer syntaxes. DCMTK 3.6.7 knows none of them (DcmXfer calls them unknown): the code that
// writes, reads and negotiates them uses these strings, never DcmXfer (docs/conformance-statement.md).
inline constexpr const char* kHtj2kLosslessUid = "1.2.840.10008.1.2.4.201";
inline constexpr const char* kHtj2kLosslessRpclUid = "1.2.840.10008.1.2.4.202";
inline constexpr const char* kHtj2kUid = "1.2.840.10008.1.2.4.203";

}  // namespace scalestain
