#include "dicom/read/wsi_series_reader.hpp"

#include <algorithm>
#include <filesystem>
#include <map>
#include <set>
#include <system_error>

#include "dicom/read/detail/instance_description.hpp"

namespace scalestain {
namespace {

namespace fs = std::filesystem;

void collect_files(const std::string& path, std::vector<std::string>& out) {
    std::error_code ec;
    const fs::file_status status = fs::status(path, ec);
    if (ec || !fs::exists(status)) throw Error(ErrorCode::NotFound, path + ": no such file or folder");
    if (!fs::is_directory(status)) {
        out.push_back(path);
        return;
    }
    std::vector<std::string> found;
    for (auto it = fs::recursive_directory_iterator(path, fs::directory_options::skip_permission_denied, ec);
         !ec && it != fs::recursive_directory_iterator(); it.increment(ec)) {
        if (it->is_regular_file(ec)) found.push_back(it->path().string());
    }
    std::sort(found.begin(), found.end());
    out.insert(out.end(), found.begin(), found.end());
}

void add_note(WsiLevel& level, const std::string& note) {
    if (std::find(level.notes.begin(), level.notes.end(), note) == level.notes.end()) level.notes.push_back(note);
}

// Builds one level from instances with equal tile grids: merges their frames and keeps one focal plane and
// one optical path.
WsiLevel assemble_level(std::vector<InstanceDescription*>& parts, const ScanOptions& options) {
    const InstanceDescription& first = *parts.front();
    WsiLevel level;
    level.series_instance_uid = first.series_uid;
    level.frame_of_reference_uid = first.frame_of_reference_uid;
    level.grid = first.grid;
    level.pixel_spacing_row_mm = first.spacing_row;
    level.pixel_spacing_column_mm = first.spacing_column;
    level.origin_x_mm = first.origin_x;
    level.origin_y_mm = first.origin_y;
    level.imaged_volume_width_mm = first.imaged_volume_width;
    level.imaged_volume_height_mm = first.imaged_volume_height;
    level.photometric_interpretation = first.instance.photometric_interpretation;
    level.samples_per_pixel = first.samples_per_pixel;
    level.bits_allocated = first.bits_allocated;
    level.bits_stored = first.bits_stored;
    level.transfer_syntax_uid = first.instance.transfer_syntax_uid;
    level.organization = first.organization;
    level.frame_order_assumed = first.order_assumed;

    std::set<double> planes;
    for (InstanceDescription* part : parts) {
        level.instances.push_back(part->instance);
        level.number_of_frames += part->instance.number_of_frames;
        for (const std::string& note : part->notes) add_note(level, part->instance.path + ": " + note);
        if (part->instance.transfer_syntax_uid != level.transfer_syntax_uid)
            add_note(level, "instances of this level use different transfer syntaxes");
        for (const std::string& id : part->optical_paths)
            if (std::find(level.optical_paths.begin(), level.optical_paths.end(), id) == level.optical_paths.end())
                level.optical_paths.push_back(id);
        for (const FramePlacement& frame : part->frames) {
            planes.insert(frame.plane_key);
            if (std::find(level.optical_paths.begin(), level.optical_paths.end(), frame.optical_path) ==
                level.optical_paths.end())
                level.optical_paths.push_back(frame.optical_path);
        }
        level.focal_planes = std::max(level.focal_planes, part->focal_planes);
    }
    level.focal_planes = std::max(level.focal_planes, int(planes.size()));

    const std::vector<double> plane_keys(planes.begin(), planes.end());
    std::size_t plane_index = 0;
    if (options.focal_plane != 0) {
        if (options.focal_plane > 0 && std::size_t(options.focal_plane) < plane_keys.size())
            plane_index = std::size_t(options.focal_plane);
        else add_note(level, "focal plane " + std::to_string(options.focal_plane) + " not present: using the first");
    }
    level.chosen_focal_plane = int(plane_index);
    if (!options.optical_path.empty()) {
        if (std::find(level.optical_paths.begin(), level.optical_paths.end(), options.optical_path) !=
            level.optical_paths.end())
            level.chosen_optical_path = options.optical_path;
        else add_note(level, "optical path '" + options.optical_path + "' not present: using the first");
    }
    if (level.chosen_optical_path.empty() && !level.optical_paths.empty())
        level.chosen_optical_path = level.optical_paths.front();
    if (level.focal_planes > 1)
        add_note(level,
                 std::to_string(level.focal_planes) + " focal planes: using plane " + std::to_string(plane_index));
    if (level.optical_paths.size() > 1)
        add_note(level, std::to_string(level.optical_paths.size()) + " optical paths: using '" +
                            level.chosen_optical_path + "'");

    level.tiles.assign(std::size_t(level.grid.tiles_across()) * std::size_t(level.grid.tiles_down()), FrameRef{});
    int duplicates = 0;
    for (std::size_t i = 0; i < parts.size(); ++i) {
        for (const FramePlacement& frame : parts[i]->frames) {
            const bool plane_ok = plane_keys.empty() || frame.plane_key == plane_keys[plane_index];
            const bool path_ok = level.optical_paths.size() <= 1 || frame.optical_path == level.chosen_optical_path;
            if (!plane_ok || !path_ok) continue;
            FrameRef& slot = level.tiles[std::size_t(frame.tile_index)];
            if (slot.present()) {
                ++duplicates;
                continue;
            }
            slot = FrameRef{int(i), frame.frame};
        }
    }
    if (duplicates > 0)
        add_note(level, std::to_string(duplicates) + " frames for tiles already given by another frame: ignored");
    const auto missing =
        std::count_if(level.tiles.begin(), level.tiles.end(), [](const FrameRef& r) { return !r.present(); });
    if (missing > 0) add_note(level, std::to_string(missing) + " tiles absent: read as background");
    return level;
}

WsiSeries assemble_series(std::vector<InstanceDescription*>& members, const ScanOptions& options) {
    WsiSeries series;
    std::map<TileGrid, std::vector<InstanceDescription*>> by_grid;
    for (InstanceDescription* d : members) {
        series.total_source_bytes += d->instance.file_bytes;
        if (series.container_identifier.empty()) series.container_identifier = d->container_identifier;
        series.has_specimen_description |= d->has_specimen_description;
        if (d->flavor == ImageFlavor::Volume) {
            by_grid[d->grid].push_back(d);
        } else {
            series.associated_images.push_back(
                {d->flavor, d->instance.path, d->instance.sop_instance_uid, d->grid.total_columns, d->grid.total_rows});
        }
    }
    for (auto& [key, parts] : by_grid) series.levels.push_back(assemble_level(parts, options));
    std::stable_sort(series.levels.begin(), series.levels.end(), [](const WsiLevel& a, const WsiLevel& b) {
        return std::int64_t(a.grid.total_columns) * a.grid.total_rows >
               std::int64_t(b.grid.total_columns) * b.grid.total_rows;
    });
    for (const WsiLevel& level : series.levels) {
        if (std::find(series.frame_of_reference_uids.begin(), series.frame_of_reference_uids.end(),
                      level.frame_of_reference_uid) == series.frame_of_reference_uids.end())
            series.frame_of_reference_uids.push_back(level.frame_of_reference_uid);
    }
    if (series.frame_of_reference_uids.size() > 1)
        series.notes.push_back("levels disagree on the Frame of Reference UID (" +
                               std::to_string(series.frame_of_reference_uids.size()) + " distinct values)");
    if (series.levels.empty()) series.notes.push_back("no VOLUME level");

    // Series-level attributes come from the base level when there is one.
    const InstanceDescription* base = members.front();
    if (!series.levels.empty()) {
        for (InstanceDescription* d : members)
            if (d->instance.path == series.levels.front().instances.front().path) base = d;
    }
    series.study_instance_uid = base->study_uid;
    series.series_instance_uid = base->series_uid;
    series.series_description = base->series_description;
    series.study_description = base->study_description;
    series.patient_id = base->patient_id;
    series.patient_name = base->patient_name;
    series.representative_path = base->instance.path;
    return series;
}

}  // namespace

ScanResult scan_paths(const std::vector<std::string>& files_or_folders, const ScanOptions& options) {
    std::vector<std::string> files;
    for (const std::string& path : files_or_folders) collect_files(path, files);

    ScanResult result;
    std::vector<InstanceDescription> described;
    described.reserve(files.size());
    std::set<std::string> seen_instances;
    for (const std::string& path : files) {
        try {
            InstanceDescription d = describe_instance(path);
            if (!d.instance.sop_instance_uid.empty() && !seen_instances.insert(d.instance.sop_instance_uid).second) {
                result.problems.push_back({path, ErrorCode::InvalidArgument,
                                           path + ": SOP Instance UID " + d.instance.sop_instance_uid +
                                               " already read from another file: ignored"});
                continue;
            }
            described.push_back(std::move(d));
        } catch (const Error& e) {
            result.problems.push_back({path, e.code(), e.what()});
        }
    }

    std::vector<std::string> order;
    std::map<std::string, std::vector<InstanceDescription*>> by_series;
    for (InstanceDescription& d : described) {
        auto& members = by_series[d.series_uid];
        if (members.empty()) order.push_back(d.series_uid);
        members.push_back(&d);
    }
    for (const std::string& uid : order) result.series.push_back(assemble_series(by_series[uid], options));
    return result;
}

WsiSeries read_single_series(const std::vector<std::string>& files_or_folders, const ScanOptions& options) {
    ScanResult result = scan_paths(files_or_folders, options);
    if (result.series.empty()) {
        if (!result.problems.empty()) throw Error(result.problems.front().code, result.problems.front().message);
        throw Error(ErrorCode::NotFound, "no VL Whole Slide Microscopy image found");
    }
    if (result.series.size() > 1) {
        throw Error(ErrorCode::InvalidArgument,
                    std::to_string(result.series.size()) + " series found where one was expected");
    }
    if (result.series.front().levels.empty()) {
        throw Error(ErrorCode::Unsupported,
                    "series " + result.series.front().series_instance_uid + " has no VOLUME level");
    }
    return std::move(result.series.front());
}

}  // namespace scalestain
