// How the pixel data of a transfer syntax is stored, which decides how FrameSource decodes a frame.
#pragma once

#include <string_view>

namespace scalestain {

enum class PixelEncoding {
    Native,        // Implicit/Explicit VR Little Endian, Deflated: raw samples, frame after frame
    JpegBaseline,  // 1.2.840.10008.1.2.4.50 (and .51, extended 8-bit)
    Jpeg2000,      // 1.2.840.10008.1.2.4.90 / .91
    JpegLs,        // 1.2.840.10008.1.2.4.80 / .81
    Rle,           // 1.2.840.10008.1.2.5
    Unsupported,
};

// The encoding of transfer syntax `uid`; Unsupported for anything not listed above. Thread-safe.
PixelEncoding transfer_syntax_kind(std::string_view uid) noexcept;

}  // namespace scalestain
