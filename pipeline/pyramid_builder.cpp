#include "pipeline/pyramid_builder.hpp"

#include <algorithm>
#include <numeric>
#include <string>

#include "pipeline/base/error.hpp"
#include "pipeline/subsample.hpp"

namespace scalestain {
namespace {

// Enough chunks per thread to even out levels whose tiles differ in cost, few enough to keep the
// per-chunk overhead small.
constexpr int kChunksPerThread = 4;

int ceil_div(int a, int b) { return a / b + (a % b != 0); }

}  // namespace

std::vector<LevelSize> pyramid_builder_level_sizes(const PyramidBuilderOptions& o) {
    if (o.tile_height <= 0 || o.tile_height % 2 != 0) {
        throw Error(ErrorCode::InvalidArgument,
                    "pyramid tile height must be positive and even, got " + std::to_string(o.tile_height));
    }
    if (o.level_count < 0) {
        throw Error(ErrorCode::InvalidArgument,
                    "pyramid level count must not be negative, got " + std::to_string(o.level_count));
    }
    if (o.level_count == 0) return pyramid_level_sizes(o.width, o.height, o.tile_width, o.tile_height);
    auto sizes = pyramid_level_sizes(o.width, o.height, o.tile_width, o.tile_height);  // validates sizes
    sizes.resize(1);
    while (int(sizes.size()) < o.level_count) {
        sizes.push_back({half_size(sizes.back().width), half_size(sizes.back().height)});
    }
    return sizes;
}

template <typename Pixel>
PyramidCascade<Pixel>::PyramidCascade(const PyramidBuilderOptions& options, BasicTileSink<Pixel>& sink,
                                      ThreadPool& pool, Reduce reduce, Pixel padding)
    : options_(options), sink_(sink), pool_(pool), reduce_(reduce), padding_(padding) {
    for (const LevelSize& size : pyramid_builder_level_sizes(options)) {
        Level level;
        level.size = size;
        level.tiles_across = ceil_div(size.width, options.tile_width);
        level.strip = ImageBuffer<Pixel>(level.tiles_across * options.tile_width, options.tile_height, padding);
        levels_.push_back(std::move(level));
    }
}

template <typename Pixel>
LevelSize PyramidCascade<Pixel>::level_size(int level) const {
    if (level < 0 || level >= level_count()) {
        throw Error(ErrorCode::InvalidArgument, "pyramid level " + std::to_string(level) +
                                                    " does not exist; there are " + std::to_string(level_count()));
    }
    return levels_[std::size_t(level)].size;
}

template <typename Pixel>
int PyramidCascade<Pixel>::next_strip_height() const noexcept {
    const Level& start = levels_.front();
    return std::min(options_.tile_height, start.size.height - start.rows_done);
}

template <typename Pixel>
bool PyramidCascade<Pixel>::complete() const noexcept {
    return levels_.front().rows_done == levels_.front().size.height;
}

template <typename Pixel>
std::size_t PyramidCascade<Pixel>::bytes_held() const noexcept {
    std::size_t bytes = 0;
    for (const Level& level : levels_) bytes += level.strip.size_bytes();
    return bytes;
}

template <typename Pixel>
void PyramidCascade<Pixel>::check_strip(int width, int height) const {
    if (broken_) {
        throw Error(ErrorCode::InvalidArgument, "pyramid builder cannot be fed after an earlier failure");
    }
    if (complete()) {
        throw Error(ErrorCode::InvalidArgument,
                    "pyramid builder already received all " + std::to_string(levels_.front().size.height) + " rows");
    }
    if (width != levels_.front().size.width || height != next_strip_height()) {
        throw Error(ErrorCode::InvalidArgument,
                    "pyramid strip is " + std::to_string(width) + "x" + std::to_string(height) + ", expected " +
                        std::to_string(levels_.front().size.width) + "x" + std::to_string(next_strip_height()) +
                        " at row " + std::to_string(levels_.front().rows_done));
    }
}

template <typename Pixel>
void PyramidCascade<Pixel>::for_column_chunks(int level, const std::function<void(int x, int w)>& fn, int alignment) {
    const Level& l = levels_[std::size_t(level)];
    int unit = options_.tile_width;  // every chunk but the last is a multiple of it
    if (alignment > 0) {
        const long long both = std::lcm<long long>(unit, alignment);
        if (both * 2 * (long long)pool_.size() <= l.size.width) unit = int(both);
    }
    const int units = ceil_div(l.size.width, unit);
    const int chunks = std::min<int>(units, int(pool_.size()) * kChunksPerThread);
    const int chunk_width = ceil_div(units, chunks) * unit;
    pool_.parallel_for(std::size_t(ceil_div(l.size.width, chunk_width)), [&](std::size_t i) {
        const int x = int(i) * chunk_width;
        fn(x, std::min(chunk_width, l.size.width - x));
    });
}

template <typename Pixel>
template <typename Fill>
void PyramidCascade<Pixel>::feed_start_level(int width, int height, const Fill& fill, int column_alignment) {
    check_strip(width, height);
    broken_ = true;
    View strip = levels_.front().strip.view();
    for_column_chunks(
        0, [&](int x, int w) { fill(x, w, strip.sub(x, 0, w, height)); }, column_alignment);
    levels_.front().rows_pending = height;
    finish_strip(0, height);
    broken_ = false;
}

template <typename Pixel>
void PyramidCascade<Pixel>::feed(ConstView strip) {
    feed_start_level(strip.width(), strip.height(),
                     [&](int x, int w, View out) { copy_pixels(strip.sub(x, 0, w, strip.height()), out); });
}

template <typename Pixel>
void PyramidCascade<Pixel>::finish_strip(int level, int rows) {
    Level& l = levels_[std::size_t(level)];
    if (rows < options_.tile_height) {
        // Only a level's last strip is short; its rows below the image still hold the previous strip.
        View strip = l.strip.view();
        for (int y = rows; y < strip.height(); ++y) std::fill(strip.row(y), strip.row(y) + strip.width(), padding_);
    }
    if (level > 0 || options_.emit_start_level) emit_tiles(level, rows);
    l.rows_done += rows;
    l.rows_pending = 0;
    if (level + 1 == level_count()) return;

    Level& next = levels_[std::size_t(level) + 1];
    const int out_rows = half_size(rows);
    const ConstView src = l.strip.view();
    const View dst = next.strip.view();
    const int dst_y = next.rows_pending;
    for_column_chunks(level + 1, [&](int x, int w) {
        const int src_w = std::min(2 * w, l.size.width - 2 * x);
        reduce_(src.sub(2 * x, 0, src_w, rows), dst.sub(x, dst_y, w, out_rows));
    });
    next.rows_pending += out_rows;
    if (next.rows_pending == options_.tile_height || l.rows_done == l.size.height) {
        finish_strip(level + 1, next.rows_pending);
    }
}

template <typename Pixel>
void PyramidCascade<Pixel>::emit_tiles(int level, int rows) {
    const Level& l = levels_[std::size_t(level)];
    const int tw = options_.tile_width;
    const ConstView strip = l.strip.view();
    for (int c = 0; c < l.tiles_across; ++c) {
        BasicPyramidTile<Pixel> tile;
        tile.level = level;
        tile.column = c;
        tile.row = l.rows_done / options_.tile_height;
        tile.valid_width = std::min(tw, l.size.width - c * tw);
        tile.valid_height = rows;
        tile.pixels = strip.sub(c * tw, 0, tw, options_.tile_height);
        sink_.write_tile(tile);
    }
}

template class PyramidCascade<std::uint8_t>;
template class PyramidCascade<Rgb8>;

PyramidBuilder::PyramidBuilder(const PyramidBuilderOptions& options, TileSink& sink, ThreadPool& pool)
    : PyramidCascade(options, sink, pool, &max_subsample_2x2, std::uint8_t(0)) {}

void PyramidBuilder::feed_rgb(ConstRgbView strip, const RgbTransform& transform) {
    feed_start_level(strip.width(), strip.height(),
                     [&](int x, int w, GrayView out) { transform(strip.sub(x, 0, w, strip.height()), out); });
}

void PyramidBuilder::feed_produced(const ColumnProducer& produce, int column_alignment) {
    feed_start_level(
        level_size(0).width, next_strip_height(), [&](int x, int, GrayView out) { produce(x, out); }, column_alignment);
}

RgbPyramidBuilder::RgbPyramidBuilder(const PyramidBuilderOptions& options, RgbTileSink& sink, ThreadPool& pool,
                                     Rgb8 padding)
    : PyramidCascade(options, sink, pool, &mean_subsample_2x2, padding) {}

}  // namespace scalestain
