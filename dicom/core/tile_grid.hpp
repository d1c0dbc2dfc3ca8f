// The size of an image's total pixel matrix and of the frames (tiles) it is cut into. Read once from an
// instance's attributes and handed on whole to what is built from that instance, its pyramid level
// (wsi_level.hpp) or its display layout (image_layout.hpp), so that the sizes are not copied one by one.
#pragma once

#include <compare>

namespace scalestain {

struct TileGrid {
    int total_columns = 0, total_rows = 0;  // Total Pixel Matrix Columns / Rows (one frame's size when not tiled)
    int tile_columns = 0, tile_rows = 0;    // Columns / Rows of every frame

    // Tiles per row and per column of the grid, the last ones partly outside the matrix; 0 while the tile
    // size is unknown (rather than a division by zero).
    int tiles_across() const { return tile_columns > 0 ? (total_columns + tile_columns - 1) / tile_columns : 0; }
    int tiles_down() const { return tile_rows > 0 ? (total_rows + tile_rows - 1) / tile_rows : 0; }

    // Ordered so that it can key a map: instances of one series with equal grids form one pyramid level.
    auto operator<=>(const TileGrid&) const = default;
};

}  // namespace scalestain
