#include "pipeline/codecs/codec_j2k.hpp"

#include <gtest/gtest.h>
// Some tests build codestreams the product never writes with OpenJPEG directly (linked in tests/CMakeLists.txt).
#include <openjpeg.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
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
using codec_test::random_gray;
using codec_test::random_rgb;

constexpr codec_test::ErrorsOf expect_error{"JPEG 2000: "};

// --- Codestreams with layouts the product's encoder never writes, made with OpenJPEG directly.

struct RawComponent {
    std::uint32_t dx = 1, dy = 1, prec = 8;
    bool sgnd = false;
    std::vector<std::int32_t> samples;  // row-major, ceil(width / dx) x ceil(height / dy)
};

Bytes encode_components(std::uint32_t width, std::uint32_t height, std::vector<RawComponent> components) {
    std::vector<opj_image_cmptparm_t> parameters(components.size());
    for (std::size_t c = 0; c < components.size(); ++c) {
        std::memset(&parameters[c], 0, sizeof parameters[c]);
        parameters[c].dx = components[c].dx;
        parameters[c].dy = components[c].dy;
        parameters[c].w = (width + components[c].dx - 1) / components[c].dx;
        parameters[c].h = (height + components[c].dy - 1) / components[c].dy;
        parameters[c].prec = components[c].prec;
        parameters[c].sgnd = components[c].sgnd;
    }
    opj_image_t* image = opj_image_create(OPJ_UINT32(components.size()), parameters.data(),
                                          components.size() == 1 ? OPJ_CLRSPC_GRAY : OPJ_CLRSPC_SRGB);
    image->x1 = width;
    image->y1 = height;
    for (std::size_t c = 0; c < components.size(); ++c) {
        EXPECT_EQ(components[c].samples.size(), std::size_t(parameters[c].w) * parameters[c].h);
        std::copy(components[c].samples.begin(), components[c].samples.end(), image->comps[c].data);
    }
    opj_cparameters_t cp;
    opj_set_default_encoder_parameters(&cp);
    cp.tcp_numlayers = 1;
    cp.tcp_rates[0] = 0;
    cp.cp_disto_alloc = 1;
    cp.numresolution = 1;
    cp.tcp_mct = 0;
    opj_codec_t* codec = opj_create_compress(OPJ_CODEC_J2K);
    // One file per process: ctest runs the tests of this program as parallel processes.
    const std::string path = ::testing::TempDir() + "/codec_j2k_fixture." + std::to_string(::getpid()) + ".j2k";
    opj_stream_t* stream = opj_stream_create_default_file_stream(path.c_str(), OPJ_FALSE);
    const bool ok = opj_setup_encoder(codec, &cp, image) && opj_start_compress(codec, image, stream) &&
                    opj_encode(codec, stream) && opj_end_compress(codec, stream);
    opj_stream_destroy(stream);
    opj_destroy_codec(codec);
    opj_image_destroy(image);
    EXPECT_TRUE(ok);
    std::ifstream in(path, std::ios::binary);
    Bytes bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::remove(path.c_str());
    return bytes;
}

void put_u32(Bytes& out, std::uint32_t v) {
    for (int shift = 24; shift >= 0; shift -= 8) out.push_back(std::uint8_t(v >> shift));
}

void put_box(Bytes& out, const char* type, const Bytes& payload) {
    put_u32(out, std::uint32_t(8 + payload.size()));
    out.insert(out.end(), type, type + 4);
    out.insert(out.end(), payload.begin(), payload.end());
}

// A minimal JP2 file (ISO 15444-1 annex I) around a codestream: signature, ftyp, jp2h (ihdr, colr), jp2c.
Bytes wrap_in_jp2(const Bytes& codestream, std::uint32_t width, std::uint32_t height, std::uint16_t components,
                  std::uint32_t enumerated_colour_space) {
    Bytes jp2{0x00, 0x00, 0x00, 0x0C, 'j', 'P', ' ', ' ', 0x0D, 0x0A, 0x87, 0x0A};
    put_box(jp2, "ftyp", {'j', 'p', '2', ' ', 0, 0, 0, 0, 'j', 'p', '2', ' '});
    Bytes ihdr;
    put_u32(ihdr, height);
    put_u32(ihdr, width);
    ihdr.insert(ihdr.end(), {std::uint8_t(components >> 8), std::uint8_t(components), 7, 7, 0, 0});
    Bytes colr{1, 0, 0};
    put_u32(colr, enumerated_colour_space);
    Bytes header;
    put_box(header, "ihdr", ihdr);
    put_box(header, "colr", colr);
    put_box(jp2, "jp2h", header);
    put_box(jp2, "jp2c", codestream);
    return jp2;
}

// --- Round trips

class J2kRoundTrip : public ::testing::TestWithParam<std::pair<int, int>> {};

TEST_P(J2kRoundTrip, LosslessGrayIsExact) {
    const auto [w, h] = GetParam();
    const GrayImage original = random_gray(w, h, unsigned(w * 31 + h));
    const Bytes j2k = encode_j2k(original.view());
    EXPECT_EQ(detect_j2k_container(j2k), J2kContainer::Codestream);
    EXPECT_EQ(decode_j2k_gray(j2k), original);
}

TEST_P(J2kRoundTrip, LosslessRgbIsExact) {
    const auto [w, h] = GetParam();
    const RgbImage original = random_rgb(w, h, unsigned(w * 17 + h));
    EXPECT_EQ(decode_j2k_rgb(encode_j2k(original.view())), original);
}

INSTANTIATE_TEST_SUITE_P(Sizes, J2kRoundTrip,
                         ::testing::Values(std::pair{1, 1}, std::pair{3, 5}, std::pair{257, 129}, std::pair{64, 64},
                                           std::pair{1, 40}));

TEST(J2kRoundTrip, LosslessHonoursTheStrideOfASubView) {
    const RgbImage big = random_rgb(50, 40, 9);
    const RgbImage decoded = decode_j2k_rgb(encode_j2k(big.view().sub(3, 4, 21, 17)));
    ASSERT_EQ(decoded.width(), 21);
    ASSERT_EQ(decoded.height(), 17);
    for (int y = 0; y < 17; ++y)
        for (int x = 0; x < 21; ++x) ASSERT_EQ(decoded.at(x, y), big.at(x + 3, y + 4));
}

TEST(J2kRoundTrip, LossyMeetsTheRatioAndStaysClose) {
    RgbImage smooth(128, 128);
    for (int y = 0; y < 128; ++y)
        for (int x = 0; x < 128; ++x)
            smooth.at(x, y) = {std::uint8_t(x * 2), std::uint8_t(255 - y * 2),
                               std::uint8_t(128 + 60 * std::sin(x * 0.1) * std::cos(y * 0.07))};
    const Bytes j2k = encode_j2k(smooth.view(), {false, 20.0});
    EXPECT_LE(j2k.size(), 128u * 128u * 3u / 20u + 200u);  // the ratio, plus the main header's bytes
    const RgbImage decoded = decode_j2k_rgb(j2k);
    double error = 0;
    for (int y = 0; y < 128; ++y)
        for (int x = 0; x < 128; ++x) {
            error += std::abs(decoded.at(x, y).r - smooth.at(x, y).r) +
                     std::abs(decoded.at(x, y).g - smooth.at(x, y).g) +
                     std::abs(decoded.at(x, y).b - smooth.at(x, y).b);
        }
    EXPECT_LT(error / (128.0 * 128.0 * 3.0), 2.0);
    EXPECT_NE(decoded, smooth);  // it is lossy
}

// --- Component layouts

TEST(J2kDecode, GrayIsReplicatedToRgb) {
    GrayImage gray(3, 2);
    gray.at(0, 0) = 10;
    gray.at(2, 1) = 250;
    const RgbImage rgb = decode_j2k_rgb(encode_j2k(gray.view()));
    EXPECT_EQ(rgb.at(0, 0), (Rgb8{10, 10, 10}));
    EXPECT_EQ(rgb.at(2, 1), (Rgb8{250, 250, 250}));
}

TEST(J2kDecode, ColourToGrayUsesRec601Weights) {
    const RgbImage rgb(2, 2, Rgb8{200, 30, 90});  // 59.8 + 17.61 + 10.26 = 87.67
    EXPECT_EQ(decode_j2k_gray(encode_j2k(rgb.view())).at(1, 1), 88);
}

TEST(J2kDecode, TwelveBitSamplesAreScaled) {
    // v * 255 / 4095, rounded: 0, 255, 2048 -> 127.53 -> 128, 100 -> 6.2 -> 6.
    const Bytes j2k = encode_components(4, 1, {{1, 1, 12, false, {0, 4095, 2048, 100}}});
    const GrayImage gray = decode_j2k_gray(j2k);
    ASSERT_EQ(gray.width(), 4);
    EXPECT_EQ(gray.at(0, 0), 0);
    EXPECT_EQ(gray.at(1, 0), 255);
    EXPECT_EQ(gray.at(2, 0), 128);
    EXPECT_EQ(gray.at(3, 0), 6);
}

TEST(J2kDecode, SignedSamplesAreOffset) {
    // 8-bit signed: -128 -> 0, 0 -> 128, 127 -> 255.
    const GrayImage gray = decode_j2k_gray(encode_components(3, 1, {{1, 1, 8, true, {-128, 0, 127}}}));
    EXPECT_EQ(gray.at(0, 0), 0);
    EXPECT_EQ(gray.at(1, 0), 128);
    EXPECT_EQ(gray.at(2, 0), 255);
}

TEST(J2kDecode, SubsampledComponentsAreReplicated) {
    // 4x2 image; components 2 and 3 sampled every second column and row: one sample per 2x2 block.
    const Bytes j2k = encode_components(
        4, 2, {{1, 1, 8, false, {1, 2, 3, 4, 5, 6, 7, 8}}, {2, 2, 8, false, {100, 200}}, {2, 2, 8, false, {50, 60}}});
    const RgbImage rgb = decode_j2k_rgb(j2k);
    ASSERT_EQ(rgb.width(), 4);
    ASSERT_EQ(rgb.height(), 2);
    EXPECT_EQ(rgb.at(0, 0), (Rgb8{1, 100, 50}));
    EXPECT_EQ(rgb.at(1, 1), (Rgb8{6, 100, 50}));
    EXPECT_EQ(rgb.at(2, 0), (Rgb8{3, 200, 60}));
    EXPECT_EQ(rgb.at(3, 1), (Rgb8{8, 200, 60}));
}

// --- JP2 files

TEST(J2kDecode, Jp2FileDecodesLikeItsCodestream) {
    const RgbImage original = random_rgb(9, 7, 3);
    const Bytes jp2 = wrap_in_jp2(encode_j2k(original.view()), 9, 7, 3, 16);  // 16: sRGB
    EXPECT_EQ(detect_j2k_container(jp2), J2kContainer::Jp2);
    EXPECT_EQ(decode_j2k_rgb(jp2), original);
}

TEST(J2kDecode, SyccJp2IsConvertedToRgb) {
    // Components Y 150, Cb 100, Cr 160: R = 150 + 1.402 * 32 = 194.9, G = 150 + 0.344136 * 28 - 0.714136 * 32
    // = 136.8, B = 150 - 1.772 * 28 = 100.4.
    const RgbImage ycc(4, 4, Rgb8{150, 100, 160});
    const Bytes jp2 = wrap_in_jp2(encode_j2k(ycc.view()), 4, 4, 3, 18);  // 18: sYCC
    EXPECT_EQ(decode_j2k_rgb(jp2).at(2, 2), (Rgb8{195, 137, 100}));
}

// --- Errors

TEST(J2kDecode, CorruptInputThrowsCorruptData) {
    const Bytes good = encode_j2k(random_rgb(64, 64, 5).view());
    expect_error(ErrorCode::CorruptData, [] { decode_j2k_rgb({}); });
    expect_error(ErrorCode::CorruptData, [&] { decode_j2k_rgb(std::span(good).first(good.size() / 2)); });
    expect_error(ErrorCode::CorruptData, [&] { decode_j2k_gray(std::span(good).first(good.size() - 3)); });
    expect_error(ErrorCode::CorruptData, [&] { decode_j2k_rgb(std::span(good).first(30)); });

    std::mt19937 rng(6);
    Bytes noise(4096);
    for (auto& b : noise) b = std::uint8_t(rng());
    expect_error(ErrorCode::CorruptData, [&] { decode_j2k_rgb(noise); });
    noise[0] = 0xFF, noise[1] = 0x4F, noise[2] = 0xFF, noise[3] = 0x51;  // codestream markers, then noise
    expect_error(ErrorCode::CorruptData, [&] { decode_j2k_rgb(noise); });
    EXPECT_EQ(detect_j2k_container(noise), J2kContainer::Codestream);
}

TEST(J2kEncode, RejectsBadArguments) {
    const GrayImage gray(8, 8);
    expect_error(ErrorCode::InvalidArgument, [&] { encode_j2k(GrayImage().view()); });
    expect_error(ErrorCode::InvalidArgument, [&] { encode_j2k(gray.view(), {false, 1.0}); });
    expect_error(ErrorCode::InvalidArgument, [&] { encode_j2k(gray.view(), {true, 20.0, -1}); });
    expect_error(ErrorCode::InvalidArgument, [&] { encode_j2k(gray.view(), {true, 20.0, 33}); });
    // Constant tiles take the cached path, which checks its arguments the same way.
    const GrayImage zero(8, 8);
    expect_error(ErrorCode::InvalidArgument, [&] { encode_j2k(zero.view(), {true, 20.0, 33}); });
}

// --- Importance-map tiles: mostly 0, some dense stain, constant tiles served from a cache

GrayImage sparse_map(int w, int h, unsigned seed) {
    // 0 but for a few disks of bright, textured stain.
    std::mt19937 rng(seed);
    GrayImage image(w, h);
    for (int disk = 0; disk < 4; ++disk) {
        const int cx = int(rng() % unsigned(w)), cy = int(rng() % unsigned(h)), r = 1 + int(rng() % 12);
        for (int y = std::max(0, cy - r); y <= std::min(h - 1, cy + r); ++y)
            for (int x = std::max(0, cx - r); x <= std::min(w - 1, cx + r); ++x)
                if ((x - cx) * (x - cx) + (y - cy) * (y - cy) <= r * r)
                    image.at(x, y) = std::uint8_t(128 + rng() % 128);
    }
    return image;
}

GrayImage dense_map(int w, int h, unsigned seed) {
    // Smooth stain almost everywhere, with noise and a few saturated and empty pixels.
    std::mt19937 rng(seed);
    GrayImage image(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const double v = 120 + 100 * std::sin(x * 0.13) * std::cos(y * 0.09) + double(rng() % 21) - 10;
            image.at(x, y) = std::uint8_t(std::clamp(v, 0.0, 255.0));
        }
    return image;
}

using MapSize = std::pair<int, int>;
class J2kMapTile : public ::testing::TestWithParam<MapSize> {};

TEST_P(J2kMapTile, LosslessRoundTrips) {
    const auto [w, h] = GetParam();
    const unsigned seed = unsigned(w * 7 + h);
    for (const GrayImage& tile : {random_gray(w, h, seed), sparse_map(w, h, seed), dense_map(w, h, seed),
                                  GrayImage(w, h), GrayImage(w, h, 255), GrayImage(w, h, 77)}) {
        const Bytes j2k = encode_j2k(tile.view(), {true});
        ASSERT_EQ(detect_j2k_container(j2k), J2kContainer::Codestream);
        ASSERT_EQ(decode_j2k_gray(j2k), tile);
    }
}

TEST_P(J2kMapTile, ConstantCodestreamDecodesToTheConstantAndIsReused) {
    const auto [w, h] = GetParam();
    for (const int value : {0, 1, 128, 255}) {
        const GrayImage tile(w, h, std::uint8_t(value));
        const Bytes first = encode_j2k(tile.view());
        const Bytes second = encode_j2k(tile.view());
        EXPECT_EQ(first, second) << value;
        const GrayImage decoded = decode_j2k_gray(first);
        ASSERT_EQ(decoded.width(), w);
        ASSERT_EQ(decoded.height(), h);
        EXPECT_EQ(decoded, tile) << value;
    }
}

TEST_P(J2kMapTile, TwoCallsGiveIdenticalBytes) {
    const auto [w, h] = GetParam();
    const GrayImage sparse = sparse_map(w, h, 3), dense = dense_map(w, h, 4);
    EXPECT_EQ(encode_j2k(sparse.view()), encode_j2k(sparse.view()));
    EXPECT_EQ(encode_j2k(dense.view()), encode_j2k(dense.view()));
}

INSTANTIATE_TEST_SUITE_P(Sizes, J2kMapTile,
                         ::testing::Values(MapSize{256, 256}, MapSize{255, 130}, MapSize{1, 1}, MapSize{7, 3}));

TEST(J2kMapTile, ConstantsAndSizesGiveDifferentCodestreams) {
    std::vector<Bytes> all;
    for (const MapSize& size : {MapSize{256, 256}, MapSize{255, 130}, MapSize{130, 255}, MapSize{7, 3}})
        for (const int value : {0, 1, 255}) {
            all.push_back(encode_j2k(GrayImage(size.first, size.second, std::uint8_t(value)).view()));
        }
    for (std::size_t i = 0; i < all.size(); ++i)
        for (std::size_t j = i + 1; j < all.size(); ++j) EXPECT_NE(all[i], all[j]) << i << " " << j;
}

TEST(J2kMapTile, CachedConstantMatchesAnUncachedEncoding) {
    // The same constant with one nonconstant pixel restored takes the ordinary path; the constant one, coded
    // from a sub-view with a stride, must decode like it too.
    GrayImage big(300, 280, 9);
    big.at(299, 279) = 10;  // outside the sub-view
    const ConstGrayView sub = big.view().sub(10, 20, 256, 256);
    const Bytes cached = encode_j2k(sub);
    EXPECT_EQ(cached, encode_j2k(GrayImage(256, 256, 9).view()));
    EXPECT_EQ(decode_j2k_gray(cached), GrayImage(256, 256, 9));
    // Nonconstant only in the last pixel of a strided view: not mistaken for a constant.
    big.at(10 + 255, 20 + 255) = 10;
    GrayImage expected(256, 256, 9);
    expected.at(255, 255) = 10;
    EXPECT_EQ(decode_j2k_gray(encode_j2k(big.view().sub(10, 20, 256, 256))), expected);
    // And in the first row of a contiguous one.
    GrayImage first_row(256, 256, 9);
    first_row.at(200, 0) = 8;
    EXPECT_EQ(decode_j2k_gray(encode_j2k(first_row.view())), first_row);
}

// The code-block style byte of the COD marker segment (ISO 15444-1 A.6.1): FF52, Lcod (2), Scod (1),
// progression order (1), layers (2), MCT (1), decomposition levels (1), code-block width and height (1
// each), then the style; bit 0 is BYPASS.
int code_block_style(const Bytes& codestream) {
    for (std::size_t i = 2; i + 13 < codestream.size(); ++i)
        if (codestream[i] == 0xFF && codestream[i + 1] == 0x52) return codestream[i + 12];
    return -1;
}

TEST_P(J2kMapTile, BypassIsLosslessAndMarkedInTheCodestream) {
    const auto [w, h] = GetParam();
    J2kEncodeOptions bypass;
    bypass.bypass = true;
    for (const GrayImage& tile :
         {random_gray(w, h, 5), sparse_map(w, h, 6), dense_map(w, h, 7), GrayImage(w, h), GrayImage(w, h, 200)}) {
        const Bytes with = encode_j2k(tile.view(), bypass), without = encode_j2k(tile.view());
        EXPECT_EQ(code_block_style(with), 1);
        EXPECT_EQ(code_block_style(without), 0);
        EXPECT_EQ(decode_j2k_gray(with), tile);
        EXPECT_EQ(encode_j2k(tile.view(), bypass), with);  // deterministic, cached constants included
    }
}

TEST(J2kMapTile, ExplicitResolutionsAreHonouredForConstants) {
    const GrayImage zero(256, 256);
    const Bytes automatic = encode_j2k(zero.view());
    const Bytes six = encode_j2k(zero.view(), {true, 20.0, 6});
    EXPECT_NE(automatic, six);
    EXPECT_EQ(decode_j2k_gray(six), zero);
}

TEST(J2kMapTile, NoCommentMarkerInTheMainHeader) {
    for (const GrayImage& tile : {GrayImage(256, 256), sparse_map(256, 256, 1)}) {
        const Bytes j2k = encode_j2k(tile.view());
        std::size_t at = 2;
        bool saw_sot = false;
        while (at + 4 <= j2k.size()) {
            ASSERT_EQ(j2k[at], 0xFF);
            if (j2k[at + 1] == 0x90) {
                saw_sot = true;
                break;
            }
            EXPECT_NE(j2k[at + 1], 0x64) << "COM marker";
            at += 2 + ((std::size_t(j2k[at + 2]) << 8) | j2k[at + 3]);
        }
        EXPECT_TRUE(saw_sot);
        EXPECT_EQ(j2k[j2k.size() - 2], 0xFF);  // EOC
        EXPECT_EQ(j2k[j2k.size() - 1], 0xD9);
    }
}

TEST(J2kMapTile, ConcurrentConstantEncodingIsSafe) {
    // Threads race to fill the cache with the same and different keys; every result must be the reference.
    const std::vector<MapSize> sizes{{256, 256}, {255, 130}, {64, 64}, {7, 3}};
    const int values[] = {0, 255, 42};
    std::vector<Bytes> reference;
    std::vector<GrayImage> tiles;
    for (const MapSize& size : sizes)
        for (const int value : values) tiles.emplace_back(size.first, size.second, std::uint8_t(value));
    for (const GrayImage& tile : tiles) reference.push_back(encode_j2k(tile.view(), {true, 20.0, 5}));
    std::atomic<int> mismatches{0};
    std::vector<std::thread> threads;
    for (int t = 0; t < 6; ++t) {
        threads.emplace_back([&, t] {
            for (int i = 0; i < 60; ++i) {
                const std::size_t k = std::size_t(t * 7 + i) % tiles.size();
                // Alternate between options already cached and keys new to the cache.
                const Bytes bytes = encode_j2k(tiles[k].view(), {true, 20.0, i % 2 ? 5 : kJ2kAutoResolutions});
                if (i % 2 ? bytes != reference[k] : decode_j2k_gray(bytes) != tiles[k]) ++mismatches;
            }
        });
    }
    for (auto& thread : threads) thread.join();
    EXPECT_EQ(mismatches.load(), 0);
}

// --- A real frame, checked against Pillow's decoding of it

TEST(J2kDecode, RealDicomFrameMatchesPillow) {
    const auto path = codec_test::shared_data("gmi_camelyon_j2k.dcm");
    if (!std::filesystem::exists(path)) GTEST_SKIP() << "shared data absent: " << path;
    const Bytes file = codec_test::read_file(path);
    const std::uint8_t soc_siz[] = {0xFF, 0x4F, 0xFF, 0x51};
    const auto codestream = codec_test::first_frame(file, soc_siz);
    ASSERT_FALSE(codestream.empty());
    const RgbImage frame = decode_j2k_rgb(codestream);
    ASSERT_EQ(frame.width(), 256);
    ASSERT_EQ(frame.height(), 256);
    EXPECT_EQ(frame.at(0, 0), (Rgb8{229, 233, 233}));
    EXPECT_EQ(frame.at(37, 100), (Rgb8{229, 232, 231}));
    EXPECT_EQ(frame.at(255, 255), (Rgb8{131, 94, 171}));
    std::uint64_t sums[3] = {0, 0, 0};
    for (int y = 0; y < 256; ++y)
        for (int x = 0; x < 256; ++x) {
            sums[0] += frame.at(x, y).r;
            sums[1] += frame.at(x, y).g;
            sums[2] += frame.at(x, y).b;
        }
    EXPECT_EQ(sums[0], 14096543u);
    EXPECT_EQ(sums[1], 13855870u);
    EXPECT_EQ(sums[2], 14491520u);
}

}  // namespace
}  // namespace scalestain
