// The rule deciding RGB or YCbCr for a baseline JPEG frame, on hand-built marker sequences.
#include "dicom/read/jpeg_colour_rule.hpp"

#include <vector>

#include <gtest/gtest.h>

namespace scalestain {
namespace {

using Bytes = std::vector<std::uint8_t>;

const Bytes kSoi = {0xFF, 0xD8};
const Bytes kJfif = {0xFF, 0xE0, 0x00, 0x10, 'J', 'F', 'I', 'F', 0, 1, 1, 0, 0, 1, 0, 1, 0, 0};

// APP14 "Adobe": version(2) flags0(2) flags1(2) transform(1).
Bytes adobe(std::uint8_t transform) {
    return {0xFF, 0xEE, 0x00, 0x0E, 'A', 'd', 'o', 'b', 'e', 0, 100, 0, 0, 0, 0, transform};
}

// SOF0 of a 16 x 16, 3-component frame with the given ids and sampling factors (h << 4 | v).
Bytes sof(std::uint8_t id1, std::uint8_t s1, std::uint8_t id2, std::uint8_t s2, std::uint8_t id3, std::uint8_t s3) {
    return {0xFF, 0xC0, 0x00, 0x11, 8, 0, 16, 0, 16, 3, id1, s1, 0, id2, s2, 1, id3, s3, 1};
}

Bytes stream(std::initializer_list<Bytes> parts) {
    Bytes out;
    for (const Bytes& p : parts) out.insert(out.end(), p.begin(), p.end());
    return out;
}

TEST(JpegColourRule, AdobeTransformFlagDecides) {
    EXPECT_EQ(jpeg_components_of(stream({kSoi, adobe(0), sof(1, 0x22, 2, 0x11, 3, 0x11)}), "YBR_FULL_422"),
              JpegComponents::Rgb);
    EXPECT_EQ(jpeg_components_of(stream({kSoi, adobe(1), sof('R', 0x11, 'G', 0x11, 'B', 0x11)}), "RGB"),
              JpegComponents::YCbCr);
}

TEST(JpegColourRule, JfifMeansYCbCrWhateverTheLabel) {
    EXPECT_EQ(jpeg_components_of(stream({kSoi, kJfif, sof(1, 0x11, 2, 0x11, 3, 0x11)}), "RGB"), JpegComponents::YCbCr);
}

TEST(JpegColourRule, ComponentIdsRgbMeanRgb) {
    EXPECT_EQ(jpeg_components_of(stream({kSoi, sof('R', 0x11, 'G', 0x11, 'B', 0x11)}), "YBR_FULL_422"),
              JpegComponents::Rgb);
}

TEST(JpegColourRule, SubsampledChromaMeansYCbCr) {
    EXPECT_EQ(jpeg_components_of(stream({kSoi, sof(1, 0x21, 2, 0x11, 3, 0x11)}), "RGB"), JpegComponents::YCbCr);
}

TEST(JpegColourRule, WithoutEvidenceTheLabelDecides) {
    const Bytes plain = stream({kSoi, sof(1, 0x11, 2, 0x11, 3, 0x11)});
    EXPECT_EQ(jpeg_components_of(plain, "RGB"), JpegComponents::Rgb);
    EXPECT_EQ(jpeg_components_of(plain, "YBR_FULL_422"), JpegComponents::YCbCr);
    EXPECT_EQ(jpeg_components_of(Bytes{0x00, 0x01, 0x02}, "RGB"), JpegComponents::Rgb);
    EXPECT_EQ(jpeg_components_of(stream({kSoi, {0xFF, 0xE0, 0x00}}), "YBR_FULL"), JpegComponents::YCbCr);
}

}  // namespace
}  // namespace scalestain
