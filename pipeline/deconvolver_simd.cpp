#include "pipeline/deconvolver_simd.hpp"

#include <immintrin.h>

#include <algorithm>
#include <limits>

namespace scalestain::detail {

std::optional<SplitTables> split_tables(const std::array<std::array<std::int32_t, 256>, 3>& table, int shift) {
    SplitTables split;
    split.fine_bits = std::min(shift, 14);
    split.coarse_fraction_bits = shift - split.fine_bits;
    const std::int32_t fine_mask = (std::int32_t{1} << split.fine_bits) - 1;
    // The true C + (R >> d) over all 2^24 colours spans exactly [sum of the components' minima of C,
    // sum of their maxima + (R >> d)], since each component indexes its own table; R >> d <= 2.
    long lowest = 0;
    long highest = 2;
    for (int k = 0; k < 3; ++k) {
        std::int32_t lo = std::numeric_limits<std::int32_t>::max();
        std::int32_t hi = std::numeric_limits<std::int32_t>::min();
        for (int i = 0; i < 256; ++i) {
            const std::int32_t coarse = table[k][i] >> split.fine_bits;  // floor (C++20 arithmetic shift)
            const std::int32_t fine = table[k][i] & fine_mask;           // T - C * 2^d, in [0, 2^d)
            lo = std::min(lo, coarse);
            hi = std::max(hi, coarse);
            // Stored modulo 2^16: the sum of the three words is exact once the check below holds.
            const auto coarse_word = std::uint16_t(coarse);
            split.coarse_lo[k][i] = std::uint8_t(coarse_word & 0xff);
            split.coarse_hi[k][i] = std::uint8_t(coarse_word >> 8);
            split.fine_lo[k][i] = std::uint8_t(fine & 0xff);
            split.fine_hi[k][i] = std::uint8_t(fine >> 8);
        }
        lowest += lo;
        highest += hi;
    }
    if (lowest < std::numeric_limits<std::int16_t>::min() || highest > std::numeric_limits<std::int16_t>::max())
        return std::nullopt;
    return split;
}

bool avx512_vbmi_available() noexcept {
    // libgcc's check includes the OS saving the zmm state (XCR0). The explicit init makes it valid in static
    // initialisers that run before libgcc's own constructor (a Deconvolver at namespace scope).
    static const bool available = [] {
        __builtin_cpu_init();
        return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
               __builtin_cpu_supports("avx512vbmi");
    }();
    return available;
}

namespace {

#define SCALESTAIN_AVX512_VBMI __attribute__((target("avx512f,avx512bw,avx512vbmi")))

// Byte positions of component c of pixels 0..63 in 192 bytes of packed RGB: 3 * j + c. The first
// permute takes those below 128 from the first two vectors, the second the rest from the third.
struct Deinterleave {
    alignas(64) std::array<std::uint8_t, 64> from_first_two{};
    alignas(64) std::array<std::uint8_t, 64> from_third{};
    std::uint64_t in_third = 0;
};

constexpr Deinterleave deinterleave(int component) {
    Deinterleave d;
    for (int j = 0; j < kSimdBlock; ++j) {
        const int position = 3 * j + component;
        if (position < 128) {
            d.from_first_two[j] = std::uint8_t(position);
        } else {
            d.from_third[j] = std::uint8_t(position - 128);
            d.in_third |= std::uint64_t{1} << j;
        }
    }
    return d;
}

constexpr std::array<Deinterleave, 3> kDeinterleave{deinterleave(0), deinterleave(1), deinterleave(2)};

SCALESTAIN_AVX512_VBMI inline __m512i component(const Deinterleave& d, __m512i a, __m512i b, __m512i c) {
    const __m512i first = _mm512_permutex2var_epi8(a, _mm512_load_si512(d.from_first_two.data()), b);
    return _mm512_mask_permutexvar_epi8(first, d.in_third, _mm512_load_si512(d.from_third.data()), c);
}

// table[index] for 64 byte indices: entries 0..127 and 128..255 by two 7-bit permutes, chosen by bit 7.
SCALESTAIN_AVX512_VBMI inline __m512i lookup(const std::array<std::uint8_t, 256>& table, __m512i index,
                                             __mmask64 upper) {
    const std::uint8_t* t = table.data();
    const __m512i lower_half = _mm512_permutex2var_epi8(_mm512_load_si512(t), index, _mm512_load_si512(t + 64));
    const __m512i upper_half = _mm512_permutex2var_epi8(_mm512_load_si512(t + 128), index, _mm512_load_si512(t + 192));
    return _mm512_mask_blend_epi8(upper, lower_half, upper_half);
}

}  // namespace

SCALESTAIN_AVX512_VBMI void deconvolve_avx512(const SplitTables& tables, const Rgb8* src, std::uint8_t* dst,
                                              int count) noexcept {
    const __m128i fine_bits = _mm_cvtsi32_si128(tables.fine_bits);
    const __m128i fraction_bits = _mm_cvtsi32_si128(tables.coarse_fraction_bits);
    const auto* in = reinterpret_cast<const std::uint8_t*>(src);
    for (int x = 0; x < count; x += kSimdBlock, in += 3 * kSimdBlock, dst += kSimdBlock) {
        const __m512i a = _mm512_loadu_si512(in);
        const __m512i b = _mm512_loadu_si512(in + 64);
        const __m512i c = _mm512_loadu_si512(in + 128);
        // Words of pixels 0-7, 16-23, 32-39, 48-55 (unpacklo) and the others (unpackhi): the order the
        // final pack undoes.
        __m512i coarse_lo = _mm512_setzero_si512();
        __m512i coarse_hi = _mm512_setzero_si512();
        __m512i fine_lo = _mm512_setzero_si512();
        __m512i fine_hi = _mm512_setzero_si512();
        for (int k = 0; k < 3; ++k) {
            const __m512i index = component(kDeinterleave[k], a, b, c);
            const __mmask64 upper = _mm512_movepi8_mask(index);
            const __m512i cl = lookup(tables.coarse_lo[k], index, upper);
            const __m512i ch = lookup(tables.coarse_hi[k], index, upper);
            const __m512i fl = lookup(tables.fine_lo[k], index, upper);
            const __m512i fh = lookup(tables.fine_hi[k], index, upper);
            coarse_lo = _mm512_add_epi16(coarse_lo, _mm512_unpacklo_epi8(cl, ch));
            coarse_hi = _mm512_add_epi16(coarse_hi, _mm512_unpackhi_epi8(cl, ch));
            fine_lo = _mm512_add_epi16(fine_lo, _mm512_unpacklo_epi8(fl, fh));
            fine_hi = _mm512_add_epi16(fine_hi, _mm512_unpackhi_epi8(fl, fh));
        }
        // (C + (R >> d)) >> (s - d), then the saturating pack is the clamp to 0..255.
        const __m512i lo =
            _mm512_sra_epi16(_mm512_add_epi16(coarse_lo, _mm512_srl_epi16(fine_lo, fine_bits)), fraction_bits);
        const __m512i hi =
            _mm512_sra_epi16(_mm512_add_epi16(coarse_hi, _mm512_srl_epi16(fine_hi, fine_bits)), fraction_bits);
        _mm512_storeu_si512(dst, _mm512_packus_epi16(lo, hi));
    }
}

}  // namespace scalestain::detail
