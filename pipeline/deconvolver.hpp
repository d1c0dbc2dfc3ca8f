// Colour deconvolution of one stain channel into an 8-bit importance map.
//
// Mapping (fixed per Deconvolver, hence the same at every pyramid level, which keeps R2/R3):
//   OD of a colour component I:  od(I) = -log10(max(I, 1) / 255)        (0 for white, at most log10(255))
//   concentration:               c = od(R)*q0 + od(G)*q1 + od(B)*q2     (q = the channel's inverse column)
//   importance:                  clamp(round(255 * (c - od_background) / (od_full - od_background)), 0, 255)
// It is monotone in c: a pixel with more of the stain never maps lower. max(I, 1) keeps a black component
// finite (the ImageJ plugin uses I + 1 instead; scikit-image clamps I/255 at 1e-6 and divides the OD by 6;
// neither changes the rank order of c).
//
// A conversion's default is the median gate of pipeline/importance_gate.hpp on top of this map: the
// Deconvolver then maps from the gate's floor (0.09), and od_background is the concentration that keeps a
// pixel whatever its neighbours. Without a gate (--gate none), everything below says why 0.17 (0.15 while
// the H-DAB preset's third vector came from the squares rule, whose DAB concentrations are lower):
// od_background is a concentration below which the map is 0: glass, and the faint bleed-through of the
// counterstain that source compression leaves (JPEG chroma errors at the edges of hematoxylin nuclei
// deconvolve into a little of every other stain). The default 0.17 is where the DAB histogram of real H-DAB
// scans has come down from that unstained mode to the floor of the valley before the stained pixels: at
// 1.0x the floor in skimage_ihc.png (floor at 0.17) and 2.7x in the Ki-67 scan qupath_OS-2-ndpi (a flat
// stained plateau), against 12x and 97x at 0.05 (tests/scripts/test_background_cutoff.py). The cut-off
// matters more than it seems, because max-subsampling keeps the upper tail of that noise: on an 8192^2
// synthetic slide, 64 % of the overview of the base sensitivity was non-zero at 0.05, 2.7 % (the DAB
// objects) at 0.15, and the noise had taken most of the derived bytes. 0.15 OD of DAB transmits 76-91 %
// (B, G, R), a pale tan. od_full is the concentration mapped to 255: 1.2 saturates 0.3 % of the pixels of
// skimage_ihc.png. With c in OD units along the unit stain vector, the Spearman correlation of 16x16 block
// means with scikit-image's separate_stains DAB channel is 0.983 (0.9955 at 0.05; the zeros tie), and
// 0.9900 with the default median gate and the cross-product third vector, which `scalestain deconvolve` applies
// (tests/scripts/test_deconvolve_vs_skimage.py).
#pragma once

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string_view>

#include "pipeline/deconvolver_simd.hpp"
#include "pipeline/image.hpp"
#include "pipeline/stain_matrix.hpp"

namespace scalestain {

struct ImportanceRange {
    double od_background = 0.17;
    double od_full = 1.2;

    bool operator==(const ImportanceRange&) const = default;
};

// Immutable after construction; const members are safe to call concurrently from any number of threads.
class Deconvolver {
public:
    // Throws Error(InvalidArgument) when channel >= 3, when the range is not finite or
    // od_full <= od_background, or when range and matrix are so extreme that the importance of some colour
    // exceeds 2^30 grey levels in magnitude (with H-DAB, a range narrower than ~2e-6 OD).
    Deconvolver(const StainMatrix& matrix, std::size_t channel, ImportanceRange range = {});
    // The channel by name (case-insensitive); additionally throws Error(NotFound) for an unknown name.
    Deconvolver(const StainMatrix& matrix, std::string_view channel, ImportanceRange range = {});

    // Writes the importance map of `in` to `out`, the same bytes as importance() of every pixel. Throws
    // Error(InvalidArgument) when sizes differ.
    void run(ConstRgbView in, GrayView out) const;
    // Same, into a new image of in's size.
    GrayImage run(ConstRgbView in) const;

    // The concentration c of the formula above, in double precision (the reference the tables follow).
    double concentration(Rgb8 pixel) const noexcept;
    // One pixel through the same tables as run().
    std::uint8_t importance(Rgb8 pixel) const noexcept {
        // Integer sum and clamp: compilers turn a float clamp into branches, which stained tissue makes
        // unpredictable; the integer one becomes conditional moves. >> floors, the tables carry the +0.5.
        const std::int32_t v = (table_[0][pixel.r] + table_[1][pixel.g] + table_[2][pixel.b]) >> shift_;
        return std::uint8_t(std::clamp(v, std::int32_t{0}, std::int32_t{255}));
    }

    std::size_t channel() const noexcept { return channel_; }
    ImportanceRange range() const noexcept { return range_; }
    // The channel's display colour (StainMatrix::display_colour), for blending.
    Rgb8 colour() const noexcept { return colour_; }
    // How run() deconvolves whole 64-pixel blocks of a row: "avx512-vbmi" when the CPU has it and the
    // tables split into 16-bit words (pipeline/deconvolver_simd.hpp), otherwise "scalar". Row tails are
    // always scalar.
    std::string_view simd_path() const noexcept { return simd_ ? "avx512-vbmi" : "scalar"; }

private:
    // table_[k][I] = 2^shift_ * 255 * od(I) * q_k / (od_full - od_background), rounded, with the offset
    // 2^shift_ * (0.5 - 255 * od_background / (od_full - od_background)) folded into table_[0]: three
    // lookups and two additions per pixel, no logarithm. shift_ is 16 (an error below 1e-4 grey levels)
    // unless the sum could overflow 31 bits, then lower.
    std::array<std::array<std::int32_t, 256>, 3> table_{};
    int shift_ = 0;
    std::optional<detail::SplitTables> split_;  // table_ as byte tables for the vector path
    bool simd_ = false;                         // split_ and a CPU that runs it
    Vec3 column_{};
    ImportanceRange range_{};
    std::size_t channel_ = 0;
    Rgb8 colour_{};
};

}  // namespace scalestain
