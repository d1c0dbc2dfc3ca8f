// `scalestain info`: what a set of DICOM files holds, as scalestain sees it: series, levels, tiles,
// transfer syntaxes, lenient-reading notes, and the Scale Stain metadata of derived series (grouped per
// folder, as the slide scan skips their MONOCHROME2 instances).
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <vector>

#include "dicom/core/stain_metadata.hpp"
#include "dicom/read/wsi_series_reader.hpp"
#include "pipeline/base/error.hpp"
#include "service/cli/command_line.hpp"
#include "service/cli/commands.hpp"

namespace scalestain::cli {
namespace {

const char* flavor_name(ImageFlavor f) {
    switch (f) {
        case ImageFlavor::Volume:
            return "VOLUME";
        case ImageFlavor::Label:
            return "LABEL";
        case ImageFlavor::Overview:
            return "OVERVIEW";
        case ImageFlavor::Thumbnail:
            return "THUMBNAIL";
    }
    return "?";
}

void print_stain(const StainMetadata& m) {
    std::printf("  Scale Stain: stain %s, target channel %s, sensitivity %s (source level %d, %.6g x %.6g mm/px",
                m.preset.c_str(), m.channel_names[std::size_t(m.target_channel)].c_str(), m.sensitivity_label.c_str(),
                m.start_level, m.start_pixel_spacing_column_mm, m.start_pixel_spacing_row_mm);
    if (m.nominal_magnification) std::printf(", %gx", *m.nominal_magnification);
    std::printf("), od %g -> 0 .. %g -> 255", m.od_background, m.od_full);
    if (m.gate_kind == GateKind::Median)
        std::printf(", gate median %dx%d: kept where the median reaches %g or the pixel %g", m.gate_size, m.gate_size,
                    m.od_background, m.od_strong);
    else std::printf(", gate none");
    if (!m.floor_source.empty()) std::printf(" (floor %s)", m.floor_source.c_str());
    std::printf(", software %s\n", m.software_version.c_str());
    if (!m.vector_source.empty()) std::printf("    vectors: %s\n", m.vector_source.c_str());
    for (std::size_t c = 0; c < 3; ++c) {
        std::printf("    %-16s od %.4f %.4f %.4f", m.channel_names[c].c_str(), m.od_vectors[c][0], m.od_vectors[c][1],
                    m.od_vectors[c][2]);
        if (!m.vector_source.empty() && c < 2)
            std::printf("  %s, %.1f degrees from the preset's", m.vector_source.c_str(), m.angles_to_preset[c]);
        std::printf("\n");
    }
}

// The Scale Stain block of `path`; nullopt for a file without one (a source slide). A block that is there
// but unreadable is reported and also yields nullopt.
std::optional<StainMetadata> stain_of(const std::string& path) {
    try {
        return read_stain_metadata(path);
    } catch (const Error& e) {
        if (e.code() != ErrorCode::NotFound)
            std::printf("  stain metadata of %s unreadable: %s\n", path.c_str(), e.what());
        return std::nullopt;
    }
}

// Derived instances found among the files the slide scan skips: the scan takes RGB slides only, and
// Scale Stain maps are MONOCHROME2. One group per folder and stain metadata, i.e. per derived pyramid.
struct DerivedGroup {
    std::string folder;
    StainMetadata stain;
    int instances = 0;
};

std::vector<DerivedGroup> derived_groups(std::vector<ScanProblem>& problems) {
    std::vector<DerivedGroup> groups;
    std::erase_if(problems, [&groups](const ScanProblem& p) {
        if (p.path.empty()) return false;
        StainMetadata stain;
        try {
            stain = read_stain_metadata(p.path);
        } catch (const Error&) {
            return false;  // not a derived instance: stays a problem
        }
        const std::string folder = std::filesystem::path(p.path).parent_path().string();
        auto g = std::find_if(groups.begin(), groups.end(),
                              [&](const DerivedGroup& d) { return d.folder == folder && d.stain == stain; });
        if (g == groups.end()) g = groups.insert(groups.end(), DerivedGroup{folder, stain, 0});
        ++g->instances;
        return true;
    });
    return groups;
}

}  // namespace

int run_info(const Args& args) {
    const CommandLine cl(args, {});
    if (cl.help()) {
        std::puts(
            "usage: scalestain info PATH...\n\n"
            "Describes the VL Whole Slide Microscopy series found in the files and folders given: levels with\n"
            "their sizes, tiles, pixel spacing, transfer syntax and organisation, associated images, notes on\n"
            "what was assumed while reading, files that were skipped and why, and for Scale Stain series the\n"
            "stain metadata they carry.");
        return 0;
    }
    if (cl.positionals().empty())
        throw Error(ErrorCode::InvalidArgument, "no input given (usage: scalestain info PATH...)");
    const ScanResult found = scan_paths(cl.positionals());
    for (const WsiSeries& s : found.series) {
        std::printf("series %s (study %s)\n", s.series_instance_uid.c_str(), s.study_instance_uid.c_str());
        if (!s.series_description.empty()) std::printf("  description: %s\n", s.series_description.c_str());
        std::printf("  container: %s, specimen description: %s, %llu bytes in files\n",
                    s.container_identifier.empty() ? "(none)" : s.container_identifier.c_str(),
                    s.has_specimen_description ? "yes" : "no", static_cast<unsigned long long>(s.total_source_bytes));
        for (std::size_t i = 0; i < s.levels.size(); ++i) {
            const WsiLevel& l = s.levels[i];
            std::printf("  level %zu: %dx%d, tiles %dx%d (%dx%d grid, %d frames in %zu instance%s), %s, %s, %s", i,
                        l.grid.total_columns, l.grid.total_rows, l.grid.tile_columns, l.grid.tile_rows,
                        l.grid.tiles_across(), l.grid.tiles_down(), l.number_of_frames, l.instances.size(),
                        l.instances.size() == 1 ? "" : "s",
                        l.organization == TileOrganization::TiledFull ? "TILED_FULL" : "TILED_SPARSE",
                        l.photometric_interpretation.c_str(), l.transfer_syntax_uid.c_str());
            if (l.pixel_spacing_column_mm) std::printf(", %.6g mm/px", *l.pixel_spacing_column_mm);
            std::printf("\n");
            for (const std::string& n : l.notes) std::printf("    note: %s\n", n.c_str());
        }
        for (const WsiAssociatedImage& a : s.associated_images)
            std::printf("  %s %dx%d (not processed) %s\n", flavor_name(a.flavor), a.columns, a.rows, a.path.c_str());
        for (const std::string& n : s.notes) std::printf("  note: %s\n", n.c_str());
        if (const auto stain = stain_of(s.representative_path)) print_stain(*stain);
    }
    std::vector<ScanProblem> problems = found.problems;
    const std::vector<DerivedGroup> derived = derived_groups(problems);
    for (const DerivedGroup& g : derived) {
        std::printf("Scale Stain series in %s (%d instance%s)\n", g.folder.c_str(), g.instances,
                    g.instances == 1 ? "" : "s");
        print_stain(g.stain);
    }
    for (const ScanProblem& p : problems) std::printf("skipped %s\n", p.message.c_str());
    if (found.series.empty() && derived.empty()) {
        if (!problems.empty()) return 1;
        throw Error(ErrorCode::NotFound, "no VL Whole Slide Microscopy instance found");
    }
    return 0;
}

}  // namespace scalestain::cli
