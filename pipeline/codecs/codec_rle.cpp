#include "pipeline/codecs/codec_rle.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <cstring>
#include <string>

#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

constexpr std::size_t kHeaderBytes = 64;
constexpr std::size_t kMaxSegments = 15;
constexpr std::size_t kMaxRun = 128;
constexpr std::uint64_t kOnes = 0x0101010101010101ull;
constexpr std::uint64_t kHighBits = 0x8080808080808080ull;

std::uint64_t load64(const std::uint8_t* p) noexcept {
    std::uint64_t v;
    std::memcpy(&v, p, sizeof v);
    return v;
}

// Index of the lowest-addressed nonzero byte of a word loaded with load64 (the word is nonzero).
std::size_t first_nonzero_byte(std::uint64_t word) noexcept {
    if constexpr (std::endian::native == std::endian::little) return std::size_t(std::countr_zero(word)) / 8;
    else return std::size_t(std::countl_zero(word)) / 8;
}

// Length of the run of bytes equal to p[0], at most `limit` (>= 1).
std::size_t run_length(const std::uint8_t* p, std::size_t limit) noexcept {
    const std::uint64_t pattern = kOnes * p[0];
    std::size_t n = 1;
    for (; n + 8 <= limit; n += 8)
        if (const std::uint64_t diff = load64(p + n) ^ pattern) return n + first_nonzero_byte(diff);
    while (n < limit && p[n] == p[0]) ++n;
    return n;
}

// The first k >= from with p[k] == p[k + 1] and k + 1 < n, or n when there is none. Eight neighbour pairs
// per step: a zero byte of p[k..k+7] ^ p[k+1..k+8] is a pair; the zero-byte test may flag bytes above a
// true zero byte, never below, so its lowest flag is exact.
std::size_t next_pair(const std::uint8_t* p, std::size_t from, std::size_t n) noexcept {
    std::size_t k = from;
    for (; k + 9 <= n; k += 8) {
        const std::uint64_t x = load64(p + k) ^ load64(p + k + 1);
        if (const std::uint64_t zero = (x - kOnes) & ~x & kHighBits) return k + first_nonzero_byte(zero);
    }
    for (; k + 1 < n; ++k)
        if (p[k] == p[k + 1]) return k;
    return n;
}

std::uint8_t* put_literal(const std::uint8_t* src, std::size_t length, std::uint8_t* out) noexcept {
    while (length > 0) {
        const std::size_t count = std::min(length, kMaxRun);
        *out++ = std::uint8_t(count - 1);
        std::memcpy(out, src, count);
        out += count;
        src += count;
        length -= count;
    }
    return out;
}

// PackBits of one row of n bytes (see the header for the run rules). Returns the end of what was written,
// at most n + ceil(n / 128) bytes.
std::uint8_t* encode_row(const std::uint8_t* p, std::size_t n, std::uint8_t* out) noexcept {
    std::size_t literal = 0;  // start of the pending literal run
    std::size_t i = 0;
    while (i < n) {
        const std::size_t k = next_pair(p, i, n);
        if (k == n) break;
        std::size_t run = run_length(p + k, n - k);
        if (run == 2 && k > literal) {  // as cheap inside the literal as on its own, and keeps it going
            i = k + 2;
            continue;
        }
        out = put_literal(p + literal, k - literal, out);
        std::size_t at = k;
        while (run >= 2) {
            const std::size_t count = std::min(run, kMaxRun);
            *out++ = std::uint8_t(1 - int(count));
            *out++ = p[k];
            at += count;
            run -= count;
        }
        literal = i = at;  // a single byte left over from a run of 129, 257, ... starts the next literal
    }
    return put_literal(p + literal, n - literal, out);
}

void put32(std::uint8_t* at, std::uint32_t v) noexcept {
    for (int i = 0; i < 4; ++i) at[i] = std::uint8_t(v >> (8 * i));
}

std::uint32_t get32(const std::uint8_t* at) noexcept {
    return std::uint32_t(at[0]) | std::uint32_t(at[1]) << 8 | std::uint32_t(at[2]) << 16 | std::uint32_t(at[3]) << 24;
}

void check_size(int width, int height) {
    if (width < 1 || width > 65535 || height < 1 || height > 65535)
        throw Error(ErrorCode::InvalidArgument,
                    "RLE: frame size " + std::to_string(width) + "x" + std::to_string(height) + " is outside 1..65535");
}

// Encodes `samples` planes; row(plane, y, scratch) returns the bytes of row y of a plane, which it may
// gather into `scratch` (width bytes).
template <typename RowOf>
void encode_planes(int width, int height, int samples, RowOf row_of, std::vector<std::uint8_t>& out) {
    check_size(width, height);
    out.resize(rle_max_encoded_bytes(width, height, samples));
    std::uint8_t* const base = out.data();
    std::memset(base, 0, kHeaderBytes);
    put32(base, std::uint32_t(samples));
    std::vector<std::uint8_t> scratch(samples > 1 ? std::size_t(width) : 0);  // planes gathered from RGB rows
    std::uint8_t* at = base + kHeaderBytes;
    for (int s = 0; s < samples; ++s) {
        put32(base + 4 + 4 * s, std::uint32_t(at - base));
        for (int y = 0; y < height; ++y) at = encode_row(row_of(s, y, scratch.data()), std::size_t(width), at);
        if ((at - base) & 1) *at++ = 0;
    }
    out.resize(std::size_t(at - base));
}

[[noreturn]] void corrupt(const std::string& what) { throw Error(ErrorCode::CorruptData, "RLE: " + what); }

// The segments of a frame of `samples` segments, each checked to lie inside the frame.
std::array<std::span<const std::uint8_t>, 3> segments(std::span<const std::uint8_t> frame, std::size_t samples) {
    if (frame.size() < kHeaderBytes)
        corrupt("frame of " + std::to_string(frame.size()) + " bytes is shorter than the 64-byte header");
    const std::uint32_t count = get32(frame.data());
    if (count != samples)
        corrupt("frame has " + std::to_string(count) + " segments, expected " + std::to_string(samples));
    std::array<std::uint32_t, kMaxSegments + 1> offsets{};
    for (std::size_t i = 0; i < kMaxSegments; ++i) offsets[i] = get32(frame.data() + 4 + 4 * i);
    if (offsets[0] != kHeaderBytes) corrupt("first segment offset is " + std::to_string(offsets[0]) + ", not 64");
    for (std::size_t i = samples; i < kMaxSegments; ++i)
        if (offsets[i] != 0) corrupt("offset of unused segment " + std::to_string(i + 1) + " is not 0");
    offsets[samples] = std::uint32_t(std::min<std::size_t>(frame.size(), 0xFFFFFFFFu));
    std::array<std::span<const std::uint8_t>, 3> result;
    for (std::size_t i = 0; i < samples; ++i) {
        if (offsets[i + 1] <= offsets[i] || offsets[i + 1] > frame.size())
            corrupt("segment " + std::to_string(i + 1) + " would span bytes " + std::to_string(offsets[i]) + " to " +
                    std::to_string(offsets[i + 1]) + " of a frame of " + std::to_string(frame.size()) + " bytes");
        result[i] = frame.subspan(offsets[i], offsets[i + 1] - offsets[i]);
    }
    return result;
}

// Decodes one segment into exactly `size` bytes at `out` (PS3.5 G.3.2; -128 is a no-op).
void decode_segment(std::span<const std::uint8_t> segment, std::size_t index, std::uint8_t* out, std::size_t size) {
    const std::uint8_t* in = segment.data();
    const std::size_t length = segment.size();
    std::size_t i = 0;
    std::size_t o = 0;
    const auto fail = [&](const char* what) {
        corrupt("segment " + std::to_string(index + 1) + " " + what + " after " + std::to_string(o) + " of " +
                std::to_string(size) + " bytes");
    };
    while (o < size) {
        if (i >= length) fail("is truncated");
        const int n = int(std::int8_t(in[i++]));
        if (n >= 0) {
            const std::size_t count = std::size_t(n) + 1;
            if (count > length - i) fail("is truncated in a literal run");
            if (count > size - o) fail("runs past the plane");
            std::memcpy(out + o, in + i, count);
            i += count;
            o += count;
        } else if (n != -128) {
            const std::size_t count = std::size_t(1 - n);
            if (i >= length) fail("is truncated in a replicate run");
            if (count > size - o) fail("runs past the plane");
            std::memset(out + o, in[i++], count);
            o += count;
        }
    }
    if (length - i > 1)
        corrupt("segment " + std::to_string(index + 1) + " has " + std::to_string(length - i) +
                " bytes after its plane of " + std::to_string(size) + " bytes");
}

}  // namespace

std::size_t rle_max_encoded_bytes(int width, int height, int samples) noexcept {
    const std::size_t w = std::size_t(std::max(width, 0));
    const std::size_t row = w + (w + kMaxRun - 1) / kMaxRun;
    return kHeaderBytes + std::size_t(std::max(samples, 0)) * (std::size_t(std::max(height, 0)) * row + 1);
}

void encode_rle(ConstGrayView frame, std::vector<std::uint8_t>& out) {
    encode_planes(
        frame.width(), frame.height(), 1, [&](int, int y, std::uint8_t*) { return frame.row(y); }, out);
}

void encode_rle(ConstRgbView frame, std::vector<std::uint8_t>& out) {
    encode_planes(
        frame.width(), frame.height(), 3,
        [&](int s, int y, std::uint8_t* scratch) {
            const Rgb8* row = frame.row(y);
            const std::uint8_t* bytes = reinterpret_cast<const std::uint8_t*>(row) + s;
            for (int x = 0; x < frame.width(); ++x) scratch[x] = bytes[3 * x];
            return static_cast<const std::uint8_t*>(scratch);
        },
        out);
}

GrayImage decode_rle_gray(std::span<const std::uint8_t> frame, int width, int height) {
    check_size(width, height);
    const auto parts = segments(frame, 1);
    GrayImage image(width, height);
    decode_segment(parts[0], 0, image.data(), image.size_bytes());
    return image;
}

RgbImage decode_rle_rgb(std::span<const std::uint8_t> frame, int width, int height) {
    check_size(width, height);
    const auto parts = segments(frame, 3);
    const std::size_t plane = std::size_t(width) * std::size_t(height);
    std::vector<std::uint8_t> planes(3 * plane);
    for (std::size_t s = 0; s < 3; ++s) decode_segment(parts[s], s, planes.data() + s * plane, plane);
    RgbImage image(width, height);
    Rgb8* out = image.data();
    for (std::size_t i = 0; i < plane; ++i) out[i] = {planes[i], planes[plane + i], planes[2 * plane + i]};
    return image;
}

}  // namespace scalestain
