#include "pipeline/sensitivity_plan.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>

#include "pipeline/base/error.hpp"
#include "pipeline/subsample.hpp"

namespace scalestain {
namespace {

// Half an octave would make a level ambiguous between two steps; a quarter leaves room for rounding.
constexpr double kMatchToleranceOctaves = 0.25;
constexpr double kReferenceMagnification = 40.0;
constexpr double kMagnificationMicrometres = 10.0;  // 0.25 um/px is 40x

int ceil_div(int a, int b) { return a / b + (a % b != 0); }

void check_tile_size(int tile_width, int tile_height) {
    if (tile_width <= 0 || tile_height <= 0) {
        throw Error(ErrorCode::InvalidArgument, "tile size must be positive, got " + std::to_string(tile_width) + "x" +
                                                    std::to_string(tile_height));
    }
}

// log2 of how many times level `to` is smaller than level `from`, averaged over both axes.
double octaves_between(const SourceLevel& from, const SourceLevel& to) {
    return 0.5 * (std::log2(double(from.width) / to.width) + std::log2(double(from.height) / to.height));
}

// Spacing of every level: its own, or one derived from a level that has one (the largest such level).
std::vector<std::optional<double>> resolve_spacings(std::span<const SourceLevel> levels,
                                                    const std::vector<int>& by_size) {
    std::vector<std::optional<double>> spacing(levels.size());
    const auto reference = std::find_if(by_size.begin(), by_size.end(),
                                        [&](int i) { return levels[std::size_t(i)].spacing_um.has_value(); });
    for (std::size_t i = 0; i < levels.size(); ++i) {
        if (levels[i].spacing_um) {
            spacing[i] = levels[i].spacing_um;
        } else if (reference != by_size.end()) {
            const SourceLevel& ref = levels[std::size_t(*reference)];
            spacing[i] = *ref.spacing_um * std::exp2(octaves_between(ref, levels[i]));
        }
    }
    return spacing;
}

std::optional<int> matching_source_level(std::span<const SourceLevel> levels, const SourceLevel& start, int k) {
    std::optional<int> best;
    double best_error = kMatchToleranceOctaves;
    for (std::size_t j = 0; j < levels.size(); ++j) {
        const double error = std::abs(octaves_between(start, levels[j]) - k);
        if (error < best_error) {
            best_error = error;
            best = int(j);
        }
    }
    return best;
}

}  // namespace

std::vector<LevelSize> pyramid_level_sizes(int width, int height, int tile_width, int tile_height) {
    check_tile_size(tile_width, tile_height);
    if (width <= 0 || height <= 0) {
        throw Error(ErrorCode::InvalidArgument,
                    "level size must be positive, got " + std::to_string(width) + "x" + std::to_string(height));
    }
    std::vector<LevelSize> sizes{{width, height}};
    while (sizes.back().width > tile_width || sizes.back().height > tile_height) {
        sizes.push_back({half_size(sizes.back().width), half_size(sizes.back().height)});
    }
    return sizes;
}

SensitivityPlan plan_sensitivities(std::span<const SourceLevel> levels, int tile_width, int tile_height) {
    check_tile_size(tile_width, tile_height);
    if (levels.empty()) throw Error(ErrorCode::InvalidArgument, "source pyramid has no levels");
    for (std::size_t i = 0; i < levels.size(); ++i) {
        const SourceLevel& l = levels[i];
        if (l.width <= 0 || l.height <= 0 || (l.spacing_um && !(*l.spacing_um > 0.0))) {
            throw Error(ErrorCode::InvalidArgument,
                        "source level " + std::to_string(i) + " has size " + std::to_string(l.width) + "x" +
                            std::to_string(l.height) +
                            (l.spacing_um ? " and spacing " + std::to_string(*l.spacing_um) + " um" : std::string()) +
                            "; sizes and spacings must be positive");
        }
    }
    std::vector<int> by_size(levels.size());
    std::iota(by_size.begin(), by_size.end(), 0);
    std::sort(by_size.begin(), by_size.end(),
              [&](int a, int b) { return levels[std::size_t(a)].width > levels[std::size_t(b)].width; });
    for (std::size_t i = 1; i < by_size.size(); ++i) {
        if (levels[std::size_t(by_size[i])].width == levels[std::size_t(by_size[i - 1])].width) {
            throw Error(ErrorCode::InvalidArgument, "source levels " + std::to_string(by_size[i - 1]) + " and " +
                                                        std::to_string(by_size[i]) + " have the same width " +
                                                        std::to_string(levels[std::size_t(by_size[i])].width));
        }
    }
    const auto spacings = resolve_spacings(levels, by_size);

    SensitivityPlan plan{tile_width, tile_height, {}};
    for (int s : by_size) {
        const SourceLevel& start = levels[std::size_t(s)];
        const auto sizes = pyramid_level_sizes(start.width, start.height, tile_width, tile_height);
        if (sizes.size() < 2) continue;
        StartLevelPlan pyramid;
        pyramid.source_level = s;
        if (const auto spacing = spacings[std::size_t(s)]) {
            pyramid.magnification = kMagnificationMicrometres / *spacing;
            pyramid.nominal_magnification =
                kReferenceMagnification *
                std::exp2(std::round(std::log2(*pyramid.magnification / kReferenceMagnification)));
        }
        for (std::size_t k = 0; k < sizes.size(); ++k) {
            PlannedLevel level;
            level.width = sizes[k].width;
            level.height = sizes[k].height;
            level.tiles_across = ceil_div(level.width, tile_width);
            level.tiles_down = ceil_div(level.height, tile_height);
            level.downsample = std::int64_t{1} << k;
            if (const auto spacing = spacings[std::size_t(s)]) level.spacing_um = *spacing * double(level.downsample);
            level.source_level = k == 0 ? std::optional<int>(s) : matching_source_level(levels, start, int(k));
            pyramid.levels.push_back(level);
        }
        plan.start_levels.push_back(std::move(pyramid));
    }
    return plan;
}

std::uint64_t tile_count(const StartLevelPlan& plan, bool include_start_level) {
    std::uint64_t n = 0;
    for (std::size_t k = include_start_level ? 0 : 1; k < plan.levels.size(); ++k) {
        n += std::uint64_t(plan.levels[k].tiles_across) * std::uint64_t(plan.levels[k].tiles_down);
    }
    return n;
}

std::uint64_t tile_count(const SensitivityPlan& plan, bool include_start_levels) {
    std::uint64_t n = 0;
    for (const auto& pyramid : plan.start_levels) n += tile_count(pyramid, include_start_levels);
    return n;
}

}  // namespace scalestain
