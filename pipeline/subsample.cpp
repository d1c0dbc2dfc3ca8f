#include "pipeline/subsample.hpp"

#include <algorithm>
#include <cstdint>
#include <string>

#include "pipeline/base/error.hpp"

#ifdef __SSE2__
#include <emmintrin.h>
#endif

namespace scalestain {
namespace {

template <typename T>
void check_half_size(ImageView<const T> src, ImageView<T> dst, const char* what) {
    if (dst.width() != half_size(src.width()) || dst.height() != half_size(src.height())) {
        throw Error(ErrorCode::InvalidArgument,
                    std::string(what) + ": destination is " + std::to_string(dst.width()) + "x" +
                        std::to_string(dst.height()) + ", expected " + std::to_string(half_size(src.width())) + "x" +
                        std::to_string(half_size(src.height())) + " for a " + std::to_string(src.width()) + "x" +
                        std::to_string(src.height()) + " source");
    }
}

// Output pixels [begin, end) of one row pair whose both input columns exist.
void max_pairs_scalar(const std::uint8_t* r0, const std::uint8_t* r1, int begin, int end, std::uint8_t* out) {
    for (int x = begin; x < end; ++x) {
        const std::uint8_t a = std::max(r0[2 * x], r0[2 * x + 1]);
        const std::uint8_t b = std::max(r1[2 * x], r1[2 * x + 1]);
        out[x] = std::max(a, b);
    }
}

// Returns how many output pixels it wrote (a multiple of 16, at most `pairs`); the caller finishes the rest.
int max_pairs_simd(const std::uint8_t* r0, const std::uint8_t* r1, int pairs, std::uint8_t* out) {
#ifdef __SSE2__
    // GCC 12 vectorises the scalar pair max only at -O3 (behind an aliasing check), 8x slower at -O2; here
    // the vertical max runs on 32 input bytes and the horizontal max on 16-bit lanes (max of low and high
    // byte), packed back to 16 output bytes.
    const __m128i low_bytes = _mm_set1_epi16(0x00FF);
    int x = 0;
    for (; x + 16 <= pairs; x += 16) {
        const __m128i v0 = _mm_max_epu8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(r0 + 2 * x)),
                                        _mm_loadu_si128(reinterpret_cast<const __m128i*>(r1 + 2 * x)));
        const __m128i v1 = _mm_max_epu8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(r0 + 2 * x + 16)),
                                        _mm_loadu_si128(reinterpret_cast<const __m128i*>(r1 + 2 * x + 16)));
        const __m128i m0 = _mm_max_epu8(_mm_and_si128(v0, low_bytes), _mm_srli_epi16(v0, 8));
        const __m128i m1 = _mm_max_epu8(_mm_and_si128(v1, low_bytes), _mm_srli_epi16(v1, 8));
        _mm_storeu_si128(reinterpret_cast<__m128i*>(out + x), _mm_packus_epi16(m0, m1));
    }
    return x;
#else
    (void)r0, (void)r1, (void)pairs, (void)out;
    return 0;
#endif
}

std::uint8_t mean2(unsigned a, unsigned b) { return std::uint8_t((a + b + 1) / 2); }
std::uint8_t mean4(unsigned a, unsigned b, unsigned c, unsigned d) { return std::uint8_t((a + b + c + d + 2) / 4); }

}  // namespace

void max_subsample_2x2(ConstGrayView src, GrayView dst) {
    check_half_size(src, dst, "max subsampling");
    const int pairs = src.width() / 2;
    const bool odd_column = src.width() % 2 != 0;
    for (int y = 0; y < dst.height(); ++y) {
        const std::uint8_t* r0 = src.row(2 * y);
        // A missing second row is replaced by the first: max(a, a) == a keeps only existing pixels.
        const std::uint8_t* r1 = 2 * y + 1 < src.height() ? src.row(2 * y + 1) : r0;
        std::uint8_t* out = dst.row(y);
        const int done = max_pairs_simd(r0, r1, pairs, out);
        max_pairs_scalar(r0, r1, done, pairs, out);
        if (odd_column) out[pairs] = std::max(r0[2 * pairs], r1[2 * pairs]);
    }
}

void mean_subsample_2x2(ConstRgbView src, RgbView dst) {
    check_half_size(src, dst, "mean subsampling");
    const int pairs = src.width() / 2;
    const bool odd_column = src.width() % 2 != 0;
    for (int y = 0; y < dst.height(); ++y) {
        const Rgb8* r0 = src.row(2 * y);
        Rgb8* out = dst.row(y);
        if (2 * y + 1 < src.height()) {
            const Rgb8* r1 = src.row(2 * y + 1);
            for (int x = 0; x < pairs; ++x) {
                const Rgb8 a = r0[2 * x], b = r0[2 * x + 1], c = r1[2 * x], d = r1[2 * x + 1];
                out[x] = {mean4(a.r, b.r, c.r, d.r), mean4(a.g, b.g, c.g, d.g), mean4(a.b, b.b, c.b, d.b)};
            }
            if (odd_column) {
                const Rgb8 a = r0[2 * pairs], c = r1[2 * pairs];
                out[pairs] = {mean2(a.r, c.r), mean2(a.g, c.g), mean2(a.b, c.b)};
            }
        } else {
            for (int x = 0; x < pairs; ++x) {
                const Rgb8 a = r0[2 * x], b = r0[2 * x + 1];
                out[x] = {mean2(a.r, b.r), mean2(a.g, b.g), mean2(a.b, b.b)};
            }
            if (odd_column) out[pairs] = r0[2 * pairs];
        }
    }
}

}  // namespace scalestain
