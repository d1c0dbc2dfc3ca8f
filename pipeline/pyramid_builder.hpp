// Streams a tiled pyramid out of its start level: fed one strip (tile-height rows) at a time, a cascade
// subsamples 2x2 level after level and hands every finished tile to a sink as soon as it is complete. It
// holds one strip per level, so memory grows with the start level's width, never its area.
//
// One cascade serves two pyramids: PyramidBuilder, the Scale Stain pyramid (gray importance map, max
// subsampling), and RgbPyramidBuilder, a scanner-style RGB pyramid (mean subsampling).
//
// Pixels do not depend on the tile size or thread count: assembling a level's tiles gives exactly the
// image obtained by repeated whole-image max_subsample_2x2 (mean_subsample_2x2) of the start level.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>

#include "pipeline/image.hpp"
#include "pipeline/sensitivity_plan.hpp"
#include "pipeline/base/thread_pool.hpp"

namespace scalestain {

// One finished tile. `pixels` is always tile_width x tile_height (DICOM tiles are full size); past
// valid_width columns and valid_height rows, which are less than the tile size only on a level's last
// column and row of tiles, the pixels are the cascade's padding value (0 for PyramidBuilder, white for
// RgbPyramidBuilder). The view is valid only during the sink call.
template <typename Pixel>
struct BasicPyramidTile {
    int level = 0;   // 0 is the start level, each next one half (ceil) of the previous
    int column = 0;  // tile column, from 0 at the left
    int row = 0;     // tile row, from 0 at the top
    int valid_width = 0;
    int valid_height = 0;
    ImageView<const Pixel> pixels;
};
using PyramidTile = BasicPyramidTile<std::uint8_t>;
using RgbPyramidTile = BasicPyramidTile<Rgb8>;

template <typename Pixel>
class BasicTileSink {
public:
    virtual ~BasicTileSink() = default;
    // Receives one finished tile. Called only from the thread that feeds the builder, never concurrently.
    // Per level, tiles arrive in row-major order; a tile of level L+1 arrives after every level-L tile it
    // covers. An exception thrown here propagates out of feed(), after which the builder is unusable.
    virtual void write_tile(const BasicPyramidTile<Pixel>& tile) = 0;
};
using TileSink = BasicTileSink<std::uint8_t>;
using RgbTileSink = BasicTileSink<Rgb8>;

struct PyramidBuilderOptions {
    int width = 0;  // start level size
    int height = 0;
    int tile_width = 0;            // any positive value
    int tile_height = 0;           // positive and even: a strip then maps onto exactly half a strip of the next level
    bool emit_start_level = true;  // false: level 0's tiles are not sent to the sink
    // Number of levels, start level included; 0 means pyramid_level_sizes' rule (down to the first level
    // that fits in one tile).
    int level_count = 0;
};

// The level sizes a cascade built with `options` has (what level_size() reports), for callers that must
// know them before building one. Throws Error(InvalidArgument) as PyramidCascade's constructor.
std::vector<LevelSize> pyramid_builder_level_sizes(const PyramidBuilderOptions& options);

// The cascade, for Pixel = std::uint8_t and Rgb8 (explicitly instantiated); use the two builders below.
template <typename Pixel>
class PyramidCascade {
public:
    using View = ImageView<Pixel>;
    using ConstView = ImageView<const Pixel>;
    // Subsamples src into dst, which is half_size(src) on both axes; called on disjoint column ranges
    // from several threads at once, so it must be thread-safe.
    using Reduce = void (*)(ConstView src, View dst);

    // Throws Error(InvalidArgument) for a non-positive size, a non-positive or odd tile height, a
    // non-positive tile width or a negative level count. The sink and pool must outlive the cascade.
    PyramidCascade(const PyramidBuilderOptions& options, BasicTileSink<Pixel>& sink, ThreadPool& pool, Reduce reduce,
                   Pixel padding);

    int level_count() const noexcept { return int(levels_.size()); }
    // Size of one output level. Throws Error(InvalidArgument) unless level is in [0, level_count()).
    LevelSize level_size(int level) const;
    // Rows the next strip must have: the tile height, or what is left of the start level for the last one.
    int next_strip_height() const noexcept;
    // True once every row of the start level was fed (and so every tile was sent).
    bool complete() const noexcept;
    // Pixel bytes the cascade holds: one padded strip per level, fixed at construction.
    std::size_t bytes_held() const noexcept;

    // Feeds the next strip of the start level: full width, next_strip_height() rows. Sends every tile
    // completed by it to the sink before returning. Subsampling runs on the pool.
    // Throws Error(InvalidArgument) for a strip of the wrong size, a feed after completion or after an
    // earlier failure, and whatever the sink throws; once anything was thrown past the size checks, the
    // cascade is unusable. Not thread-safe: one feeding thread.
    void feed(ConstView strip);

protected:
    // Checks a width x height strip, has fill(x, w, out) write its columns [x, x + w) into `out` (in
    // parallel over tile-aligned column chunks), then sends the strip on as feed() does.
    template <typename Fill>
    void feed_start_level(int width, int height, const Fill& fill, int column_alignment = 0);

private:
    struct Level {
        LevelSize size;
        int tiles_across = 0;
        ImageBuffer<Pixel> strip;  // tiles_across * tile width x tile height, padded on the right
        int rows_done = 0;         // rows of this level already sent on (emitted and subsampled)
        int rows_pending = 0;      // rows filled in `strip` not yet sent on
    };

    void check_strip(int width, int height) const;
    // Runs fn(x, w) over column ranges that cover [0, width) in tile-aligned chunks, on the pool; see
    // feed_produced for `alignment`.
    void for_column_chunks(int level, const std::function<void(int x, int w)>& fn, int alignment = 0);
    // Sends on the `rows` rows held in level's strip: tiles to the sink, pixels to the next level.
    void finish_strip(int level, int rows);
    void emit_tiles(int level, int rows);

    PyramidBuilderOptions options_;
    BasicTileSink<Pixel>& sink_;
    ThreadPool& pool_;
    Reduce reduce_;
    Pixel padding_;
    std::vector<Level> levels_;
    bool broken_ = false;  // an exception left the levels in an unknown state
};

extern template class PyramidCascade<std::uint8_t>;
extern template class PyramidCascade<Rgb8>;

// The Scale Stain pyramid: max_subsample_2x2 of an importance map, tiles padded with 0 ("no stain").
class PyramidBuilder : public PyramidCascade<std::uint8_t> {
public:
    // In `transform(in, out)`, in and out have the same size: a tile-column slice of an RGB strip and
    // the matching slice of the importance map to fill.
    using RgbTransform = std::function<void(ConstRgbView in, GrayView out)>;

    // Throws as PyramidCascade's constructor.
    PyramidBuilder(const PyramidBuilderOptions& options, TileSink& sink, ThreadPool& pool);

    // As feed(), but computes the importance map from an RGB strip with `transform`, which runs in parallel
    // on disjoint tile-column slices of the strip and so must be thread-safe; what it throws propagates.
    void feed_rgb(ConstRgbView strip, const RgbTransform& transform);

    // As feed(), but the strip is made in place: `produce(x, out)` writes columns [x, x + out.width()) of
    // the next strip (next_strip_height() rows) into `out`. It runs in parallel on disjoint tile-aligned
    // column chunks, several per thread, so a caller can read and deconvolve a chunk while its pixels are
    // still in cache, and uneven chunks (glass beside tissue) balance out. It must be thread-safe; what it
    // throws propagates. With `column_alignment` > 0 (the source's tile width, when it differs from the
    // pyramid's), chunks also start on its multiples, so that no source tile is read by two chunks, as
    // long as that leaves two chunks per thread; else they start on tile boundaries only.
    using ColumnProducer = std::function<void(int x, GrayView out)>;
    void feed_produced(const ColumnProducer& produce, int column_alignment = 0);
};

// A scanner-style RGB pyramid: mean_subsample_2x2 level after level, tiles padded with `padding` (white:
// glass, what a scanner shows outside the slide).
class RgbPyramidBuilder : public PyramidCascade<Rgb8> {
public:
    // Throws as PyramidCascade's constructor.
    RgbPyramidBuilder(const PyramidBuilderOptions& options, RgbTileSink& sink, ThreadPool& pool,
                      Rgb8 padding = Rgb8{255, 255, 255});
};

}  // namespace scalestain
