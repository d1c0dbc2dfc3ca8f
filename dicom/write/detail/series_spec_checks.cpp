#include "dicom/write/detail/series_spec_checks.hpp"

#include <cmath>
#include <ctime>

#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

[[noreturn]] void invalid(std::string_view series, const std::string& what) {
    throw Error(ErrorCode::InvalidArgument, std::string(series) + ": " + what);
}

}  // namespace

void check_tile_size(std::string_view series, int columns, int rows) {
    if (columns < 1 || columns > 65535 || rows < 1 || rows > 65535)
        invalid(series, "tile size " + std::to_string(columns) + "x" + std::to_string(rows) + " is outside 1..65535");
}

void check_level_sizes(std::string_view series, std::string_view first_level,
                       const std::vector<PyramidLevelSize>& levels) {
    if (levels.empty()) invalid(series, "no levels");
    const std::string first(first_level);
    const PyramidLevelSize& top = levels[0];
    if (top.columns < 1 || top.rows < 1) invalid(series, "the " + first + " level is empty");
    for (std::size_t i = 0; i < levels.size(); ++i) {
        const PyramidLevelSize& level = levels[i];
        const int d = level.downsample;
        if (d < 1 || (d & (d - 1)) != 0)
            invalid(series, "level " + std::to_string(i) + " downsample is not a power of two");
        if (i > 0 && d <= levels[i - 1].downsample) invalid(series, "levels must be ordered by increasing downsample");
        // Sizes follow from the first level written: a pyramid may leave out levels above it (a derived
        // series without its start level starts at downsample 2), and ceil(ceil(n / a) / b) = ceil(n / ab).
        const int r = d / top.downsample;
        if (level.columns != (top.columns + r - 1) / r || level.rows != (top.rows + r - 1) / r)
            invalid(series, "level " + std::to_string(i) + " is " + std::to_string(level.columns) + "x" +
                                std::to_string(level.rows) + ", expected the " + first + " level divided by " +
                                std::to_string(r) + " rounded up");
    }
}

void check_level_geometry(std::string_view series, const LevelGeometry& g) {
    for (double v : {g.spacing_row_mm, g.spacing_column_mm, g.imaged_volume_width_mm, g.imaged_volume_height_mm})
        if (!(v > 0) || !std::isfinite(v)) invalid(series, "a level's spacing and imaged volume size must be positive");
    if (!std::isfinite(g.origin_x_mm) || !std::isfinite(g.origin_y_mm))
        invalid(series, "a level's origin is not finite");
}

void check_content_datetime(std::string_view series, const std::string& datetime) {
    if (!datetime.empty() && (datetime.size() != 14 || datetime.find_first_not_of("0123456789") != std::string::npos))
        invalid(series, "content date-time must be YYYYMMDDHHMMSS: " + datetime);
}

std::string local_datetime_now() {
    const std::time_t t = std::time(nullptr);
    std::tm local{};
    localtime_r(&t, &local);
    char buffer[16];
    std::strftime(buffer, sizeof buffer, "%Y%m%d%H%M%S", &local);
    return buffer;
}

}  // namespace scalestain
