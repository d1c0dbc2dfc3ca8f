// DICOM RLE Lossless: byte streams written out by hand from PS3.5 G.3 and G.5, the run rules of G.3.1
// checked by a separate PackBits parser, round trips of random, flat and sparse frames, and frames checked
// both ways against pydicom's RLE codec (Debian's /usr/bin/python3).
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <unistd.h>

#include "pipeline/codecs/codec_rle.hpp"
#include "tests/pipeline/codec_test_support.hpp"

namespace scalestain {
namespace {

using codec_test::Bytes;
using codec_test::expect_error;

Bytes header(std::initializer_list<std::uint32_t> offsets) {
    Bytes h(64, 0);
    const auto put = [&](std::size_t at, std::uint32_t v) {
        for (int i = 0; i < 4; ++i) h[at + std::size_t(i)] = std::uint8_t(v >> (8 * i));
    };
    put(0, std::uint32_t(offsets.size()));
    std::size_t at = 4;
    for (std::uint32_t o : offsets) put(at, o), at += 4;
    return h;
}

Bytes gray_frame(const Bytes& segment) {
    Bytes f = header({64});
    f.insert(f.end(), segment.begin(), segment.end());
    return f;
}

GrayImage row_image(const Bytes& pixels) {
    GrayImage image(int(pixels.size()), 1);
    std::copy(pixels.begin(), pixels.end(), image.data());
    return image;
}

Bytes encode(ConstGrayView view) {
    Bytes out;
    encode_rle(view, out);
    return out;
}

// Expected PackBits bytes of single rows, worked out from the rules of G.3.1.
TEST(CodecRle, EncodesRowsAsTheStandardDescribes) {
    struct Case {
        Bytes pixels;
        Bytes segment;
    };
    const std::vector<Case> cases = {
        {{7}, {0x00, 7}},                                // one literal byte
        {{5, 5, 5, 5}, {0xFD, 5}},                       // replicate run of 4: count byte -3
        {{1, 2, 3}, {0x02, 1, 2, 3}},                    // literal of 3
        {{1, 2, 2, 3}, {0x03, 1, 2, 2, 3, 0}},           // a 2-byte repeat after a literal joins it; pad
        {{2, 2, 3, 4}, {0xFF, 2, 0x01, 3, 4, 0}},        // a leading 2-byte repeat is a replicate run
        {{1, 2, 2, 2, 3}, {0x00, 1, 0xFE, 2, 0x00, 3}},  // a 3-byte repeat is always a replicate run
    };
    for (const Case& c : cases) {
        SCOPED_TRACE(::testing::PrintToString(c.pixels));
        EXPECT_EQ(encode(row_image(c.pixels).view()), gray_frame(c.segment));
    }
}

TEST(CodecRle, SplitsLongRunsAt128) {
    EXPECT_EQ(encode(GrayImage(130, 1).view()), gray_frame({0x81, 0, 0xFF, 0}));  // 128 + 2
    EXPECT_EQ(encode(GrayImage(129, 1).view()), gray_frame({0x81, 0, 0x00, 0}));  // 128 + a literal of 1
    Bytes ramp(200);
    for (std::size_t i = 0; i < ramp.size(); ++i) ramp[i] = std::uint8_t(i);
    Bytes segment = {0x7F};
    segment.insert(segment.end(), ramp.begin(), ramp.begin() + 128);
    segment.push_back(71);
    segment.insert(segment.end(), ramp.begin() + 128, ramp.end());
    EXPECT_EQ(encode(row_image(ramp).view()), gray_frame(segment));
}

TEST(CodecRle, EncodesEachRowSeparately) {
    // 3x2 zeros: one replicate run per row, not one of 6.
    EXPECT_EQ(encode(GrayImage(3, 2).view()), gray_frame({0xFE, 0, 0xFE, 0}));
}

TEST(CodecRle, EncodesRgbAsThreePlanes) {
    RgbImage image(2, 1);
    image.at(0, 0) = {1, 2, 3};
    image.at(1, 0) = {1, 5, 6};
    Bytes out;
    encode_rle(image.view(), out);
    Bytes expected = header({64, 66, 70});
    for (std::uint8_t b : {0xFF, 1, /* G */ 0x01, 2, 5, 0, /* B */ 0x01, 3, 6, 0}) expected.push_back(b);
    EXPECT_EQ(out, expected);
    EXPECT_EQ(decode_rle_rgb(out, 2, 1), image);
}

TEST(CodecRle, DecodesWhatOtherEncodersMayWrite) {
    // -128 is a no-op, runs may cross rows, and one padding byte may follow.
    const GrayImage image = decode_rle_gray(gray_frame({0x80, 0xFB, 9, 0x80, 0x01, 4, 5, 0}), 4, 2);
    const Bytes expected = {9, 9, 9, 9, 9, 9, 4, 5};
    EXPECT_EQ(Bytes(image.data(), image.data() + image.size_bytes()), expected);
    EXPECT_EQ(image.width(), 4);
    EXPECT_EQ(image.height(), 2);
}

TEST(CodecRle, RejectsCorruptFrames) {
    const ErrorCode corrupt = ErrorCode::CorruptData;
    expect_error(corrupt, "RLE: ", [] { decode_rle_gray(Bytes(63, 0), 1, 1); });           // short header
    expect_error(corrupt, "RLE: ", [] { decode_rle_gray(gray_frame({0x01, 1}), 2, 1); });  // literal cut short
    expect_error(corrupt, "RLE: ", [] { decode_rle_gray(gray_frame({0xFF}), 2, 1); });     // replicate cut short
    expect_error(corrupt, "RLE: ", [] { decode_rle_gray(gray_frame({0x00, 1}), 2, 1); });  // plane incomplete
    expect_error(corrupt, "RLE: ", [] { decode_rle_gray(gray_frame({0xFD, 1}), 2, 1); });  // run past the plane
    expect_error(corrupt, "RLE: ", [] { decode_rle_gray(gray_frame({0x02, 1, 2, 3}), 2, 1); });
    expect_error(corrupt, "RLE: ", [] { decode_rle_gray(gray_frame({0xFF, 1, 0, 0}), 2, 1); });  // 2 extra bytes
    Bytes three = header({64, 66, 68});
    for (std::uint8_t b : {0x00, 1, 0x00, 2, 0x00, 3}) three.push_back(b);
    expect_error(corrupt, "RLE: ", [&] { decode_rle_gray(three, 1, 1); });  // RGB frame read as gray
    EXPECT_EQ(decode_rle_rgb(three, 1, 1).at(0, 0), (Rgb8{1, 2, 3}));
    Bytes backwards = three;
    backwards[8] = 60;  // second offset before the first
    expect_error(corrupt, "RLE: ", [&] { decode_rle_rgb(backwards, 1, 1); });
    Bytes beyond = three;
    beyond[12] = 200;  // third segment starts past the end
    expect_error(corrupt, "RLE: ", [&] { decode_rle_rgb(beyond, 1, 1); });
    Bytes first = gray_frame({0x00, 1});
    first[4] = 66;
    expect_error(corrupt, "RLE: ", [&] { decode_rle_gray(first, 1, 1); });
    Bytes unused = gray_frame({0x00, 1});
    unused[8] = 66;
    expect_error(corrupt, "RLE: ", [&] { decode_rle_gray(unused, 1, 1); });
    expect_error(ErrorCode::InvalidArgument, "RLE: ", [] { decode_rle_gray(gray_frame({0x00, 1}), 0, 1); });
    expect_error(ErrorCode::InvalidArgument, "RLE: ", [] { encode(GrayImage(70000, 1).view()); });
}

// A PackBits parser independent of the decoder, asserting the encoder's rules: no run crosses a row, no
// repeat of three or more bytes inside a literal run, a segment of even length.
void expect_rules(const Bytes& frame, int width, int height, int samples) {
    ASSERT_GE(frame.size(), 64u);
    ASSERT_EQ(frame[0], samples);
    ASSERT_EQ(frame.size() % 2, 0u);
    std::vector<std::size_t> offsets;
    for (int s = 0; s < samples; ++s)
        offsets.push_back(std::size_t(frame[4 + 4 * s]) | std::size_t(frame[5 + 4 * s]) << 8 |
                          std::size_t(frame[6 + 4 * s]) << 16);
    offsets.push_back(frame.size());
    for (int s = 0; s < samples; ++s) {
        ASSERT_EQ(offsets[std::size_t(s)] % 2, 0u);
        std::size_t i = offsets[std::size_t(s)];
        for (int y = 0; y < height; ++y) {
            int x = 0;
            while (x < width) {
                ASSERT_LT(i, offsets[std::size_t(s) + 1]);
                const int n = int(std::int8_t(frame[i++]));
                ASSERT_NE(n, -128);
                const int count = n >= 0 ? n + 1 : 1 - n;
                ASSERT_LE(x + count, width) << "a run crosses row " << y;
                if (n >= 0) {
                    for (int k = 0; k + 2 < count; ++k)
                        ASSERT_FALSE(frame[i + std::size_t(k)] == frame[i + std::size_t(k) + 1] &&
                                     frame[i + std::size_t(k)] == frame[i + std::size_t(k) + 2])
                            << "a 3-byte repeat inside a literal, row " << y;
                    i += std::size_t(count);
                } else {
                    ++i;
                }
                x += count;
            }
        }
        ASSERT_LE(offsets[std::size_t(s) + 1] - i, 1u);
    }
}

GrayImage random_gray(int w, int h, std::mt19937& rng) {
    GrayImage image(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) image.at(x, y) = std::uint8_t(rng() % 5 == 0 ? 7 : rng());  // some repeats
    return image;
}

// Mostly 0 with a few bright disks, as the map of a sparse stain.
GrayImage sparse_gray(int w, int h, std::mt19937& rng) {
    GrayImage image(w, h);
    for (int d = 0; d < 4; ++d) {
        const int cx = int(rng() % unsigned(w)), cy = int(rng() % unsigned(h)), r = 1 + int(rng() % 12);
        for (int y = std::max(0, cy - r); y < std::min(h, cy + r + 1); ++y)
            for (int x = std::max(0, cx - r); x < std::min(w, cx + r + 1); ++x)
                if ((x - cx) * (x - cx) + (y - cy) * (y - cy) <= r * r)
                    image.at(x, y) = std::uint8_t(100 + rng() % 156);
    }
    return image;
}

const std::array<std::pair<int, int>, 4> kSizes = {{{1, 1}, {3, 5}, {257, 129}, {256, 256}}};

TEST(CodecRle, GrayRoundTripsKeepEveryPixel) {
    std::mt19937 rng(1);
    for (auto [w, h] : kSizes) {
        SCOPED_TRACE(std::to_string(w) + "x" + std::to_string(h));
        for (const GrayImage& image : {random_gray(w, h, rng), sparse_gray(w, h, rng), GrayImage(w, h, 200)}) {
            const Bytes frame = encode(image.view());
            expect_rules(frame, w, h, 1);
            EXPECT_LE(frame.size(), rle_max_encoded_bytes(w, h, 1));
            EXPECT_EQ(decode_rle_gray(frame, w, h), image);
        }
    }
    // A flat 256x256 frame is two replicate runs a row.
    EXPECT_EQ(encode(GrayImage(256, 256, 200).view()).size(), 64u + 256u * 4u);
}

TEST(CodecRle, RgbRoundTripsAndStridedViews) {
    std::mt19937 rng(2);
    for (auto [w, h] : kSizes) {
        SCOPED_TRACE(std::to_string(w) + "x" + std::to_string(h));
        RgbImage image(w, h);
        const GrayImage r = random_gray(w, h, rng), g = sparse_gray(w, h, rng);
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x) image.at(x, y) = {r.at(x, y), g.at(x, y), std::uint8_t(x / 3)};
        Bytes frame;
        encode_rle(image.view(), frame);
        expect_rules(frame, w, h, 3);
        EXPECT_LE(frame.size(), rle_max_encoded_bytes(w, h, 3));
        EXPECT_EQ(decode_rle_rgb(frame, w, h), image);
    }
    // A view inside a larger image encodes like a copy of it.
    const GrayImage big = random_gray(300, 200, rng);
    GrayImage part(100, 50);
    copy_pixels(big.view().sub(7, 11, 100, 50), part.view());
    EXPECT_EQ(encode(big.view().sub(7, 11, 100, 50)), encode(part.view()));
}

std::string run(const std::string& command) {
    std::string output;
    FILE* pipe = popen((command + " 2>&1").c_str(), "r");
    if (pipe == nullptr) return "popen failed";
    std::array<char, 4096> buffer{};
    while (std::size_t n = std::fread(buffer.data(), 1, buffer.size(), pipe)) output.append(buffer.data(), n);
    pclose(pipe);
    return output;
}

void write_bytes(const std::filesystem::path& path, const std::uint8_t* data, std::size_t size) {
    std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(data), std::streamsize(size));
}

class CodecRlePydicom : public ::testing::Test {
protected:
    void SetUp() override {
        if (!std::filesystem::exists("/usr/bin/python3") ||
            run("/usr/bin/python3 -c 'import pydicom.pixel_data_handlers.rle_handler, numpy; print(1)'") != "1\n")
            GTEST_SKIP() << "Debian's python3 with pydicom and numpy is needed";
        dir_ = std::filesystem::temp_directory_path() / ("scalestain_rle_" + std::to_string(::getpid()));
        std::filesystem::create_directories(dir_);
    }
    void TearDown() override {
        std::error_code ec;
        std::filesystem::remove_all(dir_, ec);
    }
    std::filesystem::path dir_;
};

// pydicom's own RLE decoder reads our frames back to the same pixels; our decoder reads pydicom's frames.
TEST_F(CodecRlePydicom, FramesDecodeTheSameInBothCodecs) {
    std::mt19937 rng(3);
    for (auto [w, h] : kSizes) {
        SCOPED_TRACE(std::to_string(w) + "x" + std::to_string(h));
        for (const GrayImage& image : {random_gray(w, h, rng), sparse_gray(w, h, rng)}) {
            const Bytes frame = encode(image.view());
            write_bytes(dir_ / "ours.rle", frame.data(), frame.size());
            write_bytes(dir_ / "pixels.raw", image.data(), image.size_bytes());
            const std::string script =
                "/usr/bin/python3 -c 'import sys, numpy as np\n"
                "from pydicom.pixel_data_handlers.rle_handler import _rle_decode_frame, rle_encode_frame\n"
                "d, w, h = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])\n"
                "want = np.fromfile(d + \"/pixels.raw\", dtype=np.uint8)\n"
                "got = np.frombuffer(_rle_decode_frame(open(d + \"/ours.rle\", \"rb\").read(), h, w, 1, 8), np.uint8)\n"
                "print(\"same\" if np.array_equal(got, want) else \"differ\")\n"
                "open(d + \"/theirs.rle\", \"wb\").write(rle_encode_frame(want.reshape(h, w)))' " +
                dir_.string() + " " + std::to_string(w) + " " + std::to_string(h);
            EXPECT_EQ(run(script), "same\n");
            const Bytes theirs = codec_test::read_file(dir_ / "theirs.rle");
            EXPECT_EQ(decode_rle_gray(theirs, w, h), image);
        }
    }
}

}  // namespace
}  // namespace scalestain
