// Still images of any supported format (PNG, JPEG, JPEG 2000) recognised by their first bytes, for inputs
// that arrive as plain files rather than as DICOM frames with a declared transfer syntax.
//
// Every function here is thread-safe.
#pragma once

#include <cstdint>
#include <span>
#include <string_view>

#include "pipeline/image.hpp"

namespace scalestain {

enum class ImageFormat { Png, Jpeg, Jpeg2000, Unknown };

// The format the bytes start with (JPEG 2000: a JP2 file or a J2K codestream). Never throws.
ImageFormat sniff_format(std::span<const std::uint8_t> bytes) noexcept;

// "png", "jpeg", "jpeg2000", "unknown".
std::string_view to_string(ImageFormat format) noexcept;

// Decodes any supported still image to 8-bit RGB with that format's decoder. Throws Error(Unsupported) for
// other formats, naming the format when it is a well-known one and showing the first bytes otherwise;
// Error(CorruptData) for empty input; and whatever the format's decoder throws.
RgbImage decode_rgb(std::span<const std::uint8_t> bytes);

}  // namespace scalestain
