#include "dicom/read/jpeg_colour_rule.hpp"

#include <optional>

namespace scalestain {

JpegComponents jpeg_components_of(std::span<const std::uint8_t> jpeg, std::string_view photometric) noexcept {
    const JpegComponents from_header = photometric == "RGB" ? JpegComponents::Rgb : JpegComponents::YCbCr;
    if (jpeg.size() < 4 || jpeg[0] != 0xFF || jpeg[1] != 0xD8) return from_header;

    bool jfif = false;
    std::optional<JpegComponents> adobe;
    std::optional<JpegComponents> from_frame;
    std::size_t pos = 2;
    while (pos + 4 <= jpeg.size()) {
        if (jpeg[pos] != 0xFF) break;
        const std::uint8_t marker = jpeg[pos + 1];
        if (marker == 0xFF) {  // fill byte
            ++pos;
            continue;
        }
        const std::size_t length = std::size_t(jpeg[pos + 2]) << 8 | jpeg[pos + 3];
        const std::size_t body = pos + 4;
        if (length < 2 || pos + 2 + length > jpeg.size()) break;
        const auto segment = jpeg.subspan(body, length - 2);
        if (marker == 0xE0 && segment.size() >= 5 && segment[0] == 'J' && segment[1] == 'F' && segment[2] == 'I' &&
            segment[3] == 'F' && segment[4] == 0) {
            jfif = true;
        } else if (marker == 0xEE && segment.size() >= 12 && segment[0] == 'A' && segment[1] == 'd' &&
                   segment[2] == 'o' && segment[3] == 'b' && segment[4] == 'e') {
            adobe = segment[11] == 0 ? JpegComponents::Rgb : JpegComponents::YCbCr;
        } else if (marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC) {
            // Frame header: precision, height, width, component count, then (id, sampling, table) each.
            if (segment.size() >= 6 && segment[5] == 3 && segment.size() >= 6 + 9) {
                const auto c = segment.subspan(6);
                if (c[0] == 'R' && c[3] == 'G' && c[6] == 'B') from_frame = JpegComponents::Rgb;
                else if (c[1] != c[4] || c[1] != c[7]) from_frame = JpegComponents::YCbCr;
            }
            break;  // the markers that matter all precede the frame header
        } else if (marker == 0xDA) {
            break;
        }
        pos += 2 + length;
    }
    if (adobe) return *adobe;
    if (jfif) return JpegComponents::YCbCr;
    if (from_frame) return *from_frame;
    return from_header;
}

}  // namespace scalestain
