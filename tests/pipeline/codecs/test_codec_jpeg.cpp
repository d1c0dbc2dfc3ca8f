#include "pipeline/codecs/codec_jpeg.hpp"

#include <gtest/gtest.h>
#include <turbojpeg.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <source_location>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "pipeline/base/error.hpp"
#include "tests/pipeline/codec_test_support.hpp"

namespace scalestain {
namespace {

using codec_test::Bytes;

constexpr codec_test::ErrorsOf expect_error{"JPEG: "};

// Smooth colour ramps with a little texture: what tiles look like to a DCT codec, unlike white noise.
RgbImage smooth_rgb(int w, int h) {
    RgbImage image(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            image.at(x, y) = {std::uint8_t(40 + (x / 2) % 160), std::uint8_t(200 - (y / 2) % 120),
                              std::uint8_t(120 + 30 * std::sin(x * 0.2) * std::cos(y * 0.15))};
        }
    return image;
}

template <typename Image>
double mean_abs_difference(const Image& a, const Image& b) {
    const auto* pa = reinterpret_cast<const std::uint8_t*>(a.data());
    const auto* pb = reinterpret_cast<const std::uint8_t*>(b.data());
    double sum = 0;
    for (std::size_t i = 0; i < a.size_bytes(); ++i) sum += std::abs(int(pa[i]) - int(pb[i]));
    return sum / double(a.size_bytes());
}

// Finds the marker segment `marker` (FFxx) up to and including the first scan header; returns its offset or
// npos.
std::size_t find_segment(const Bytes& jpeg, std::uint8_t marker) {
    std::size_t pos = 2;
    while (pos + 4 <= jpeg.size() && jpeg[pos] == 0xFF) {
        if (jpeg[pos + 1] == marker) return pos;
        if (jpeg[pos + 1] == 0xDA) break;
        pos += 2 + ((std::size_t(jpeg[pos + 2]) << 8) | jpeg[pos + 3]);
    }
    return std::string::npos;
}

// A 3-component JPEG whose components hold (r, g, b) themselves, not YCbCr: TurboJPEG's planar path codes
// the planes as given. It is labelled as JFIF/YCbCr, like many mislabelled streams.
Bytes components_as_given(int w, int h, Rgb8 value) {
    std::vector<std::uint8_t> planes[3] = {Bytes(std::size_t(w * h), value.r), Bytes(std::size_t(w * h), value.g),
                                           Bytes(std::size_t(w * h), value.b)};
    const unsigned char* plane_pointers[3] = {planes[0].data(), planes[1].data(), planes[2].data()};
    tjhandle handle = tjInitCompress();
    unsigned char* buffer = nullptr;
    unsigned long size = 0;
    const int status =
        tjCompressFromYUVPlanes(handle, plane_pointers, w, nullptr, h, TJSAMP_444, &buffer, &size, 100, 0);
    EXPECT_EQ(status, 0) << tjGetErrorStr2(handle);
    Bytes jpeg(buffer, buffer + size);
    tjFree(buffer);
    tjDestroy(handle);
    return jpeg;
}

// The same stream relabelled the way libjpeg recognises RGB without an Adobe marker: no JFIF segment and
// component ids 'R', 'G', 'B'.
Bytes relabel_as_rgb_by_component_ids(Bytes jpeg) {
    const std::size_t app0 = find_segment(jpeg, 0xE0);
    EXPECT_NE(app0, std::string::npos);
    const std::size_t app0_length = 2 + ((std::size_t(jpeg[app0 + 2]) << 8) | jpeg[app0 + 3]);
    jpeg.erase(jpeg.begin() + std::ptrdiff_t(app0), jpeg.begin() + std::ptrdiff_t(app0 + app0_length));
    const std::size_t sof = find_segment(jpeg, 0xC0);
    EXPECT_NE(sof, std::string::npos);
    EXPECT_EQ(jpeg[sof + 9], 3);  // component count
    const char ids[3] = {'R', 'G', 'B'};
    for (int k = 0; k < 3; ++k) jpeg[sof + 10 + std::size_t(3 * k)] = std::uint8_t(ids[k]);
    // The scan header names its components by id too.
    const std::size_t sos = find_segment(jpeg, 0xDA);
    EXPECT_NE(sos, std::string::npos);
    EXPECT_EQ(jpeg[sos + 4], 3);
    for (int k = 0; k < 3; ++k) jpeg[sos + 5 + std::size_t(2 * k)] = std::uint8_t(ids[k]);
    return jpeg;
}

void expect_near(Rgb8 actual, Rgb8 expected, int tolerance) {
    EXPECT_NEAR(actual.r, expected.r, tolerance);
    EXPECT_NEAR(actual.g, expected.g, tolerance);
    EXPECT_NEAR(actual.b, expected.b, tolerance);
}

// --- Round trips

class JpegRoundTrip : public ::testing::TestWithParam<std::pair<int, int>> {};

TEST_P(JpegRoundTrip, RgbStaysCloseAtQuality90) {
    const auto [w, h] = GetParam();
    const RgbImage original = smooth_rgb(w, h);
    for (JpegChroma chroma : {JpegChroma::S444, JpegChroma::S420}) {
        const RgbImage decoded = decode_jpeg_rgb(encode_jpeg(original.view(), {90, chroma}));
        ASSERT_EQ(decoded.width(), w);
        ASSERT_EQ(decoded.height(), h);
        EXPECT_LT(mean_abs_difference(decoded, original), 3.0);
    }
}

TEST_P(JpegRoundTrip, GrayStaysCloseAtQuality90) {
    const auto [w, h] = GetParam();
    GrayImage original(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) original.at(x, y) = std::uint8_t((x * 3 + y * 5) % 256);
    const Bytes jpeg = encode_jpeg(original.view(), {90});
    const GrayImage decoded = decode_jpeg_gray(jpeg);
    ASSERT_EQ(decoded.width(), w);
    EXPECT_LT(mean_abs_difference(decoded, original), 3.0);
}

INSTANTIATE_TEST_SUITE_P(Sizes, JpegRoundTrip,
                         ::testing::Values(std::pair{1, 1}, std::pair{3, 5}, std::pair{257, 129}, std::pair{256, 256}));

TEST(JpegRoundTrip, FlatGraysAreExact) {
    // A flat block has only a DC coefficient, and gray has zero chroma, so nothing is lost to rounding.
    for (int v : {0, 37, 128, 200, 255}) {
        const std::uint8_t g = std::uint8_t(v);
        const RgbImage rgb(13, 9, Rgb8{g, g, g});
        for (JpegChroma chroma : {JpegChroma::S444, JpegChroma::S420}) {
            EXPECT_EQ(decode_jpeg_rgb(encode_jpeg(rgb.view(), {90, chroma})), rgb) << v;
        }
        const GrayImage gray(13, 9, g);
        EXPECT_EQ(decode_jpeg_gray(encode_jpeg(gray.view(), {75})), gray) << v;
    }
}

TEST(JpegRoundTrip, FlatColoursSurviveWithinOneStep) {
    for (Rgb8 colour : {Rgb8{255, 0, 0}, Rgb8{0, 0, 255}, Rgb8{150, 75, 40}, Rgb8{230, 220, 235}}) {
        const RgbImage rgb(16, 16, colour);
        const RgbImage decoded = decode_jpeg_rgb(encode_jpeg(rgb.view(), {100, JpegChroma::S444}));
        expect_near(decoded.at(5, 7), colour, 1);
    }
}

// --- Headers

TEST(JpegHeader, ReportsSizeSubsamplingAndColourSpace) {
    const RgbImage rgb = smooth_rgb(33, 17);
    JpegHeader h = read_jpeg_header(encode_jpeg(rgb.view(), {80, JpegChroma::S420}));
    EXPECT_EQ(h.width, 33);
    EXPECT_EQ(h.height, 17);
    EXPECT_EQ(h.components, 3);
    EXPECT_EQ(h.colour_space, JpegColourSpace::YCbCr);
    EXPECT_EQ(h.subsampling, JpegSubsampling::S420);

    h = read_jpeg_header(encode_jpeg(rgb.view(), {80, JpegChroma::S444}));
    EXPECT_EQ(h.subsampling, JpegSubsampling::S444);

    const GrayImage gray(7, 300, 9);
    h = read_jpeg_header(encode_jpeg(gray.view()));
    EXPECT_EQ(h.width, 7);
    EXPECT_EQ(h.height, 300);
    EXPECT_EQ(h.components, 1);
    EXPECT_EQ(h.colour_space, JpegColourSpace::Gray);
    EXPECT_EQ(h.subsampling, JpegSubsampling::Gray);
}

TEST(JpegDecode, GrayStreamDecodesToReplicatedRgb) {
    const GrayImage gray(8, 8, 77);
    const RgbImage rgb = decode_jpeg_rgb(encode_jpeg(gray.view()));
    EXPECT_EQ(rgb.at(3, 3), (Rgb8{77, 77, 77}));
}

// --- RGB-coded streams and the override

TEST(JpegDecode, RgbCodedStreamDecodesToItsComponents) {
    const Rgb8 stored{200, 30, 90};
    const Bytes rgb_coded = relabel_as_rgb_by_component_ids(components_as_given(16, 8, stored));
    const JpegHeader header = read_jpeg_header(rgb_coded);
    EXPECT_EQ(header.colour_space, JpegColourSpace::Rgb);
    EXPECT_EQ(decode_jpeg_rgb(rgb_coded).at(4, 4), stored);
    // Luminance 0.299 * 200 + 0.587 * 30 + 0.114 * 90 = 87.7.
    EXPECT_NEAR(decode_jpeg_gray(rgb_coded).at(4, 4), 88, 1);
}

TEST(JpegDecode, OverrideDecidesHowComponentsAreRead) {
    const Rgb8 stored{200, 30, 90};
    // Read as YCbCr (Y 200, Cb 30, Cr 90): R = 200 + 1.402 (90 - 128) = 146.7,
    // G = 200 - 0.34414 (30 - 128) - 0.71414 (90 - 128) = 260.9 -> 255, B = 200 + 1.772 (30 - 128) = 26.3.
    const Rgb8 as_ycbcr{147, 255, 26};
    const Bytes labelled_ycbcr = components_as_given(16, 8, stored);
    const Bytes labelled_rgb = relabel_as_rgb_by_component_ids(labelled_ycbcr);

    expect_near(decode_jpeg_rgb(labelled_ycbcr).at(1, 1), as_ycbcr, 1);
    EXPECT_EQ(decode_jpeg_rgb(labelled_ycbcr, {JpegComponents::Rgb}).at(1, 1), stored);
    expect_near(decode_jpeg_rgb(labelled_rgb, {JpegComponents::YCbCr}).at(1, 1), as_ycbcr, 1);
    EXPECT_EQ(decode_jpeg_rgb(labelled_rgb, {JpegComponents::Rgb}).at(1, 1), stored);

    // Overrides do not touch gray streams.
    const GrayImage gray(8, 8, 60);
    EXPECT_EQ(decode_jpeg_gray(encode_jpeg(gray.view()), {JpegComponents::Rgb}).at(2, 2), 60);
}

TEST(JpegDecode, OverrideKeepsATexturedImageIntact) {
    // A normal YCbCr stream forced to YCbCr decodes exactly as without the override.
    const Bytes jpeg = encode_jpeg(smooth_rgb(64, 48).view(), {85, JpegChroma::S420});
    EXPECT_EQ(decode_jpeg_rgb(jpeg, {JpegComponents::YCbCr}), decode_jpeg_rgb(jpeg));
}

// --- Decoding into caller-owned pixels

TEST(JpegDecode, IntoAStridedViewWritesOnlyTheWindow) {
    const RgbImage original = smooth_rgb(20, 10);
    const Bytes jpeg = encode_jpeg(original.view(), {95, JpegChroma::S444});
    const RgbImage expected = decode_jpeg_rgb(jpeg);

    const Rgb8 sentinel{1, 2, 3};
    RgbImage canvas(50, 30, sentinel);
    JpegDecoder decoder;
    decoder.decode_into(jpeg, canvas.view().sub(5, 7, 20, 10));
    for (int y = 0; y < 30; ++y)
        for (int x = 0; x < 50; ++x) {
            const bool inside = x >= 5 && x < 25 && y >= 7 && y < 17;
            ASSERT_EQ(canvas.at(x, y), inside ? expected.at(x - 5, y - 7) : sentinel) << x << "," << y;
        }

    GrayImage gray_canvas(30, 30, 9);
    decoder.decode_into(jpeg, gray_canvas.view().sub(1, 1, 20, 10));
    EXPECT_EQ(gray_canvas.at(0, 0), 9);
    EXPECT_EQ(gray_canvas.at(3, 3), decoder.decode_gray(jpeg).at(2, 2));

    expect_error(ErrorCode::InvalidArgument, [&] { decoder.decode_into(jpeg, canvas.view().sub(0, 0, 20, 11)); });
}

TEST(JpegDecode, FreeFunctionsAreSafeAcrossThreads) {
    const Bytes jpeg = encode_jpeg(smooth_rgb(128, 128).view());
    const RgbImage expected = decode_jpeg_rgb(jpeg);
    bool same[2] = {false, false};
    std::thread workers[2];
    for (int t = 0; t < 2; ++t) {
        workers[t] = std::thread([&, t] {
            bool all = true;
            for (int i = 0; i < 20; ++i) all = all && decode_jpeg_rgb(jpeg) == expected;
            same[t] = all;
        });
    }
    for (auto& w : workers) w.join();
    EXPECT_TRUE(same[0]);
    EXPECT_TRUE(same[1]);
}

// --- Errors

TEST(JpegDecode, CorruptInputThrowsCorruptData) {
    const Bytes good = encode_jpeg(smooth_rgb(256, 256).view());
    expect_error(ErrorCode::CorruptData, [] { decode_jpeg_rgb({}); });
    expect_error(ErrorCode::CorruptData, [] { read_jpeg_header({}); });
    expect_error(ErrorCode::CorruptData, [&] { decode_jpeg_rgb(std::span(good).first(good.size() / 2)); });
    expect_error(ErrorCode::CorruptData, [&] { decode_jpeg_gray(std::span(good).first(good.size() - 10)); });
    expect_error(ErrorCode::CorruptData, [&] { read_jpeg_header(std::span(good).first(20)); });

    std::mt19937 rng(5);
    Bytes noise(4096);
    for (auto& b : noise) b = std::uint8_t(rng());
    expect_error(ErrorCode::CorruptData, [&] { decode_jpeg_rgb(noise); });
    noise[0] = 0xFF;
    noise[1] = 0xD8;  // a start-of-image marker followed by noise
    expect_error(ErrorCode::CorruptData, [&] { decode_jpeg_rgb(noise); });

    // A failure leaves nothing behind that would spoil the next stream.
    EXPECT_EQ(decode_jpeg_rgb(good), decode_jpeg_rgb(std::vector<std::uint8_t>(good)));
    expect_error(ErrorCode::CorruptData, [&] { read_jpeg_header(std::span(good).first(20)); });
    EXPECT_EQ(read_jpeg_header(good).width, 256);
}

TEST(JpegDecode, RecoverableDamageIsAcceptedOnRequest) {
    const Bytes good = encode_jpeg(smooth_rgb(256, 256).view());
    const auto truncated = std::span(good).first(good.size() / 2);
    const RgbImage recovered = decode_jpeg_rgb(truncated, {JpegComponents::FromMarkers, true});
    EXPECT_EQ(recovered.width(), 256);
    EXPECT_EQ(recovered.height(), 256);
    // The top rows, which the surviving half of the stream holds, are intact.
    const RgbImage full = decode_jpeg_rgb(good);
    EXPECT_EQ(recovered.at(10, 2), full.at(10, 2));
}

TEST(JpegHeader, TwelveBitAndLosslessStreamsAreUnsupported) {
    Bytes jpeg = encode_jpeg(GrayImage(8, 8, 5).view());
    const std::size_t sof = find_segment(jpeg, 0xC0);
    ASSERT_NE(sof, std::string::npos);
    Bytes twelve_bit = jpeg;
    twelve_bit[sof + 4] = 12;
    expect_error(ErrorCode::Unsupported, [&] { read_jpeg_header(twelve_bit); });
    Bytes lossless = jpeg;
    lossless[sof + 1] = 0xC3;
    expect_error(ErrorCode::Unsupported, [&] { decode_jpeg_gray(lossless); });
}

TEST(JpegEncode, RejectsBadArguments) {
    const RgbImage rgb(8, 8);
    expect_error(ErrorCode::InvalidArgument, [&] { encode_jpeg(rgb.view(), {0}); });
    expect_error(ErrorCode::InvalidArgument, [&] { encode_jpeg(rgb.view(), {101}); });
    expect_error(ErrorCode::InvalidArgument, [&] { encode_jpeg(RgbImage().view()); });
    expect_error(ErrorCode::InvalidArgument, [&] { encode_jpeg(GrayImage().view()); });
}

// --- A real frame, checked against Pillow's decoding of it

TEST(JpegDecode, RealDicomFrameMatchesPillow) {
    const auto path = codec_test::shared_data("gmi_camelyon_jpeg.dcm");
    if (!std::filesystem::exists(path)) GTEST_SKIP() << "shared data absent: " << path;
    const Bytes file = codec_test::read_file(path);
    const std::uint8_t soi[] = {0xFF, 0xD8, 0xFF};
    const auto jpeg = codec_test::first_frame(file, soi);
    ASSERT_FALSE(jpeg.empty());
    const JpegHeader header = read_jpeg_header(jpeg);
    EXPECT_EQ(header.colour_space, JpegColourSpace::YCbCr);
    EXPECT_EQ(header.subsampling, JpegSubsampling::S420);  // the file says YBR_FULL_422; the stream is 4:2:0
    const RgbImage frame = decode_jpeg_rgb(jpeg);
    ASSERT_EQ(frame.width(), 256);
    ASSERT_EQ(frame.height(), 256);
    EXPECT_EQ(frame.at(0, 0), (Rgb8{227, 225, 230}));
    EXPECT_EQ(frame.at(100, 37), (Rgb8{228, 223, 229}));
    std::uint64_t sums[3] = {0, 0, 0};
    for (int y = 0; y < 256; ++y)
        for (int x = 0; x < 256; ++x) {
            sums[0] += frame.at(x, y).r;
            sums[1] += frame.at(x, y).g;
            sums[2] += frame.at(x, y).b;
        }
    EXPECT_EQ(sums[0], 12961815u);
    EXPECT_EQ(sums[1], 11919734u);
    EXPECT_EQ(sums[2], 13800031u);
}

}  // namespace
}  // namespace scalestain
