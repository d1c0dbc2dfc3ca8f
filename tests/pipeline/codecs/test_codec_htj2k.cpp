#include "pipeline/codecs/codec_htj2k.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cstring>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "pipeline/base/error.hpp"
#include "pipeline/codecs/codec_j2k.hpp"
#include "tests/pipeline/codec_test_support.hpp"

namespace scalestain {
namespace {

using codec_test::Bytes;
using codec_test::random_gray;
using codec_test::random_rgb;

constexpr codec_test::ErrorsOf expect_error{"HTJ2K: "};

// A sparse map tile: 0 but for a bright disk, as most importance tiles look.
GrayImage sparse_map(int w, int h) {
    GrayImage image(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const int dx = x - w / 3, dy = y - h / 2;
            image.at(x, y) = dx * dx + dy * dy < 400 ? std::uint8_t(200 + (x + y) % 50) : 0;
        }
    return image;
}

void expect_equal(ConstGrayView a, ConstGrayView b) {
    ASSERT_EQ(a.width(), b.width());
    ASSERT_EQ(a.height(), b.height());
    for (int y = 0; y < a.height(); ++y)
        for (int x = 0; x < a.width(); ++x) ASSERT_EQ(a.at(x, y), b.at(x, y)) << "at " << x << ", " << y;
}

void expect_equal(ConstRgbView a, ConstRgbView b) {
    ASSERT_EQ(a.width(), b.width());
    ASSERT_EQ(a.height(), b.height());
    for (int y = 0; y < a.height(); ++y)
        for (int x = 0; x < a.width(); ++x) {
            const Rgb8 p = a.at(x, y), q = b.at(x, y);
            ASSERT_TRUE(p.r == q.r && p.g == q.g && p.b == q.b) << "at " << x << ", " << y;
        }
}

TEST(Htj2kRoundTrip, GrayIsExactAtTileAndEdgeSizes) {
    for (const auto& [w, h] : {std::pair{256, 256}, {255, 130}, {1, 1}, {3, 700}, {64, 1}}) {
        SCOPED_TRACE(std::to_string(w) + "x" + std::to_string(h));
        const GrayImage image = random_gray(w, h, unsigned(w * 1000 + h));
        const Bytes bytes = encode_htj2k(image.view());
        expect_equal(decode_htj2k_gray(bytes).view(), image.view());
    }
}

TEST(Htj2kRoundTrip, SparseAndConstantMapsAreExactAndSmall) {
    const GrayImage sparse = sparse_map(256, 256);
    const Bytes bytes = encode_htj2k(sparse.view());
    expect_equal(decode_htj2k_gray(bytes).view(), sparse.view());
    EXPECT_LT(bytes.size(), 65536u / 8);
    GrayImage zero(256, 256);
    const Bytes empty = encode_htj2k(zero.view());
    expect_equal(decode_htj2k_gray(empty).view(), zero.view());
    EXPECT_LT(empty.size(), 400u);
}

TEST(Htj2kRoundTrip, RgbIsExact) {
    for (const auto& [w, h] : {std::pair{256, 256}, {17, 9}}) {
        const RgbImage image = random_rgb(w, h, unsigned(w + h));
        const Bytes bytes = encode_htj2k(image.view());
        expect_equal(decode_htj2k_rgb(bytes).view(), image.view());
    }
}

TEST(Htj2kRoundTrip, HonoursTheStrideOfASubView) {
    const GrayImage image = random_gray(300, 200, 7);
    const ConstGrayView sub = image.view().sub(10, 20, 100, 50);
    expect_equal(decode_htj2k_gray(encode_htj2k(sub)).view(), sub);
}

TEST(Htj2kDecode, GrayIsReplicatedToRgbAndColourWeightedToGray) {
    const GrayImage gray = random_gray(20, 10, 3);
    const RgbImage rgb = decode_htj2k_rgb(encode_htj2k(gray.view()));
    for (int y = 0; y < 10; ++y)
        for (int x = 0; x < 20; ++x) {
            const Rgb8 p = rgb.at(x, y);
            ASSERT_TRUE(p.r == gray.at(x, y) && p.g == p.r && p.b == p.r);
        }
    RgbImage colour(2, 1);
    colour.at(0, 0) = {255, 0, 0};
    colour.at(1, 0) = {0, 0, 255};
    const GrayImage weighted = decode_htj2k_gray(encode_htj2k(colour.view()));
    EXPECT_EQ(weighted.at(0, 0), 76);  // 0.299 * 255
    EXPECT_EQ(weighted.at(1, 0), 29);  // 0.114 * 255
}

// Bytes of the SIZ marker segment: Ssiz of the first component, the precision minus 1.
constexpr std::size_t kFirstSsiz = 2 + 2 + 2 + 2 + 8 * 4 + 2;
constexpr std::uint8_t kCod[] = {0xFF, 0x52};

TEST(Htj2kEncode, SixteenBitPrecisionIsDeclaredAndScaledOnDecode) {
    GrayImage image(4, 4);
    image.at(1, 1) = 255;
    Htj2kEncodeOptions options;
    options.precision = 16;
    const Bytes bytes = encode_htj2k(image.view(), options);
    ASSERT_GT(bytes.size(), kFirstSsiz);
    EXPECT_EQ(bytes[kFirstSsiz], 15);
    EXPECT_EQ(encode_htj2k(image.view())[kFirstSsiz], 7);
    // 255 of 65535, scaled to 8 bits, is 1.
    EXPECT_EQ(decode_htj2k_gray(bytes).at(1, 1), 1);
}

TEST(Htj2kEncode, CodestreamsDeclareHtj2kAndPart1OnesDoNot) {
    const GrayImage image = random_gray(32, 32, 1);
    EXPECT_TRUE(is_htj2k_codestream(encode_htj2k(image.view())));
    EXPECT_FALSE(is_htj2k_codestream(encode_j2k(image.view())));
    EXPECT_FALSE(is_htj2k_codestream({}));
}

TEST(Htj2kEncode, RejectsBadArguments) {
    expect_error(ErrorCode::InvalidArgument, [] { encode_htj2k(GrayImage().view()); });
    expect_error(ErrorCode::InvalidArgument, [] { encode_htj2k(RgbImage().view()); });
    const GrayImage image(8, 8);
    for (int precision : {7, 17}) {
        Htj2kEncodeOptions options;
        options.precision = precision;
        expect_error(ErrorCode::InvalidArgument, [&] { encode_htj2k(image.view(), options); });
    }
}

TEST(Htj2kDecode, CorruptInputThrowsCorruptData) {
    expect_error(ErrorCode::CorruptData, [] { decode_htj2k_gray({}); });
    const Bytes garbage(100, 0x42);
    expect_error(ErrorCode::CorruptData, [&] { decode_htj2k_gray(garbage); });
    const Bytes bytes = encode_htj2k(random_gray(64, 64, 5).view());
    for (std::size_t keep : {std::size_t(4), std::size_t(30), bytes.size() / 2, bytes.size() - 1}) {
        SCOPED_TRACE(keep);
        const Bytes truncated(bytes.begin(), bytes.begin() + std::ptrdiff_t(keep));
        expect_error(ErrorCode::CorruptData, [&] { decode_htj2k_rgb(truncated); });
    }
    // A SIZ segment that claims 0 components.
    Bytes no_components = bytes;
    no_components[kFirstSsiz - 2] = 0;
    no_components[kFirstSsiz - 1] = 0;
    expect_error(ErrorCode::CorruptData, [&] { decode_htj2k_gray(no_components); });
}

TEST(Htj2kDecode, OpenJphsMessageIsInTheErrorAndNotOnStderr) {
    Bytes bytes = encode_htj2k(random_gray(16, 16, 5).view());
    bytes[kFirstSsiz - 1] = 2;  // Csiz 2, where the segment holds one component
    ::testing::internal::CaptureStderr();
    ::testing::internal::CaptureStdout();
    const test::ThrownError e = test::error_of([&] { decode_htj2k_gray(bytes); });
    EXPECT_EQ(::testing::internal::GetCapturedStdout(), "");
    EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
    EXPECT_EQ(e.code, ErrorCode::CorruptData);
    EXPECT_NE(e.message.find("Csiz"), std::string::npos) << e.message;
}

// COD and QCD that disagree (OpenJPH 0.9 would fail an assertion and abort): refused as corrupt.
TEST(Htj2kDecode, MainHeaderWhoseWaveletAndQuantisationDisagreeIsCorrupt) {
    Bytes bytes = encode_htj2k(random_gray(32, 32, 6).view());
    // The wavelet byte of COD: marker 2, Lcod 2, Scod 1, SGcod 4, levels, xcb, ycb, style, then the wavelet.
    const std::size_t cod =
        std::size_t(std::search(bytes.begin(), bytes.end(), std::begin(kCod), std::end(kCod)) - bytes.begin());
    ASSERT_LT(cod + 13, bytes.size());
    ASSERT_EQ(bytes[cod + 13], 1);  // 5/3
    Bytes irreversible = bytes;
    irreversible[cod + 13] = 0;  // 9/7 with the 5/3's unquantised QCD
    expect_error(ErrorCode::CorruptData, [&] { decode_htj2k_gray(irreversible); });
    Bytes deeper = bytes;
    deeper[cod + 9] = std::uint8_t(bytes[cod + 9] + 1);  // a level more than QCD has values for
    expect_error(ErrorCode::CorruptData, [&] { decode_htj2k_gray(deeper); });
}

TEST(Htj2kDecode, OnePaddingZeroAfterTheEndMarkerIsAccepted) {
    const GrayImage image = random_gray(33, 17, 9);
    Bytes bytes = encode_htj2k(image.view());
    bytes.push_back(0);  // the even-length padding of a DICOM fragment
    expect_equal(decode_htj2k_gray(bytes).view(), image.view());
}

TEST(Htj2kRoundTrip, ConcurrentCallsGiveTheSameBytes) {
    const GrayImage image = random_gray(256, 256, 21);
    const Bytes reference = encode_htj2k(image.view());
    std::atomic<int> wrong{0};
    std::vector<std::thread> threads;
    for (int t = 0; t < 4; ++t)
        threads.emplace_back([&] {
            for (int i = 0; i < 20; ++i) {
                const Bytes bytes = encode_htj2k(image.view());
                const GrayImage back = decode_htj2k_gray(bytes);
                if (bytes != reference || std::memcmp(back.view().row(0), image.view().row(0), 256 * 256) != 0) ++wrong;
            }
        });
    for (std::thread& t : threads) t.join();
    EXPECT_EQ(wrong, 0);
}

// --- OpenJPH's own command-line tools as the independent decoder and encoder.

std::filesystem::path temp_path(const std::string& name) {
    // One name per process: ctest runs the tests of this program as parallel processes.
    return std::filesystem::path(::testing::TempDir()) / ("codec_htj2k." + std::to_string(::getpid()) + "." + name);
}

void write_bytes(const std::filesystem::path& path, const std::vector<std::uint8_t>& bytes) {
    std::ofstream out(path, std::ios::binary);
    out.write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
}

// A binary PGM (P5) or PPM (P6) of 8-bit samples.
struct Pnm {
    int width = 0, height = 0, channels = 0;
    Bytes samples;
};

Pnm read_pnm(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    std::string magic;
    Pnm pnm;
    int max = 0;
    in >> magic >> pnm.width >> pnm.height >> max;
    in.get();  // the single whitespace before the samples
    EXPECT_TRUE(magic == "P5" || magic == "P6") << path;
    EXPECT_EQ(max, 255);
    pnm.channels = magic == "P6" ? 3 : 1;
    pnm.samples.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    EXPECT_EQ(pnm.samples.size(), std::size_t(pnm.width) * std::size_t(pnm.height) * std::size_t(pnm.channels));
    return pnm;
}

void write_pnm(const std::filesystem::path& path, int width, int height, int channels, const std::uint8_t* samples) {
    std::ofstream out(path, std::ios::binary);
    out << (channels == 3 ? "P6" : "P5") << "\n" << width << " " << height << "\n255\n";
    out.write(reinterpret_cast<const char*>(samples), std::streamsize(width) * height * channels);
}

int run(const std::string& command) {
    const int status = std::system((command + " > /dev/null 2>&1").c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(Htj2kIndependent, OjphExpandDecodesOurGrayAndRgbExactly) {
    const GrayImage gray = random_gray(255, 130, 11);
    const RgbImage rgb = random_rgb(100, 60, 12);
    const auto gray_j2c = temp_path("gray.j2c"), gray_pgm = temp_path("gray.pgm");
    const auto rgb_j2c = temp_path("rgb.j2c"), rgb_ppm = temp_path("rgb.ppm");
    write_bytes(gray_j2c, encode_htj2k(gray.view()));
    write_bytes(rgb_j2c, encode_htj2k(rgb.view()));
    ASSERT_EQ(run("ojph_expand -i " + gray_j2c.string() + " -o " + gray_pgm.string()), 0);
    ASSERT_EQ(run("ojph_expand -i " + rgb_j2c.string() + " -o " + rgb_ppm.string()), 0);
    const Pnm g = read_pnm(gray_pgm), c = read_pnm(rgb_ppm);
    ASSERT_EQ(g.channels, 1);
    ASSERT_EQ(c.channels, 3);
    expect_equal(ConstGrayView(g.samples.data(), g.width, g.height, g.width), gray.view());
    expect_equal(ConstRgbView(reinterpret_cast<const Rgb8*>(c.samples.data()), c.width, c.height, c.width), rgb.view());
    for (const auto& p : {gray_j2c, gray_pgm, rgb_j2c, rgb_ppm}) std::filesystem::remove(p);
}

TEST(Htj2kIndependent, WeDecodeOjphCompressOutputExactly) {
    const GrayImage gray = random_gray(130, 77, 13);
    const RgbImage rgb = random_rgb(64, 48, 14);
    const auto gray_pgm = temp_path("in.pgm"), gray_j2c = temp_path("in_gray.j2c");
    const auto rgb_ppm = temp_path("in.ppm"), rgb_j2c = temp_path("in_rgb.j2c");
    write_pnm(gray_pgm, gray.width(), gray.height(), 1, gray.view().row(0));
    write_pnm(rgb_ppm, rgb.width(), rgb.height(), 3, reinterpret_cast<const std::uint8_t*>(rgb.view().row(0)));
    ASSERT_EQ(run("ojph_compress -reversible true -i " + gray_pgm.string() + " -o " + gray_j2c.string()), 0);
    ASSERT_EQ(run("ojph_compress -reversible true -i " + rgb_ppm.string() + " -o " + rgb_j2c.string()), 0);
    expect_equal(decode_htj2k_gray(codec_test::read_file(gray_j2c)).view(), gray.view());
    expect_equal(decode_htj2k_rgb(codec_test::read_file(rgb_j2c)).view(), rgb.view());
    for (const auto& p : {gray_pgm, gray_j2c, rgb_ppm, rgb_j2c}) std::filesystem::remove(p);
}

// The 9/7 wavelet (ojph_compress's default, lossy): the header check of the decoder lets it through, and
// the pixels come back close.
TEST(Htj2kIndependent, WeDecodeIrreversibleOjphCompressOutput) {
    const RgbImage rgb = random_rgb(64, 48, 15);
    const auto ppm = temp_path("lossy.ppm"), j2c = temp_path("lossy.j2c");
    write_pnm(ppm, rgb.width(), rgb.height(), 3, reinterpret_cast<const std::uint8_t*>(rgb.view().row(0)));
    ASSERT_EQ(run("ojph_compress -qstep 0.001 -i " + ppm.string() + " -o " + j2c.string()), 0);
    const RgbImage back = decode_htj2k_rgb(codec_test::read_file(j2c));
    ASSERT_EQ(back.width(), 64);
    ASSERT_EQ(back.height(), 48);
    long difference = 0;
    for (int y = 0; y < 48; ++y)
        for (int x = 0; x < 64; ++x)
            difference += std::abs(back.at(x, y).r - rgb.at(x, y).r) + std::abs(back.at(x, y).g - rgb.at(x, y).g) +
                          std::abs(back.at(x, y).b - rgb.at(x, y).b);
    EXPECT_LT(double(difference) / (64 * 48 * 3), 2.0);
    for (const auto& p : {ppm, j2c}) std::filesystem::remove(p);
}

}  // namespace
}  // namespace scalestain
