// Detail of pipeline/deconvolver: the Deconvolver's int32 tables split into byte tables that AVX-512 VBMI
// looks up 64 pixels at a time (vpermi2b), with the same result as the scalar sum for every colour.
//
// Why split, and why it is exact: the scalar importance is clamp((T0[r] + T1[g] + T2[b]) >> s, 0, 255)
// with int32 tables T and s = Deconvolver::shift_. Write every entry as T = C * 2^d + R with
// C = T >> d (floor) and 0 <= R < 2^d, d = min(s, 14). Then, for a pixel's sums T = T0 + T1 + T2,
// C = C0 + C1 + C2 and R = R0 + R1 + R2 (R < 3 * 2^14 < 2^16: exact in unsigned 16 bits, R >> d <= 2),
//   floor(T / 2^s) = floor(floor(T / 2^d) / 2^(s-d)) = (C + (R >> d)) >> (s - d),
// exactly, with no rounding anywhere. C and R are 16-bit words, each looked up as a low and a high byte
// table (four byte lookups per component). Words add modulo 2^16, so the sum is exact whenever its true
// value C + (R >> d) lies in int16 for every colour; split_tables() checks this with the tables' actual
// minima and maxima and gives no split (the scalar loop runs) when it does not hold. With s = 16, d = 14 the
// sum counts quarter grey levels: H-DAB's DAB channel at the default range spans -452..871 grey levels
// (-1810..3487 in the words, the hematoxylin channel -588..1082), so the words hold ranges down to 0.11 OD
// (0.14 for hematoxylin) wide. The signed-to-unsigned byte pack then saturates to 0..255, which is the scalar clamp.
#pragma once

#include <array>
#include <cstdint>
#include <optional>

#include "pipeline/image.hpp"

namespace scalestain::detail {

struct SplitTables {
    using Bytes = std::array<std::array<std::uint8_t, 256>, 3>;  // [component][intensity]
    alignas(64) Bytes coarse_lo{};                               // low byte of C
    alignas(64) Bytes coarse_hi{};                               // high byte of C
    alignas(64) Bytes fine_lo{};                                 // low byte of R
    alignas(64) Bytes fine_hi{};                                 // high byte of R
    int fine_bits = 0;                                           // d
    int coarse_fraction_bits = 0;                                // s - d
};

// The split of `table` (the Deconvolver's, summed and shifted right by `shift`), or nothing when some
// colour's C + (R >> d) would leave int16 (ranges thousands of grey levels wide).
std::optional<SplitTables> split_tables(const std::array<std::array<std::int32_t, 256>, 3>& table, int shift);

// Whether this CPU runs deconvolve_avx512 (AVX-512 F, BW and VBMI); checked once.
bool avx512_vbmi_available() noexcept;

// Pixels per deconvolve_avx512 block.
inline constexpr int kSimdBlock = 64;

// Deconvolves the first `count` pixels of `src` into `dst`, count a multiple of kSimdBlock; reads exactly
// 3 * count bytes. Only call when avx512_vbmi_available().
void deconvolve_avx512(const SplitTables& tables, const Rgb8* src, std::uint8_t* dst, int count) noexcept;

}  // namespace scalestain::detail
