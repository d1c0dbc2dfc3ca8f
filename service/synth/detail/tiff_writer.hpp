// A tiled JPEG TIFF (TIFF 6.0, Compression 7, one complete JPEG stream per tile) written tile by tile, for
// tools that read slides through libtiff (OrthancWSIDicomizer, Pillow, tifffile). Level 0 is the first
// image (IFD); each further level follows as a reduced-resolution image (NewSubfileType 1) in the IFD chain,
// the layout of a pyramidal TIFF. Tiles may arrive in any order and are appended as they come; only the
// tile offsets (16 bytes per tile) are held until finish() writes the IFDs. BigTIFF when asked for (files
// over 4 GiB need it).
//
// Tiles must be baseline JFIF streams with 4:2:0 chroma (encode_jpeg's default), tile_width x tile_height
// pixels: the IFDs say Photometric YCbCr with YCbCrSubSampling 2, 2.
// Written to "<path>.part" and renamed to `path` by finish(). Not thread-safe.
#pragma once

#include <cstdint>
#include <cstdio>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace scalestain {

struct TiffLevelSize {
    int width = 0;
    int height = 0;
};

struct TiffSpec {
    std::string path;
    std::vector<TiffLevelSize> levels;  // levels[0] is full resolution
    int tile_width = 256;               // multiples of 16, as TIFF requires
    int tile_height = 256;
    double pixel_spacing_mm = 0.0;          // of level 0; written as X/Y Resolution when > 0
    std::vector<std::uint8_t> icc_profile;  // written as InterColorProfile when not empty
    bool bigtiff = false;
};

// True when a file holding every tile of `spec`'s levels at raw RGB size (a bound no JPEG tile exceeds in
// practice) could pass 4 GiB, i.e. when BigTIFF is needed. Pure.
bool tiff_needs_bigtiff(const TiffSpec& spec);

class TiffWriter {
public:
    // Throws Error(InvalidArgument) for no levels, a non-positive size or a tile size that is not a positive
    // multiple of 16, Error(Io) when the file cannot be created.
    explicit TiffWriter(TiffSpec spec);
    // Removes the ".part" file unless finish() succeeded.
    ~TiffWriter();
    TiffWriter(const TiffWriter&) = delete;
    TiffWriter& operator=(const TiffWriter&) = delete;

    // Appends the JPEG stream of tile (column, row) of `level`. Throws Error(InvalidArgument) for a tile
    // outside the grid or given twice, Error(Io) / Error(ResourceExhausted) when writing fails, and
    // Error(Unsupported) when a classic TIFF would pass 4 GiB.
    void add_tile(int level, int column, int row, std::span<const std::uint8_t> jpeg);

    // Writes the IFDs and renames the file into place. Throws Error(InvalidArgument) naming a level with
    // missing tiles, and write errors as add_tile.
    void finish();

private:
    struct FileCloser {
        void operator()(std::FILE* f) const noexcept { std::fclose(f); }
    };
    void write(const void* data, std::size_t size);

    TiffSpec spec_;
    std::string part_path_;
    std::unique_ptr<std::FILE, FileCloser> file_;
    std::uint64_t end_ = 0;                            // bytes written so far
    std::vector<std::vector<std::uint64_t>> offsets_;  // per level, row-major tiles; 0 = not yet written
    std::vector<std::vector<std::uint64_t>> counts_;
    bool finished_ = false;
};

}  // namespace scalestain
