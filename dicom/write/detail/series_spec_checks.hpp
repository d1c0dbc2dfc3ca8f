// Internal to dicom/: the checks the series writers (derived_series_writer.hpp, source_series_writer.hpp)
// make alike on their specs, and the content date-time they default to. Each check throws
// Error(InvalidArgument) "<series>: <what is wrong>", `series` naming the kind of series ("derived series").
// Thread-safe.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "dicom/write/derived_series_writer.hpp"

namespace scalestain {

// The size of one pyramid level.
struct PyramidLevelSize {
    int columns = 0;
    int rows = 0;
    int downsample = 1;
};

// The sizes of `levels`, any type with columns, rows and downsample.
template <class Level>
std::vector<PyramidLevelSize> level_sizes(const std::vector<Level>& levels) {
    std::vector<PyramidLevelSize> sizes;
    sizes.reserve(levels.size());
    for (const Level& level : levels) sizes.push_back({level.columns, level.rows, level.downsample});
    return sizes;
}

// Tile (frame) size within 1..65535 both ways (Rows and Columns are US).
void check_tile_size(std::string_view series, int columns, int rows);

// At least one level; levels[0], the `first_level` level ("base", "start"), is not empty; downsamples are
// powers of two in increasing order (levels[0]'s is usually 1; more when levels above it are left out), and
// each level is levels[0] divided by its downsample relative to levels[0]'s, rounded up.
void check_level_sizes(std::string_view series, std::string_view first_level,
                       const std::vector<PyramidLevelSize>& levels);

// Spacings and imaged volume size positive and finite, origin finite.
void check_level_geometry(std::string_view series, const LevelGeometry& geometry);

// Empty (meaning now) or 14 digits YYYYMMDDHHMMSS.
void check_content_datetime(std::string_view series, const std::string& datetime);

// The current local time as YYYYMMDDHHMMSS.
std::string local_datetime_now();

}  // namespace scalestain
