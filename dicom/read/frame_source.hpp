// Decodes tiles of a described level (wsi_level.hpp) to 8-bit RGB, opening each instance's pixel data on
// first use and reading only the bytes of the frames asked for.
//
// Thread safety: a FrameSource owns open files, a fragment index per file and decoders; it is NOT
// thread-safe. Give each worker thread its own FrameSource; several may read the same files at once.
// The WsiLevel passed in is only read and must outlive the call.
#pragma once

#include <functional>
#include <memory>
#include <string>

#include "dicom/core/wsi_level.hpp"
#include "pipeline/image.hpp"

namespace scalestain {

// What read_tile found.
enum class TileStatus {
    Decoded,  // the frame was decoded into the tile
    Absent,   // no frame for this tile (sparse level with a hole): background
    Broken,   // the frame could not be read or decoded: background, and the problem handler was called
};

class FrameSource {
public:
    // Background of absent tiles, broken frames and pixels beyond the total pixel matrix.
    static constexpr Rgb8 kBackground{255, 255, 255};

    // Receives one message per broken frame: "frame N of FILE: reason" (N is the 1-based DICOM frame
    // number within FILE). Called on the reading thread; may be empty (problems are then only visible as
    // TileStatus::Broken).
    using ProblemHandler = std::function<void(const std::string& message)>;

    // Opens nothing yet. Throws Error(ResourceExhausted) when the JPEG decoder cannot be created.
    explicit FrameSource(ProblemHandler on_problem = {});
    ~FrameSource();
    FrameSource(FrameSource&&) noexcept;
    FrameSource& operator=(FrameSource&&) noexcept;
    FrameSource(const FrameSource&) = delete;
    FrameSource& operator=(const FrameSource&) = delete;

    // Decodes tile (col, row) of `level` into `out`, which must be exactly tile_columns x tile_rows. Edge
    // tiles are decoded whole: the part beyond the total pixel matrix holds whatever the frame holds.
    // Returns how the tile was filled. Throws Error(InvalidArgument) when (col, row) is outside the tile
    // grid or `out` has the wrong size; a broken frame never throws (see TileStatus::Broken).
    TileStatus read_tile(const WsiLevel& level, int col, int row, RgbView out);

    // Fills `out` with the pixels [x, x + out.width()) x [y, y + out.height()) of the level's total pixel
    // matrix; pixels outside the matrix, of absent tiles and of broken frames get kBackground. Returns the
    // number of broken frames met. Throws Error(InvalidArgument) for a negative x or y.
    int read_region(const WsiLevel& level, int x, int y, RgbView out);

    // The strip of tile row `row`, cropped to the matrix: `out` must be total_columns wide and
    // min(tile_rows, total_rows - row * tile_rows) high. Returns the number of broken frames met. Throws
    // Error(InvalidArgument) for a row outside the grid or a wrongly sized `out`.
    int read_tile_row(const WsiLevel& level, int row, RgbView out);

    // Closes every open file (they reopen on demand). Never throws.
    void close_all() noexcept;

private:
    struct State;
    std::unique_ptr<State> state_;
};

}  // namespace scalestain
