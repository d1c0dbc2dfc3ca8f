#include "dicom/read/frame_order.hpp"

#include <algorithm>
#include <cstdlib>
#include <map>
#include <vector>

namespace scalestain {
namespace {

// The four borders of a decoded tile, as luminance.
struct Edges {
    std::vector<int> top, bottom, left, right;
};

int luminance(Rgb8 p) { return (int(p.r) + int(p.g) + int(p.b)) / 3; }

Edges edges_of(const RgbImage& tile) {
    Edges e;
    const int w = tile.width(), h = tile.height();
    for (int x = 0; x < w; ++x) {
        e.top.push_back(luminance(tile.at(x, 0)));
        e.bottom.push_back(luminance(tile.at(x, h - 1)));
    }
    for (int y = 0; y < h; ++y) {
        e.left.push_back(luminance(tile.at(0, y)));
        e.right.push_back(luminance(tile.at(w - 1, y)));
    }
    return e;
}

double seam(const std::vector<int>& a, const std::vector<int>& b) {
    double sum = 0;
    for (std::size_t i = 0; i < a.size(); ++i) sum += std::abs(a[i] - b[i]);
    return a.empty() ? 0 : sum / double(a.size());
}

}  // namespace

bool resolve_assumed_frame_order(WsiLevel& level, FrameSource& source) {
    const int across = level.grid.tiles_across(), down = level.grid.tiles_down();
    if (!level.frame_order_assumed || level.instances.size() != 1 || across < 2 || down < 2 ||
        level.instances.front().number_of_frames != across * down)
        return false;

    // Frames are decoded through the current (row-by-row) map: frame f is tile (f % across, f / across).
    std::map<int, Edges> decoded;
    RgbImage tile(level.grid.tile_columns, level.grid.tile_rows);
    auto edges = [&](int frame) -> const Edges& {
        auto it = decoded.find(frame);
        if (it == decoded.end()) {
            source.read_tile(level, frame % across, frame / across, tile.view());
            it = decoded.emplace(frame, edges_of(tile)).first;
        }
        return it->second;
    };
    const int window_across = std::min(across, 6), window_down = std::min(down, 6);
    auto cost = [&](auto frame_at) {
        double sum = 0;
        for (int r = 0; r < window_down; ++r)
            for (int c = 0; c < window_across; ++c) {
                if (c + 1 < window_across) sum += seam(edges(frame_at(c, r)).right, edges(frame_at(c + 1, r)).left);
                if (r + 1 < window_down) sum += seam(edges(frame_at(c, r)).bottom, edges(frame_at(c, r + 1)).top);
            }
        return sum;
    };
    const double by_rows = cost([&](int c, int r) { return r * across + c; });
    const double by_columns = cost([&](int c, int r) { return c * down + r; });
    if (!(by_columns < 0.5 * by_rows)) return false;

    for (int r = 0; r < down; ++r)
        for (int c = 0; c < across; ++c)
            level.tiles[std::size_t(r) * std::size_t(across) + std::size_t(c)] = FrameRef{0, c * down + r};
    level.frame_order_assumed = false;
    level.notes.push_back("frames found stored column by column (tile seams): tile map rewritten");
    return true;
}

}  // namespace scalestain
