#include "pipeline/codecs/codec_png.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <source_location>
#include <string>
#include <utility>
#include <vector>

#include "pipeline/base/error.hpp"
#include "tests/pipeline/codec_test_support.hpp"

namespace scalestain {
namespace {

using codec_test::Bytes;
using codec_test::random_gray;
using codec_test::random_rgb;

// --- A minimal PNG writer, independent of libpng: stored (uncompressed) deflate blocks, so the pixel bytes
// in a test are exactly the ones the decoder sees.

std::uint32_t crc32(const std::uint8_t* data, std::size_t size, std::uint32_t crc = 0) {
    crc = ~crc;
    for (std::size_t i = 0; i < size; ++i) {
        crc ^= data[i];
        for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
    }
    return ~crc;
}

void put_u32(Bytes& out, std::uint32_t v) {
    for (int shift = 24; shift >= 0; shift -= 8) out.push_back(std::uint8_t(v >> shift));
}

void put_chunk(Bytes& out, const char* type, const Bytes& payload) {
    put_u32(out, std::uint32_t(payload.size()));
    Bytes typed(type, type + 4);
    typed.insert(typed.end(), payload.begin(), payload.end());
    out.insert(out.end(), typed.begin(), typed.end());
    put_u32(out, crc32(typed.data(), typed.size()));
}

Bytes zlib_stored(const Bytes& raw) {
    Bytes z{0x78, 0x01};
    std::size_t offset = 0;
    do {
        const std::size_t n = std::min<std::size_t>(65535, raw.size() - offset);
        const bool last = offset + n == raw.size();
        z.push_back(last ? 1 : 0);
        z.push_back(std::uint8_t(n));
        z.push_back(std::uint8_t(n >> 8));
        z.push_back(std::uint8_t(~n));
        z.push_back(std::uint8_t(~n >> 8));
        z.insert(z.end(), raw.begin() + std::ptrdiff_t(offset), raw.begin() + std::ptrdiff_t(offset + n));
        offset += n;
    } while (offset < raw.size());
    std::uint32_t a = 1, b = 0;
    for (std::uint8_t byte : raw) {
        a = (a + byte) % 65521;
        b = (b + a) % 65521;
    }
    put_u32(z, (b << 16) | a);
    return z;
}

// `rows` holds each scanline's bytes without the filter byte (filter 0 is prepended here).
Bytes make_png(int width, int height, int bit_depth, int colour_type, const std::vector<Bytes>& rows,
               const std::vector<std::pair<const char*, Bytes>>& extra_chunks = {}) {
    Bytes png{0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
    Bytes ihdr;
    put_u32(ihdr, std::uint32_t(width));
    put_u32(ihdr, std::uint32_t(height));
    ihdr.insert(ihdr.end(), {std::uint8_t(bit_depth), std::uint8_t(colour_type), 0, 0, 0});
    put_chunk(png, "IHDR", ihdr);
    for (const auto& [type, payload] : extra_chunks) put_chunk(png, type, payload);
    Bytes raw;
    for (const Bytes& row : rows) {
        raw.push_back(0);
        raw.insert(raw.end(), row.begin(), row.end());
    }
    put_chunk(png, "IDAT", zlib_stored(raw));
    put_chunk(png, "IEND", {});
    return png;
}

constexpr codec_test::ErrorsOf expect_error{"PNG: "};

// --- Round trips

class PngRoundTrip : public ::testing::TestWithParam<std::pair<int, int>> {};

TEST_P(PngRoundTrip, GrayIsExactAtEveryLevel) {
    const auto [w, h] = GetParam();
    const GrayImage original = random_gray(w, h, unsigned(w * 1000 + h));
    for (int level : {0, 1, kPngDefaultCompressionLevel, 9}) {
        EXPECT_EQ(decode_png_gray(encode_png(original.view(), level)), original) << "level " << level;
    }
}

TEST_P(PngRoundTrip, RgbIsExact) {
    const auto [w, h] = GetParam();
    const RgbImage original = random_rgb(w, h, unsigned(w * 7 + h));
    EXPECT_EQ(decode_png_rgb(encode_png(original.view())), original);
}

INSTANTIATE_TEST_SUITE_P(Sizes, PngRoundTrip,
                         ::testing::Values(std::pair{1, 1}, std::pair{3, 5}, std::pair{257, 129}, std::pair{1, 300}));

TEST(PngEncode, HonoursTheStrideOfASubView) {
    const RgbImage big = random_rgb(40, 30, 1);
    const ConstRgbView window = big.view().sub(7, 5, 11, 13);
    const RgbImage decoded = decode_png_rgb(encode_png(window));
    ASSERT_EQ(decoded.width(), 11);
    ASSERT_EQ(decoded.height(), 13);
    for (int y = 0; y < 13; ++y)
        for (int x = 0; x < 11; ++x) ASSERT_EQ(decoded.at(x, y), big.at(x + 7, y + 5));
}

TEST(PngEncode, FlatMapsCompressWell) {
    GrayImage map(256, 256, 0);
    for (int y = 64; y < 128; ++y)
        for (int x = 32; x < 96; ++x) map.at(x, y) = 200;
    EXPECT_LT(encode_png(map.view()).size(), 1000u);
}

TEST(PngEncode, RejectsBadArguments) {
    const GrayImage image(4, 4);
    expect_error(ErrorCode::InvalidArgument, [&] { encode_png(image.view(), 10); });
    expect_error(ErrorCode::InvalidArgument, [&] { encode_png(image.view(), -1); });
    expect_error(ErrorCode::InvalidArgument, [&] { encode_png(GrayImage().view()); });
}

TEST(PngEncode, WritesSignatureAndHeader) {
    // The encoder's output starts with the signature and an IHDR naming the size, depth 8 and colour type.
    const Bytes png = encode_png(random_rgb(5, 3, 2).view());
    ASSERT_GT(png.size(), 33u);
    EXPECT_EQ(Bytes(png.begin(), png.begin() + 8), (Bytes{0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'}));
    EXPECT_EQ(std::string(png.begin() + 12, png.begin() + 16), "IHDR");
    EXPECT_EQ(png[19], 5);  // width, low byte
    EXPECT_EQ(png[23], 3);  // height, low byte
    EXPECT_EQ(png[24], 8);  // bit depth
    EXPECT_EQ(png[25], 2);  // colour type RGB
}

// --- Decoding of the forms libpng must convert (hand-made files, hand-computed values)

TEST(PngDecode, SixteenBitGrayIsRoundedTo8Bits) {
    // 0x1234 * 255 / 65535 = 18.13; 0x8080 -> 128.5 -> 128 (libpng rounds (v * 255 + 32895) >> 16).
    const Bytes png = make_png(4, 1, 16, 0, {{0x00, 0x00, 0xFF, 0xFF, 0x12, 0x34, 0x80, 0x80}});
    const GrayImage gray = decode_png_gray(png);
    ASSERT_EQ(gray.width(), 4);
    EXPECT_EQ(gray.at(0, 0), 0);
    EXPECT_EQ(gray.at(1, 0), 255);
    EXPECT_EQ(gray.at(2, 0), 18);
    EXPECT_EQ(gray.at(3, 0), 128);
    const RgbImage rgb = decode_png_rgb(png);
    EXPECT_EQ(rgb.at(2, 0), (Rgb8{18, 18, 18}));
}

TEST(PngDecode, OneBitGrayExpandsToBlackAndWhite) {
    const GrayImage gray = decode_png_gray(make_png(10, 1, 1, 0, {{0b10100000, 0b01000000}}));
    const std::array<std::uint8_t, 10> expected{255, 0, 255, 0, 0, 0, 0, 0, 0, 255};
    for (int x = 0; x < 10; ++x) EXPECT_EQ(gray.at(x, 0), expected[std::size_t(x)]) << x;
}

TEST(PngDecode, PaletteIsExpanded) {
    const Bytes plte{10, 20, 30, 200, 100, 50, 255, 255, 255};
    // 2-bit indices 0, 1, 2, 1 in one byte.
    const Bytes png = make_png(4, 1, 2, 3, {{0b00011001}}, {{"PLTE", plte}});
    const RgbImage rgb = decode_png_rgb(png);
    EXPECT_EQ(rgb.at(0, 0), (Rgb8{10, 20, 30}));
    EXPECT_EQ(rgb.at(1, 0), (Rgb8{200, 100, 50}));
    EXPECT_EQ(rgb.at(2, 0), (Rgb8{255, 255, 255}));
    EXPECT_EQ(rgb.at(3, 0), (Rgb8{200, 100, 50}));
}

TEST(PngDecode, PaletteTransparencyIsCompositedOnWhite) {
    const Bytes plte{0, 0, 0, 100, 0, 0};
    const Bytes trns{0, 255};  // entry 0 fully transparent, entry 1 opaque
    const RgbImage rgb = decode_png_rgb(make_png(2, 1, 8, 3, {{0, 1}}, {{"PLTE", plte}, {"tRNS", trns}}));
    EXPECT_EQ(rgb.at(0, 0), (Rgb8{255, 255, 255}));
    EXPECT_EQ(rgb.at(1, 0), (Rgb8{100, 0, 0}));
}

TEST(PngDecode, RgbaIsCompositedOnWhite) {
    // round((c * a + 255 * (255 - a)) / 255) with a = 51: 200 -> 244.5, 0 -> 204, 50 -> 214.5 (ties down:
    // (x + 127) / 255 rounds x.5 down).
    const Bytes png = make_png(3, 1, 8, 6, {{200, 0, 50, 51, 1, 2, 3, 0, 9, 8, 7, 255}});
    const RgbImage rgb = decode_png_rgb(png);
    EXPECT_EQ(rgb.at(0, 0), (Rgb8{244, 204, 214}));
    EXPECT_EQ(rgb.at(1, 0), (Rgb8{255, 255, 255}));
    EXPECT_EQ(rgb.at(2, 0), (Rgb8{9, 8, 7}));
}

TEST(PngDecode, GrayAlphaIsCompositedOnWhite) {
    const Bytes png = make_png(3, 1, 8, 4, {{100, 0, 100, 255, 0, 128}});
    const GrayImage gray = decode_png_gray(png);
    EXPECT_EQ(gray.at(0, 0), 255);
    EXPECT_EQ(gray.at(1, 0), 100);
    EXPECT_EQ(gray.at(2, 0), 127);  // (0 + 255 * 127 + 127) / 255
    EXPECT_EQ(decode_png_rgb(png).at(2, 0), (Rgb8{127, 127, 127}));
}

TEST(PngDecode, ColourToGrayUsesLuminanceWeights) {
    // libpng's default weights 6968, 23434, 2366 (of 32768): gray stays gray, pure primaries give
    // 255 * weight / 32768 = 54.2, 182.4, 18.4.
    const Bytes png = make_png(4, 1, 8, 2, {{77, 77, 77, 255, 0, 0, 0, 255, 0, 0, 0, 255}});
    const GrayImage gray = decode_png_gray(png);
    EXPECT_EQ(gray.at(0, 0), 77);
    EXPECT_NEAR(gray.at(1, 0), 54, 1);
    EXPECT_NEAR(gray.at(2, 0), 182, 1);
    EXPECT_NEAR(gray.at(3, 0), 18, 1);
}

// --- Corrupt input

TEST(PngDecode, CorruptInputThrowsCorruptData) {
    const Bytes good = encode_png(random_gray(64, 64, 3).view());
    expect_error(ErrorCode::CorruptData, [] { decode_png_gray({}); });
    expect_error(ErrorCode::CorruptData, [&] { decode_png_gray(std::span(good).first(8)); });
    expect_error(ErrorCode::CorruptData, [&] { decode_png_rgb(std::span(good).first(good.size() / 2)); });
    expect_error(ErrorCode::CorruptData, [&] { decode_png_rgb(std::span(good).first(good.size() - 5)); });

    std::mt19937 rng(4);
    Bytes noise(4096);
    for (auto& b : noise) b = std::uint8_t(rng());
    expect_error(ErrorCode::CorruptData, [&] { decode_png_rgb(noise); });
    // A valid signature followed by noise.
    std::copy(good.begin(), good.begin() + 8, noise.begin());
    expect_error(ErrorCode::CorruptData, [&] { decode_png_rgb(noise); });

    Bytes flipped = good;
    flipped[good.size() / 2] ^= 0x55;  // inside IDAT: its CRC no longer matches
    expect_error(ErrorCode::CorruptData, [&] { decode_png_gray(flipped); });
}

TEST(PngDecode, TooShortScanlinesThrowCorruptData) {
    const Bytes png = make_png(8, 2, 8, 0, {{1, 2, 3, 4, 5, 6, 7, 8}});  // one row of two
    expect_error(ErrorCode::CorruptData, [&] { decode_png_gray(png); });
}

// --- A real file, checked against values read by Pillow

TEST(PngDecode, RealIhcImageMatchesPillow) {
    const auto path = codec_test::shared_data("ihc/skimage_ihc.png");
    if (!std::filesystem::exists(path)) GTEST_SKIP() << "shared data absent: " << path;
    const RgbImage image = decode_png_rgb(codec_test::read_file(path));
    ASSERT_EQ(image.width(), 512);
    ASSERT_EQ(image.height(), 512);
    EXPECT_EQ(image.at(0, 0), (Rgb8{156, 118, 81}));
    EXPECT_EQ(image.at(511, 511), (Rgb8{215, 210, 207}));
    EXPECT_EQ(image.at(100, 200), (Rgb8{120, 97, 79}));
    EXPECT_EQ(image.at(300, 17), (Rgb8{162, 129, 84}));
    std::uint64_t sums[3] = {0, 0, 0};
    for (int y = 0; y < 512; ++y)
        for (int x = 0; x < 512; ++x) {
            sums[0] += image.at(x, y).r;
            sums[1] += image.at(x, y).g;
            sums[2] += image.at(x, y).b;
        }
    EXPECT_EQ(sums[0], 46466041u);
    EXPECT_EQ(sums[1], 41882087u);
    EXPECT_EQ(sums[2], 37736755u);
}

}  // namespace
}  // namespace scalestain
