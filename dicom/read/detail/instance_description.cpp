#include "dicom/read/detail/instance_description.hpp"

#include <algorithm>
#include <filesystem>
#include <set>
#include <system_error>
#include <utility>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcsequen.h>

#include "dicom/core/dcmtk_util.hpp"
#include "dicom/core/file_header.hpp"
#include "dicom/core/transfer_syntax.hpp"
#include "dicom/read/instance_validator.hpp"

namespace scalestain {
namespace {

namespace fs = std::filesystem;
using dcmtk::get_double;
using dcmtk::get_int;
using dcmtk::get_item;
using dcmtk::get_string;

ImageFlavor flavor_of(const std::string& value3) {
    if (value3 == "LABEL") return ImageFlavor::Label;
    if (value3 == "OVERVIEW") return ImageFlavor::Overview;
    if (value3 == "THUMBNAIL") return ImageFlavor::Thumbnail;
    return ImageFlavor::Volume;
}

void check_pixel_format(const std::string& path, const std::string& photometric, int samples, int bits) {
    static const std::set<std::string> kColour = {"RGB", "YBR_FULL", "YBR_FULL_422", "YBR_ICT", "YBR_RCT"};
    if (samples != 3 || bits != 8 || !kColour.count(photometric)) {
        throw Error(ErrorCode::Unsupported,
                    path + " is " + (photometric.empty() ? std::string("unlabelled") : photometric) + " " +
                        std::to_string(bits) + "-bit (" + std::to_string(samples) +
                        (samples == 1 ? " sample" : " samples") +
                        " per pixel): only RGB slides (3 samples of 8 bits; RGB, YBR_FULL, YBR_FULL_422, "
                        "YBR_ICT or YBR_RCT) are supported");
    }
}

// Pixel spacing: shared functional groups, else the first frame's, else Imaged Volume size / matrix size.
void read_spacing(DcmItem& ds, InstanceDescription& d) {
    for (DcmItem* groups :
         {get_item(ds, DCM_SharedFunctionalGroupsSequence), get_item(ds, DCM_PerFrameFunctionalGroupsSequence)}) {
        if (!groups) continue;
        if (DcmItem* measures = get_item(*groups, DCM_PixelMeasuresSequence)) {
            d.spacing_row = get_double(*measures, DCM_PixelSpacing, 0);
            d.spacing_column = get_double(*measures, DCM_PixelSpacing, 1);
            if (d.spacing_row && d.spacing_column && *d.spacing_row > 0 && *d.spacing_column > 0) return;
        }
    }
    const auto& width = d.imaged_volume_width;
    const auto& height = d.imaged_volume_height;
    if (width && height) {
        d.spacing_column = *width / d.grid.total_columns;
        d.spacing_row = *height / d.grid.total_rows;
        d.notes.push_back("pixel spacing derived from Imaged Volume Width/Height");
        return;
    }
    d.spacing_row.reset();
    d.spacing_column.reset();
    d.notes.push_back("no pixel spacing");
}

std::vector<std::string> optical_path_ids(DcmItem& ds) {
    std::vector<std::string> ids;
    const unsigned long n = dcmtk::count_items(ds, DCM_OpticalPathSequence);
    for (unsigned long i = 0; i < n; ++i) {
        if (DcmItem* path = get_item(ds, DCM_OpticalPathSequence, i))
            ids.push_back(get_string(*path, DCM_OpticalPathIdentifier));
    }
    return ids;
}

std::string frame_optical_path(DcmItem* groups) {
    if (!groups) return {};
    DcmItem* id = get_item(*groups, DCM_OpticalPathIdentificationSequence);
    return id ? get_string(*id, DCM_OpticalPathIdentifier) : std::string();
}

void place_tiled_full(const std::string& path, DcmItem& ds, InstanceDescription& d) {
    const long across = d.grid.tiles_across();
    const long down = d.grid.tiles_down();
    const long per_plane = across * down;
    const long paths = std::max<long>(1, long(d.optical_paths.size()));
    const long capacity = per_plane * d.focal_planes * paths;
    const long offset = get_int(ds, DCM_ConcatenationFrameOffsetNumber).value_or(0);
    if (offset < 0 || offset + d.instance.number_of_frames > capacity) {
        throw Error(ErrorCode::CorruptData,
                    path + ": " + std::to_string(d.instance.number_of_frames) + " frames (offset " +
                        std::to_string(offset) + ") but a TILED_FULL matrix of " + std::to_string(across) + " x " +
                        std::to_string(down) + " tiles x " + std::to_string(d.focal_planes) + " focal planes x " +
                        std::to_string(paths) + " optical paths holds " + std::to_string(capacity));
    }
    for (int f = 0; f < d.instance.number_of_frames; ++f) {
        const long g = offset + f;
        FramePlacement p;
        p.frame = f;
        p.tile_index = int(g % per_plane);
        p.plane_key = double((g / per_plane) % d.focal_planes);
        const long path_index = g / (per_plane * d.focal_planes);
        p.optical_path = d.optical_paths.empty() ? std::string() : d.optical_paths[std::size_t(path_index)];
        d.frames.push_back(std::move(p));
    }
}

void place_tiled_sparse(const std::string& path, DcmItem& ds, InstanceDescription& d) {
    const int across = d.grid.tiles_across();
    DcmItem* shared = get_item(ds, DCM_SharedFunctionalGroupsSequence);
    const std::string shared_path = frame_optical_path(shared);
    int outside = 0;
    DcmSequenceOfItems* per_frame = nullptr;
    ds.findAndGetSequence(DCM_PerFrameFunctionalGroupsSequence, per_frame);
    DcmObject* item = nullptr;
    for (int f = 0; f < d.instance.number_of_frames; ++f) {
        // Walked item after item: indexed access restarts from the first item, quadratic in frames.
        item = per_frame ? per_frame->nextInContainer(item) : nullptr;
        DcmItem* groups = dynamic_cast<DcmItem*>(item);
        DcmItem* position = groups ? get_item(*groups, DCM_PlanePositionSlideSequence) : nullptr;
        const auto x = position ? get_int(*position, DCM_ColumnPositionInTotalImagePixelMatrix) : std::nullopt;
        const auto y = position ? get_int(*position, DCM_RowPositionInTotalImagePixelMatrix) : std::nullopt;
        if (!x || !y) {
            throw Error(ErrorCode::CorruptData, path + ": frame " + std::to_string(f + 1) +
                                                    " of a TILED_SPARSE image has no position in the "
                                                    "Plane Position (Slide) Sequence");
        }
        if (*x < 1 || *y < 1 || *x > d.grid.total_columns || *y > d.grid.total_rows) {
            ++outside;
            continue;
        }
        if ((*x - 1) % d.grid.tile_columns != 0 || (*y - 1) % d.grid.tile_rows != 0) {
            throw Error(ErrorCode::Unsupported, path + ": frame " + std::to_string(f + 1) + " at column " +
                                                    std::to_string(*x) + ", row " + std::to_string(*y) +
                                                    " is not on the " + std::to_string(d.grid.tile_columns) + " x " +
                                                    std::to_string(d.grid.tile_rows) + " tile grid");
        }
        FramePlacement p;
        p.frame = f;
        p.tile_index = int((*y - 1) / d.grid.tile_rows) * across + int((*x - 1) / d.grid.tile_columns);
        p.plane_key = get_double(*position, DCM_ZOffsetInSlideCoordinateSystem).value_or(0.0);
        p.optical_path = frame_optical_path(groups);
        if (p.optical_path.empty()) p.optical_path = shared_path;
        if (p.optical_path.empty() && !d.optical_paths.empty()) p.optical_path = d.optical_paths.front();
        d.frames.push_back(std::move(p));
    }
    if (outside > 0)
        d.notes.push_back(std::to_string(outside) + " frames positioned outside the total pixel matrix ignored");
}

bool has_frame_positions(DcmItem& ds, int frames) {
    if (long(dcmtk::count_items(ds, DCM_PerFrameFunctionalGroupsSequence)) < frames) return false;
    DcmItem* groups = get_item(ds, DCM_PerFrameFunctionalGroupsSequence);
    DcmItem* position = groups ? get_item(*groups, DCM_PlanePositionSlideSequence) : nullptr;
    return position && get_int(*position, DCM_ColumnPositionInTotalImagePixelMatrix).has_value();
}

}  // namespace

InstanceDescription describe_instance(const std::string& path, PixelFormats formats) {
    InstanceDescription d;
    d.instance.path = path;
    std::error_code ec;
    d.instance.file_bytes = fs::file_size(path, ec);
    if (ec) throw Error(ErrorCode::Io, path + ": cannot read file size: " + ec.message());

    const FileHeader header = read_file_header(path);
    require_sop_class(path, header.sop_class_uid, kVlWholeSlideMicroscopySopClass);
    DcmDataset& ds = header.dataset();
    WsiInstance& inst = d.instance;
    inst.sop_class_uid = header.sop_class_uid;
    inst.sop_instance_uid = header.sop_instance_uid;
    inst.transfer_syntax_uid = header.transfer_syntax_uid;
    if (header.transfer_syntax_detected)
        d.notes.push_back("no Transfer Syntax UID in the file meta information: detected " + inst.transfer_syntax_uid);
    if (transfer_syntax_kind(inst.transfer_syntax_uid) == PixelEncoding::Unsupported) {
        throw Error(ErrorCode::Unsupported,
                    path + ": transfer syntax " + uid_with_name(inst.transfer_syntax_uid) + " is not supported");
    }

    inst.photometric_interpretation = get_string(ds, DCM_PhotometricInterpretation);
    d.samples_per_pixel = int(get_int(ds, DCM_SamplesPerPixel).value_or(1));
    d.bits_allocated = int(get_int(ds, DCM_BitsAllocated).value_or(0));
    d.bits_stored = int(get_int(ds, DCM_BitsStored).value_or(d.bits_allocated));
    if (formats == PixelFormats::ColourSlides)
        check_pixel_format(path, inst.photometric_interpretation, d.samples_per_pixel, d.bits_allocated);
    inst.planar_configuration = int(get_int(ds, DCM_PlanarConfiguration).value_or(0));

    const std::string type3 = get_string(ds, DCM_ImageType, 2);
    if (type3.empty()) d.notes.push_back("no Image Type value 3: taken as VOLUME");
    d.flavor = flavor_of(type3);

    d.study_uid = get_string(ds, DCM_StudyInstanceUID);
    d.series_uid = get_string(ds, DCM_SeriesInstanceUID);
    d.frame_of_reference_uid = get_string(ds, DCM_FrameOfReferenceUID);
    d.container_identifier = get_string(ds, DCM_ContainerIdentifier);
    d.has_specimen_description = ds.tagExists(DCM_SpecimenDescriptionSequence);
    d.series_description = get_string(ds, DCM_SeriesDescription);
    d.study_description = get_string(ds, DCM_StudyDescription);
    d.patient_id = get_string(ds, DCM_PatientID);
    d.patient_name = get_string(ds, DCM_PatientName);

    d.grid.tile_columns = int(get_int(ds, DCM_Columns).value_or(0));
    d.grid.tile_rows = int(get_int(ds, DCM_Rows).value_or(0));
    inst.number_of_frames = int(get_int(ds, DCM_NumberOfFrames).value_or(1));
    const auto total_columns = get_int(ds, DCM_TotalPixelMatrixColumns);
    const auto total_rows = get_int(ds, DCM_TotalPixelMatrixRows);
    if (total_columns && total_rows) {
        // Before anything is sized by them (a strip of a level is as wide as its matrix), and before the
        // int fields would truncate them; sides below 1 are the geometry check's below.
        if (auto problem = check_image_size(std::max(d.grid.tile_rows, 1), std::max(d.grid.tile_columns, 1),
                                            std::max(*total_rows, 1L), std::max(*total_columns, 1L)))
            throw Error(error_code_of(problem->fault), path + ": " + problem->message());
        d.grid.total_columns = int(*total_columns);
        d.grid.total_rows = int(*total_rows);
    } else if (inst.number_of_frames == 1) {
        d.grid.total_columns = d.grid.tile_columns;
        d.grid.total_rows = d.grid.tile_rows;
        d.notes.push_back("no Total Pixel Matrix size: the single frame is the whole image");
    }
    if (d.grid.tile_columns <= 0 || d.grid.tile_rows <= 0 || d.grid.total_columns <= 0 || d.grid.total_rows <= 0 ||
        inst.number_of_frames <= 0) {
        throw Error(ErrorCode::CorruptData,
                    path + ": geometry makes no sense (tile " + std::to_string(d.grid.tile_columns) + " x " +
                        std::to_string(d.grid.tile_rows) + ", total pixel matrix " +
                        std::to_string(d.grid.total_columns) + " x " + std::to_string(d.grid.total_rows) + ", " +
                        std::to_string(inst.number_of_frames) + " frames)");
    }
    if (auto problem = check_image_size(d.grid.tile_rows, d.grid.tile_columns, d.grid.total_rows, d.grid.total_columns))
        throw Error(error_code_of(problem->fault), path + ": " + problem->message());
    // Every frame takes at least an item header (8 bytes) of the file: a count beyond that is no file's, and
    // placing its frames would allocate without bound.
    if (std::uint64_t(inst.number_of_frames) * 8 > d.instance.file_bytes) {
        throw Error(ErrorCode::CorruptData, path + ": Number of Frames " + std::to_string(inst.number_of_frames) +
                                                " is more than a file of " + std::to_string(d.instance.file_bytes) +
                                                " bytes holds");
    }
    if (d.flavor != ImageFlavor::Volume) return d;  // listed only: no tile map needed

    for (auto [tag, value] : {std::pair{DCM_ImagedVolumeWidth, &d.imaged_volume_width},
                              std::pair{DCM_ImagedVolumeHeight, &d.imaged_volume_height}}) {
        *value = get_double(ds, tag);
        if (*value && !(**value > 0)) value->reset();
    }
    read_spacing(ds, d);
    if (DcmItem* origin = get_item(ds, DCM_TotalPixelMatrixOriginSequence)) {
        d.origin_x = get_double(*origin, DCM_XOffsetInSlideCoordinateSystem);
        d.origin_y = get_double(*origin, DCM_YOffsetInSlideCoordinateSystem);
    }
    d.focal_planes = int(std::max<long>(1, get_int(ds, DCM_TotalPixelMatrixFocalPlanes).value_or(1)));
    d.optical_paths = optical_path_ids(ds);
    // Each optical path has frames of its own: more paths than frames are no file's (and a count of
    // millions would fill the placeholder list below).
    const long declared_paths = std::min<long>(
        get_int(ds, DCM_NumberOfOpticalPaths).value_or(long(d.optical_paths.size())), inst.number_of_frames);
    // Paths counted but not described get placeholder ids "#2", "#3", ... (by position).
    while (long(d.optical_paths.size()) < declared_paths) {
        std::string id(1, '#');
        id += std::to_string(d.optical_paths.size() + 1);
        d.optical_paths.push_back(std::move(id));
    }

    const std::string organization = get_string(ds, DCM_DimensionOrganizationType);
    const bool positions = has_frame_positions(ds, inst.number_of_frames);
    if (organization == "TILED_FULL") {
        d.organization = TileOrganization::TiledFull;
    } else if (organization == "TILED_SPARSE") {
        d.organization = TileOrganization::TiledSparse;
    } else {
        std::string note = "Dimension Organization Type ";
        if (organization.empty()) note.append("absent");
        else note.append("'").append(organization).append("'");
        d.organization = positions ? TileOrganization::TiledSparse : TileOrganization::TiledFull;
        d.order_assumed = !positions;
        note.append(positions ? ": frame positions given, read as TILED_SPARSE"
                              : " and no frame positions: assumed TILED_FULL order");
        d.notes.push_back(std::move(note));
    }
    if (d.organization == TileOrganization::TiledFull) place_tiled_full(path, ds, d);
    else place_tiled_sparse(path, ds, d);
    return d;
}

}  // namespace scalestain
