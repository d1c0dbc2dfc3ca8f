// Checks the frame order of levels whose file did not say how its frames are laid out. Such files exist
// with frames stored column by column, which read in the TILED_FULL order (row by row) scrambles the
// slide; the seams between neighbouring tiles tell the two orders apart.
#pragma once

#include "dicom/read/frame_source.hpp"
#include "dicom/core/wsi_level.hpp"

namespace scalestain {

// For a level with frame_order_assumed set, one instance and one frame per tile on a grid of at least
// 2 x 2 tiles: decodes the frames of the top-left window of up to 6 x 6 tiles under both orders, and
// when column-by-column order gives clearly smoother seams (less than half the mean difference across
// tile edges), rewrites level.tiles accordingly and adds a note. Any other level is left alone.
// Returns true when the order was changed. Reads pixels through `source` (broken frames are reported by
// its handler and count as background). Not thread-safe for one `level`; see FrameSource for `source`.
bool resolve_assumed_frame_order(WsiLevel& level, FrameSource& source);

}  // namespace scalestain
