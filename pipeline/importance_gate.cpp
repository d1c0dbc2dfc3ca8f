#include "pipeline/importance_gate.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "pipeline/base/error.hpp"

namespace scalestain {

std::string_view gate_kind_name(GateKind kind) noexcept { return kind == GateKind::Median ? "median" : "none"; }

std::optional<GateKind> parse_gate_kind(std::string_view name) noexcept {
    if (name == "median") return GateKind::Median;
    if (name == "none") return GateKind::None;
    return std::nullopt;
}

GateLevels gate_levels(const ImportanceGate& gate, ImportanceRange range) {
    if (gate.kind == GateKind::None) return GateLevels{};
    if (gate.size < 3 || gate.size > 9 || gate.size % 2 == 0)
        throw Error(ErrorCode::InvalidArgument,
                    "gate size must be odd and within 3..9, got " + std::to_string(gate.size));
    if (!std::isfinite(gate.od_floor) || gate.od_floor < 0 || !(gate.od_floor < range.od_background))
        throw Error(ErrorCode::InvalidArgument,
                    "gate floor must be within [0, od_background = " + std::to_string(range.od_background) + "), got " +
                        std::to_string(gate.od_floor));
    GateLevels levels;
    levels.halo = (gate.size - 1) / 2;
    levels.majority = (gate.size * gate.size + 1) / 2;
    // The level the Deconvolver's tables give a concentration of exactly od_background (they round).
    const double strong = 255.0 * (range.od_background - gate.od_floor) / (range.od_full - gate.od_floor);
    levels.strong = std::uint8_t(std::clamp(std::floor(strong + 0.5), 1.0, 255.0));
    return levels;
}

ImportanceRange gated_range(const ImportanceGate& gate, ImportanceRange range) {
    if (gate.kind == GateKind::None) return range;
    return ImportanceRange{gate.od_floor, range.od_full};
}

namespace {

// The gate of one output row for a neighbourhood of Side x Side. Counts are bytes (at most 81) and Side
// is a constant, so both passes are straight loops the compiler vectorises: 32 or 64 pixels per
// instruction instead of one, which matters because the gate sees every start-level pixel.
template <int Side>
void gate_row(ConstGrayView in, int y, std::uint8_t* column, std::uint8_t* dst, int out_width,
              const GateLevels& levels) {
    const int width = in.width();
    // Non-zero counts of each input column over the `Side` input rows of output row y.
    const std::uint8_t* first = in.row(y);
    for (int x = 0; x < width; ++x) column[x] = std::uint8_t(first[x] != 0);
    for (int dy = 1; dy < Side; ++dy) {
        const std::uint8_t* row = in.row(y + dy);
        for (int x = 0; x < width; ++x) column[x] = std::uint8_t(column[x] + (row[x] != 0));
    }
    constexpr int r = Side / 2;
    const std::uint8_t* centre = in.row(y + r) + r;
    const std::uint8_t strong = levels.strong;
    const std::uint8_t majority = std::uint8_t(levels.majority);
    for (int x = 0; x < out_width; ++x) {
        std::uint8_t count = 0;
        for (int k = 0; k < Side; ++k) count = std::uint8_t(count + column[x + k]);
        const std::uint8_t m = centre[x];
        dst[x] = (m >= strong || count >= majority) ? m : std::uint8_t(0);
    }
}

template <int Side>
void gate_rows(ConstGrayView in, GrayView out, const GateLevels& levels) {
    std::vector<std::uint8_t> column(std::size_t(in.width()));
    for (int y = 0; y < out.height(); ++y) gate_row<Side>(in, y, column.data(), out.row(y), out.width(), levels);
}

}  // namespace

void apply_gate(ConstGrayView in, GrayView out, const GateLevels& levels) {
    const int r = levels.halo;
    if (in.width() != out.width() + 2 * r || in.height() != out.height() + 2 * r)
        throw Error(ErrorCode::InvalidArgument, "gate input of " + std::to_string(in.width()) + "x" +
                                                    std::to_string(in.height()) + " does not frame an output of " +
                                                    std::to_string(out.width()) + "x" + std::to_string(out.height()) +
                                                    " with a halo of " + std::to_string(r));
    switch (2 * r + 1) {
        case 1:
            for (int y = 0; y < out.height(); ++y) std::memcpy(out.row(y), in.row(y), std::size_t(out.width()));
            return;
        case 3:
            return gate_rows<3>(in, out, levels);
        case 5:
            return gate_rows<5>(in, out, levels);
        case 7:
            return gate_rows<7>(in, out, levels);
        case 9:
            return gate_rows<9>(in, out, levels);
        default:
            throw Error(ErrorCode::InvalidArgument, "gate halo " + std::to_string(r) + " is not within 0..4");
    }
}

GrayImage apply_gate(ConstGrayView premap, const GateLevels& levels) {
    const int r = levels.halo;
    GrayImage framed(premap.width() + 2 * r, premap.height() + 2 * r, 0);
    for (int y = 0; y < premap.height(); ++y)
        std::memcpy(framed.view().row(y + r) + r, premap.row(y), std::size_t(premap.width()));
    GrayImage out(premap.width(), premap.height());
    apply_gate(framed.view(), out.view(), levels);
    return out;
}

GatedMapFeeder::GatedMapFeeder(PyramidBuilder& builder, ThreadPool& pool, const GateLevels& levels, int width,
                               int height, int column_alignment)
    : builder_(builder),
      pool_(pool),
      levels_(levels),
      width_(width),
      height_(height),
      alignment_(column_alignment),
      column_alignment_(column_alignment) {
    const LevelSize start = builder.level_size(0);
    if (start.width != width || start.height != height || column_alignment < 0)
        throw Error(ErrorCode::InvalidArgument, "gated feeder of " + std::to_string(width) + "x" +
                                                    std::to_string(height) + " for a start level of " +
                                                    std::to_string(start.width) + "x" + std::to_string(start.height));
    if (alignment_ == 0) alignment_ = kDefaultChunk;
    strip_height_ = std::max(1, builder.next_strip_height());
    append_rows(levels_.halo);  // above the image
}

GrayView GatedMapFeeder::append_rows(int rows) {
    const std::size_t stride = std::size_t(width_ + 2 * levels_.halo);
    window_.resize(window_.size() + stride * std::size_t(rows), 0);
    window_rows_ += rows;
    return GrayView(window_.data() + stride * std::size_t(window_rows_ - rows) + levels_.halo, width_, rows,
                    std::ptrdiff_t(stride));
}

void GatedMapFeeder::produce_strip(const Producer& produce, int y, int rows) {
    const GrayView strip = append_rows(rows);
    pool_.parallel_for(chunk_count(), [&](std::size_t i) { produce_chunk(produce, strip, y, i); });
    produced_y_ = y + rows;
}

std::size_t GatedMapFeeder::chunk_count() const noexcept { return std::size_t((width_ + alignment_ - 1) / alignment_); }

void GatedMapFeeder::produce_chunk(const Producer& produce, GrayView strip, int y, std::size_t chunk) const {
    const int x = int(chunk) * alignment_;
    produce(x, y, strip.sub(x, 0, std::min(alignment_, width_ - x), strip.height()));
}

void GatedMapFeeder::finish_look_ahead() {
    if (!look_ahead_.running()) return;
    look_ahead_.wait();
    produced_y_ = look_ahead_end_;
}

GatedMapFeeder::~GatedMapFeeder() = default;  // look_ahead_'s destructor waits for a strip still in production

int GatedMapFeeder::feed_next(const Producer& produce) {
    if (builder_.complete()) throw Error(ErrorCode::InvalidArgument, "gated feeder: the start level is complete");
    finish_look_ahead();
    const int h = builder_.next_strip_height();
    const std::size_t stride = std::size_t(width_ + 2 * levels_.halo);
    // The strip gated last time is no longer needed, but for the `halo` rows above this one. It is dropped
    // only now, since the window's rows must not move while a strip is being produced into them.
    window_.erase(window_.begin(), window_.begin() + std::ptrdiff_t(stride * std::size_t(dropped_rows_)));
    window_rows_ -= dropped_rows_;
    // Everything the strip's gate reaches: its rows and `halo` below, produced a strip at a time.
    while (produced_y_ < std::min(height_, next_y_ + h + levels_.halo)) {
        const int rows = std::min(builder_.level_size(0).height - produced_y_, h);
        produce_strip(produce, produced_y_, rows);
    }
    if (produced_y_ == height_ && !padded_bottom_) {
        append_rows(levels_.halo);  // below the image
        padded_bottom_ = true;
    }
    // The next strip is produced on the pool's workers while this one is gated and subsampled here: the
    // workers decode while the caller runs the serial part. Its rows lie below every row this gate reads.
    if (produced_y_ < height_) {
        const int rows = std::min(height_ - produced_y_, h);
        const GrayView strip = append_rows(rows);
        const int y = produced_y_;
        look_ahead_end_ = y + rows;
        look_ahead_ = pool_.start(chunk_count(),
                                  [this, produce, strip, y](std::size_t i) { produce_chunk(produce, strip, y, i); });
    }

    const ConstGrayView framed(window_.data(), width_ + 2 * levels_.halo, h + 2 * levels_.halo, std::ptrdiff_t(stride));
    builder_.feed_produced(
        [&](int x, GrayView out) {
            apply_gate(framed.sub(x, 0, out.width() + 2 * levels_.halo, h + 2 * levels_.halo), out, levels_);
        },
        column_alignment_);
    dropped_rows_ = h;
    const int first = next_y_;
    next_y_ += h;
    return first;
}

}  // namespace scalestain
