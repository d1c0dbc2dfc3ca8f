// Helpers shared by the codec tests: random images, reading a file, finding the first compressed frame of a DICOM file,
// and checking the code and message prefix of a thrown Error.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <source_location>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "error_code.hpp"
#include "pipeline/base/error.hpp"
#include "pipeline/image.hpp"

namespace scalestain::codec_test {

using Bytes = std::vector<std::uint8_t>;

// A real input by its path under ../shared/data/real, preferring the project's own copy in tests/data
// (tests/data/ORIGIN.md) so the test runs where ../shared is absent.
inline std::filesystem::path shared_data(const char* name) {
    const std::filesystem::path own(SCALESTAIN_TEST_DATA);
    const std::filesystem::path file = std::filesystem::path(name).filename();
    for (const auto& candidate : {own / name, own / "dicom" / file, own / file})
        if (std::filesystem::exists(candidate)) return candidate;
    return std::filesystem::path(SCALESTAIN_SHARED_DATA) / name;
}

// Images of uniformly random samples: the worst case for every codec, and no two alike across seeds.
inline GrayImage random_gray(int w, int h, unsigned seed) {
    std::mt19937 rng(seed);
    GrayImage image(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) image.at(x, y) = std::uint8_t(rng());
    return image;
}

inline RgbImage random_rgb(int w, int h, unsigned seed) {
    std::mt19937 rng(seed);
    RgbImage image(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) image.at(x, y) = {std::uint8_t(rng()), std::uint8_t(rng()), std::uint8_t(rng())};
    return image;
}

inline Bytes read_file(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    return Bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// The first encapsulated frame of a DICOM file: the item (FFFE,E000, 32-bit little-endian length) whose value
// starts with `magic`. Returns an empty span when there is none.
inline std::span<const std::uint8_t> first_frame(const Bytes& file, std::span<const std::uint8_t> magic) {
    auto start = std::search(file.begin(), file.end(), magic.begin(), magic.end());
    if (start == file.end() || start - file.begin() < 8) return {};
    const std::size_t offset = std::size_t(start - file.begin());
    const std::uint8_t item_tag[] = {0xFE, 0xFF, 0x00, 0xE0};
    if (!std::equal(std::begin(item_tag), std::end(item_tag), file.begin() + std::ptrdiff_t(offset - 8))) return {};
    const std::size_t length = std::size_t(file[offset - 4]) | std::size_t(file[offset - 3]) << 8 |
                               std::size_t(file[offset - 2]) << 16 | std::size_t(file[offset - 1]) << 24;
    if (offset + length > file.size()) return {};
    return std::span(file).subspan(offset, length);
}

// Runs f, which must throw an Error with `code` whose message starts with `prefix` (the codec's name).
template <typename F>
void expect_error(ErrorCode code, const std::string& prefix, F&& f,
                  std::source_location where = std::source_location::current()) {
    SCOPED_TRACE(::testing::Message() << "called from line " << where.line());
    const test::ThrownError e = test::error_of(std::forward<F>(f));
    EXPECT_EQ(e.code, code) << e.message;
    EXPECT_EQ(e.message.rfind(prefix, 0), 0u) << e.message;
}

// expect_error with the message prefix of one codec, for the test file of that codec:
//   constexpr codec_test::ErrorsOf expect_error{"PNG: "};
//   expect_error(ErrorCode::CorruptData, [] { decode_png_gray({}); });
struct ErrorsOf {
    std::string_view prefix;

    template <typename F>
    void operator()(ErrorCode code, F&& f, std::source_location where = std::source_location::current()) const {
        expect_error(code, std::string(prefix), std::forward<F>(f), where);
    }
};

}  // namespace scalestain::codec_test
