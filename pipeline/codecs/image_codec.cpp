#include "pipeline/codecs/image_codec.hpp"

#include <algorithm>
#include <cstdio>
#include <string>

#include "pipeline/codecs/codec_j2k.hpp"
#include "pipeline/codecs/codec_jpeg.hpp"
#include "pipeline/codecs/codec_png.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

bool starts_with(std::span<const std::uint8_t> bytes, std::string_view magic) {
    return bytes.size() >= magic.size() && std::equal(magic.begin(), magic.end(), bytes.begin(),
                                                      [](char m, std::uint8_t b) { return std::uint8_t(m) == b; });
}

// Formats people commonly hand in by mistake, so that the error names them.
std::string_view known_unsupported_format(std::span<const std::uint8_t> bytes) {
    if (starts_with(bytes, std::string_view("II*\0", 4)) || starts_with(bytes, std::string_view("MM\0*", 4)) ||
        starts_with(bytes, std::string_view("II+\0", 4)) || starts_with(bytes, std::string_view("MM\0+", 4))) {
        return "TIFF";
    }
    if (starts_with(bytes, "GIF8")) return "GIF";
    if (starts_with(bytes, "BM")) return "BMP";
    if (starts_with(bytes, "RIFF") && bytes.size() >= 12 && starts_with(bytes.subspan(8), "WEBP")) return "WebP";
    if (bytes.size() >= 132 && starts_with(bytes.subspan(128), "DICM")) return "DICOM";
    return {};
}

std::string first_bytes_in_hex(std::span<const std::uint8_t> bytes) {
    std::string hex;
    for (std::size_t i = 0; i < std::min<std::size_t>(bytes.size(), 8); ++i) {
        char byte[4];
        std::snprintf(byte, sizeof byte, i == 0 ? "%02X" : " %02X", bytes[i]);
        hex += byte;
    }
    return hex;
}

}  // namespace

ImageFormat sniff_format(std::span<const std::uint8_t> bytes) noexcept {
    if (starts_with(bytes, "\x89PNG\r\n\x1A\n")) return ImageFormat::Png;
    if (starts_with(bytes, "\xFF\xD8\xFF")) return ImageFormat::Jpeg;  // SOI, then the first marker
    if (detect_j2k_container(bytes) != J2kContainer::None) return ImageFormat::Jpeg2000;
    return ImageFormat::Unknown;
}

std::string_view to_string(ImageFormat format) noexcept {
    switch (format) {
        case ImageFormat::Png:
            return "png";
        case ImageFormat::Jpeg:
            return "jpeg";
        case ImageFormat::Jpeg2000:
            return "jpeg2000";
        case ImageFormat::Unknown:
            break;
    }
    return "unknown";
}

RgbImage decode_rgb(std::span<const std::uint8_t> bytes) {
    switch (sniff_format(bytes)) {
        case ImageFormat::Png:
            return decode_png_rgb(bytes);
        case ImageFormat::Jpeg:
            return decode_jpeg_rgb(bytes);
        case ImageFormat::Jpeg2000:
            return decode_j2k_rgb(bytes);
        case ImageFormat::Unknown:
            break;
    }
    if (bytes.empty()) throw Error(ErrorCode::CorruptData, "image: empty input");
    const std::string_view known = known_unsupported_format(bytes);
    if (!known.empty()) {
        throw Error(ErrorCode::Unsupported,
                    "image: " + std::string(known) + " is not supported (PNG, JPEG or JPEG 2000 are)");
    }
    throw Error(ErrorCode::Unsupported, "image: unknown format, first bytes " + first_bytes_in_hex(bytes) +
                                            " (PNG, JPEG or JPEG 2000 expected)");
}

}  // namespace scalestain
