#include <optional>

#include "dicom/read/detail/frame_decode.hpp"
#include "pipeline/codecs/codec_htj2k.hpp"
#include "pipeline/codecs/codec_j2k.hpp"

namespace scalestain {
namespace {

// The multiple-component transform flag of the COD marker of a raw codestream's main header; nullopt for
// JP2 files or when there is no COD before the first tile-part.
std::optional<bool> codestream_mct(std::span<const std::uint8_t> s) {
    if (s.size() < 4 || s[0] != 0xFF || s[1] != 0x4F) return std::nullopt;
    std::size_t pos = 2;
    while (pos + 4 <= s.size() && s[pos] == 0xFF) {
        const std::uint8_t marker = s[pos + 1];
        if (marker == 0x90) break;  // SOT: the main header is over
        const std::size_t length = std::size_t(s[pos + 2]) << 8 | s[pos + 3];
        // COD: Lcod(2) Scod(1) progression(1) layers(2) MCT(1)
        if (marker == 0x52 && length >= 7 && pos + 8 < s.size()) return s[pos + 8] != 0;
        pos += 2 + length;
    }
    return std::nullopt;
}

// With a component transform the decoder has produced RGB already (YBR_ICT / YBR_RCT). Without one, the
// components are what the header says: YCbCr for YBR_FULL, else RGB.
void place_decoded(RgbImage decoded, std::span<const std::uint8_t> codestream, std::string_view photometric,
                   RgbView out) {
    if ((photometric == "YBR_FULL" || photometric == "YBR_FULL_422") && codestream_mct(codestream) == false) {
        for (int y = 0; y < decoded.height(); ++y)
            for (int x = 0; x < decoded.width(); ++x) {
                Rgb8& p = decoded.at(x, y);
                p = ycbcr_to_rgb(p.r, p.g, p.b);
            }
    }
    copy_overlap(decoded.view(), out);
}

}  // namespace

void decode_j2k_frame(std::span<const std::uint8_t> codestream, std::string_view photometric, RgbView out) {
    place_decoded(decode_j2k_rgb(codestream), codestream, photometric, out);
}

void decode_htj2k_frame(std::span<const std::uint8_t> codestream, std::string_view photometric, RgbView out) {
    // The COD marker, and so codestream_mct, is laid out alike in both parts.
    place_decoded(is_htj2k_codestream(codestream) ? decode_htj2k_rgb(codestream) : decode_j2k_rgb(codestream),
                  codestream, photometric, out);
}

GrayImage decode_htj2k_gray_frame(std::span<const std::uint8_t> codestream) {
    return is_htj2k_codestream(codestream) ? decode_htj2k_gray(codestream) : decode_j2k_gray(codestream);
}

}  // namespace scalestain
