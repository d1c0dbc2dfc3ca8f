// How one stored image instance is displayed: the geometry of its total pixel matrix, which frame holds
// each tile, its pixel format and, for a monochrome optical path that carries one, its Palette Color
// Lookup Table. For rendering an instance or series as a picture (DICOMweb rendered and thumbnail);
// reads only the attributes before Pixel Data.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "dicom/core/tile_grid.hpp"
#include "dicom/core/wsi_level.hpp"
#include "pipeline/image.hpp"

namespace scalestain {

struct ImageLayout {
    ImageFlavor flavor = ImageFlavor::Volume;
    TileGrid grid;
    int samples_per_pixel = 3;
    int bits_allocated = 8;
    std::string photometric_interpretation;
    // grid.tiles_across() x grid.tiles_down(), row-major: the 1-based frame of each tile on the first focal
    // plane and optical path, 0 where none is stored (background).
    std::vector<int> tile_frames;
    // The first optical path's Palette Color Lookup Table as 256 colours for pixel values 0..255, when it
    // has one of 256 entries starting at 0 (what derived maps carry).
    std::optional<std::vector<Rgb8>> palette;
};

// The layout of the VL WSI instance at `path` (any pixel format). Throws like describe_instance: Error(Io),
// Error(CorruptData) for a file whose geometry makes no sense, Error(Unsupported) for another SOP class.
// Thread-safe.
ImageLayout read_image_layout(const std::string& path);

}  // namespace scalestain
