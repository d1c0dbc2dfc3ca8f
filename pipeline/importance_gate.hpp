// A spatial gate on the importance map: weakly stained cells kept, the counterstain's compression noise not.
//
// A single cut-off cannot separate the two: faint DAB nuclei (0.10-0.22 OD) overlap the upper tail of the
// noise that JPEG chroma errors leave around hematoxylin nuclei, but the nuclei are spatially coherent and
// the noise is speckle. With the median gate, the map is
//   m(p) = the Deconvolver's importance of p with the range [od_floor, od_full]   (linear in p's own OD)
//   out(p) = m(p)  if c(p) >= od_background (strong stain is always kept, as without a gate)
//                  or the median of c over the size x size neighbourhood of p is >= od_floor
//            0     otherwise.
// The kept value is the pixel's own, so the map stays a pointwise monotone function of c wherever it is
// non-zero, and max-subsampling keeps R1 and R2 exact on it. Since m is monotone in c and 0 exactly below
// the floor, "median of c >= od_floor" is "at least half the neighbourhood (size^2 / 2 rounded up) has
// m > 0": a count, no sort. Pixels beyond the image count as 0 (glass), so the gate of a pixel depends only
// on the image, never on where a strip or tile boundary falls.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "pipeline/deconvolver.hpp"
#include "pipeline/image.hpp"
#include "pipeline/pyramid_builder.hpp"
#include "pipeline/base/thread_pool.hpp"

namespace scalestain {

enum class GateKind {
    None,    // the plain linear map from od_background: every pixel below it is 0
    Median,  // the majority gate above
};

// "none" / "median".
std::string_view gate_kind_name(GateKind kind) noexcept;
// The kind named (case-sensitive, as gate_kind_name writes it); nullopt for any other name.
std::optional<GateKind> parse_gate_kind(std::string_view name) noexcept;

struct ImportanceGate {
    GateKind kind = GateKind::Median;
    int size = 3;  // odd neighbourhood side, 3..9 (Median only)
    // The concentration mapped to 0 by the median gate, which kept pixels must reach in their
    // neighbourhood's median. 0.09 is calibrated on the Ki-67 scan in tests/data against scikit-image's
    // rgb2hed (tests/scripts/test_importance_gate.py), with the H-DAB preset's cross-product third vector:
    // 103 of 103 faint nuclei kept (16 without the gate), 0.28 % of the far field non-zero, the 1/16
    // overview 1.19x the objects' share; 0.08 keeps as many with 0.65 % far field, 0.10 keeps 86, 0.12 45.
    double od_floor = 0.09;

    bool operator==(const ImportanceGate&) const = default;
};

// The gate as it runs on the 8-bit map, checked against the importance range.
struct GateLevels {
    int halo = 0;             // pixels of neighbourhood on each side of a gated pixel, (size - 1) / 2
    int majority = 0;         // non-zero neighbours that keep a pixel: (size^2 + 1) / 2
    std::uint8_t strong = 0;  // m at od_background: a pixel at or above it is kept whatever its neighbours
};

// Throws Error(InvalidArgument) for a size that is not odd in 3..9, or an od_floor that is not finite, is
// negative or is not below range.od_background (Median only; None ignores size and floor).
GateLevels gate_levels(const ImportanceGate& gate, ImportanceRange range);
// The range the Deconvolver must map with for `gate`: [od_floor, od_full] for Median, `range` for None.
ImportanceRange gated_range(const ImportanceGate& gate, ImportanceRange range);

// Gates `in` into `out`: in is out's pre-gate map m with levels.halo extra pixels on every side (0 where
// they lie beyond the image), so in is out.width() + 2 * halo wide and out.height() + 2 * halo high.
// Throws Error(InvalidArgument) when the sizes do not fit.
void apply_gate(ConstGrayView in, GrayView out, const GateLevels& levels);
// The gated map of a whole pre-gate map (the reference the streamed one equals).
GrayImage apply_gate(ConstGrayView premap, const GateLevels& levels);

// Feeds a PyramidBuilder the gated map of its start level, strip by strip. The gate of strip k needs `halo`
// rows of strip k + 1, so each feed first produces strip k + 1's pre-gate map (the look-ahead), then gates
// strip k into the builder. It holds the halo above, one strip and the look-ahead: memory grows with the
// width, never the area; the map equals apply_gate of the whole image for any tile size and thread count.
class GatedMapFeeder {
public:
    // produce(x, y, out) writes the pre-gate map of columns [x, x + out.width()) and rows
    // [y, y + out.height()) of the start level into out. It runs on the pool, in parallel on disjoint column
    // chunks of one strip (starting on multiples of column_alignment, the builder's tile width when 0), so
    // it must be thread-safe; what it throws propagates. Each row is produced exactly once, in order, in
    // strips of the builder's strip height. column_alignment is passed on to feed_produced as well.
    // The strip after the look-ahead is produced in the background, on the pool's workers, while a feed
    // gates and subsamples its strip: a copy of `produce` may still run after feed_next has returned, until
    // the next feed (or the destructor), so what it refers to must outlive the feeder. It writes rows at
    // most strips_ahead() strips below the one feed_next returned.
    using Producer = std::function<void(int x, int y, GrayView out)>;

    // Throws as gate_levels. builder and pool must outlive the feeder, which the builder is fed only by.
    GatedMapFeeder(PyramidBuilder& builder, ThreadPool& pool, const GateLevels& levels, int width, int height,
                   int column_alignment = 0);
    // Waits for a strip still being produced (its errors are dropped).
    ~GatedMapFeeder();
    GatedMapFeeder(const GatedMapFeeder&) = delete;
    GatedMapFeeder& operator=(const GatedMapFeeder&) = delete;

    // How many strips below the strip fed the producer may be writing: the look-ahead the halo needs, and
    // the one in the background. A caller that keeps per-strip data (the source RGB) keeps this many + 1.
    int strips_ahead() const noexcept { return (levels_.halo + strip_height_ - 1) / strip_height_ + 1; }

    // Feeds the builder its next strip (next_strip_height() rows); returns the first row of the strip fed.
    // Throws Error(InvalidArgument) once the builder is complete, and whatever produce or the builder throw.
    int feed_next(const Producer& produce);

private:
    // Appends the pre-gate map of the strip at row `y` (`rows` rows) below what the window holds.
    void produce_strip(const Producer& produce, int y, int rows);
    // Appends `rows` rows of 0: beyond the image.
    GrayView append_rows(int rows);
    std::size_t chunk_count() const noexcept;
    void produce_chunk(const Producer& produce, GrayView strip, int y, std::size_t chunk) const;
    // Waits for the strip in the background, if any, and counts its rows as produced; rethrows its error.
    void finish_look_ahead();

    static constexpr int kDefaultChunk = 256;

    PyramidBuilder& builder_;
    ThreadPool& pool_;
    GateLevels levels_;
    int width_ = 0;
    int height_ = 0;
    int alignment_ = 0;         // producer chunk width
    int column_alignment_ = 0;  // as given, for feed_produced
    bool padded_bottom_ = false;
    // The pre-gate rows held, (width + 2 * halo) wide, 0 in the side halos: `halo` rows above the next strip
    // to gate (0 at the top of the image), then that strip and the look-ahead.
    std::vector<std::uint8_t> window_;
    int window_rows_ = 0;
    int next_y_ = 0;      // first row of the strip the next feed gates
    int produced_y_ = 0;  // rows of the image produced so far (the background strip's once it is finished)
    int strip_height_ = 1;
    int dropped_rows_ = 0;  // rows at the window's top that the next feed drops (the last strip gated)
    int look_ahead_end_ = 0;
    ThreadPool::Background look_ahead_;  // last: waited for before the window it writes into goes
};

}  // namespace scalestain
