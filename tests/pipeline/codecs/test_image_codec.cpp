#include "pipeline/codecs/image_codec.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "pipeline/codecs/codec_j2k.hpp"
#include "pipeline/codecs/codec_jpeg.hpp"
#include "pipeline/codecs/codec_png.hpp"
#include "pipeline/base/error.hpp"
#include "tests/pipeline/codec_test_support.hpp"

namespace scalestain {
namespace {

using codec_test::Bytes;

Bytes bytes_of(std::string_view text) { return Bytes(text.begin(), text.end()); }

RgbImage pattern(int w, int h) {
    RgbImage image(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) image.at(x, y) = {std::uint8_t(x * 20), std::uint8_t(y * 30), std::uint8_t(x + y)};
    return image;
}

std::string error_message(const Bytes& bytes, ErrorCode expected) {
    const test::ThrownError e = test::error_of([&] { decode_rgb(bytes); });
    EXPECT_EQ(e.code, expected) << e.message;
    return e.message;
}

TEST(ImageCodec, SniffsEachSupportedFormat) {
    const RgbImage image = pattern(8, 6);
    EXPECT_EQ(sniff_format(encode_png(image.view())), ImageFormat::Png);
    EXPECT_EQ(sniff_format(encode_jpeg(image.view())), ImageFormat::Jpeg);
    EXPECT_EQ(sniff_format(encode_j2k(image.view())), ImageFormat::Jpeg2000);
    const Bytes jp2_signature{0x00, 0x00, 0x00, 0x0C, 'j', 'P', ' ', ' ', 0x0D, 0x0A, 0x87, 0x0A, 0, 0};
    EXPECT_EQ(sniff_format(jp2_signature), ImageFormat::Jpeg2000);
}

TEST(ImageCodec, SniffsOtherBytesAsUnknown) {
    EXPECT_EQ(sniff_format({}), ImageFormat::Unknown);
    EXPECT_EQ(sniff_format(bytes_of("\x89PN")), ImageFormat::Unknown);  // a PNG signature cut short
    EXPECT_EQ(sniff_format(Bytes{0xFF, 0xD8}), ImageFormat::Unknown);   // SOI without a marker after it
    EXPECT_EQ(sniff_format(bytes_of("GIF89a......")), ImageFormat::Unknown);
    EXPECT_EQ(sniff_format(Bytes{0xFF, 0x4F, 0xFF, 0x52}), ImageFormat::Unknown);  // SOC without SIZ
}

TEST(ImageCodec, FormatNames) {
    EXPECT_EQ(to_string(ImageFormat::Png), "png");
    EXPECT_EQ(to_string(ImageFormat::Jpeg), "jpeg");
    EXPECT_EQ(to_string(ImageFormat::Jpeg2000), "jpeg2000");
    EXPECT_EQ(to_string(ImageFormat::Unknown), "unknown");
}

TEST(ImageCodec, DecodesEachFormatWithItsDecoder) {
    const RgbImage image = pattern(12, 7);
    EXPECT_EQ(decode_rgb(encode_png(image.view())), image);
    EXPECT_EQ(decode_rgb(encode_j2k(image.view())), image);
    const Bytes jpeg = encode_jpeg(image.view());
    EXPECT_EQ(decode_rgb(jpeg), decode_jpeg_rgb(jpeg));
    // Gray PNGs come out as RGB.
    const GrayImage gray(3, 3, 42);
    EXPECT_EQ(decode_rgb(encode_png(gray.view())).at(1, 1), (Rgb8{42, 42, 42}));
}

TEST(ImageCodec, UnknownFormatsAreUnsupportedAndNamed) {
    EXPECT_NE(error_message(bytes_of("GIF89a\x01\x00"), ErrorCode::Unsupported).find("GIF"), std::string::npos);
    EXPECT_NE(error_message(Bytes{'I', 'I', '*', 0, 8, 0, 0, 0}, ErrorCode::Unsupported).find("TIFF"),
              std::string::npos);
    EXPECT_NE(error_message(bytes_of("BM6\x10"), ErrorCode::Unsupported).find("BMP"), std::string::npos);
    const std::string message = error_message(Bytes{0x12, 0x34, 0xAB, 0xCD, 0x00}, ErrorCode::Unsupported);
    EXPECT_NE(message.find("12 34 AB CD 00"), std::string::npos) << message;
    error_message({}, ErrorCode::CorruptData);
}

TEST(ImageCodec, BrokenSupportedFilesAreCorrupt) {
    Bytes png = encode_png(pattern(30, 30).view());
    png.resize(png.size() / 2);
    error_message(png, ErrorCode::CorruptData);
    error_message(Bytes{0xFF, 0xD8, 0xFF, 0xE0, 0x00}, ErrorCode::CorruptData);
    error_message(Bytes{0xFF, 0x4F, 0xFF, 0x51, 0x00, 0x00}, ErrorCode::CorruptData);
}

TEST(ImageCodec, DecodesTheRealIhcPng) {
    const auto path = codec_test::shared_data("ihc/skimage_ihc.png");
    if (!std::filesystem::exists(path)) GTEST_SKIP() << "shared data absent: " << path;
    const RgbImage image = decode_rgb(codec_test::read_file(path));
    EXPECT_EQ(image.width(), 512);
    EXPECT_EQ(image.at(0, 0), (Rgb8{156, 118, 81}));  // as Pillow reads it
}

}  // namespace
}  // namespace scalestain
