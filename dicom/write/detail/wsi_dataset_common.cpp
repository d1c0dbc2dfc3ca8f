#include "dicom/write/detail/wsi_dataset_common.hpp"

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <utility>

#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcsequen.h>
#include <dcmtk/dcmdata/dcuid.h>
#include <dcmtk/dcmdata/dcxfer.h>

#include "dicom/core/uid_generator.hpp"

namespace scalestain {
namespace {

using dcmtk::append_code;
using dcmtk::append_item;
using dcmtk::check_internal;
using dcmtk::Code;
using dcmtk::ds;
using dcmtk::ensure_sequence;
using dcmtk::put;
using dcmtk::put_if_empty;
using dcmtk::put_u16;
using dcmtk::put_u32;

const Code kFullSpectrum{"414298005", "SCT", "Full Spectrum"};
const Code kSpatialResampling{"113085", "DCM", "Spatial resampling"};
// Rows run towards -X and columns towards -Y of the slide coordinate system (label on the left).
constexpr const char* kImageOrientation = "0\\-1\\0\\-1\\0\\0";

std::string joined(const std::vector<std::string>& values) {
    std::string text;
    for (const std::string& v : values) text += (text.empty() ? "" : "\\") + v;
    return text;
}

}  // namespace

void put_series_identity(DcmItem& d, const WsiSeriesIdentity& series) {
    const std::string_view date = series.content_datetime.substr(0, 8);
    const std::string_view time = series.content_datetime.substr(8, 6);
    put(d, DCM_SOPClassUID, series.sop_class_uid);
    put(d, DCM_StudyInstanceUID, series.study_instance_uid);
    put(d, DCM_Modality, "SM");
    put(d, DCM_SeriesInstanceUID, series.series_instance_uid);
    put(d, DCM_SeriesNumber, std::to_string(series.series_number));
    put(d, DCM_SeriesDate, date);
    put(d, DCM_SeriesTime, time);
    put(d, DCM_SeriesDescription, series.series_description);
    put(d, DCM_FrameOfReferenceUID, series.frame_of_reference_uid);
    // The equipment that made these pixels is this software.
    put(d, DCM_Manufacturer, "scalestain");
    put(d, DCM_ManufacturerModelName, series.model_name);
    put(d, DCM_DeviceSerialNumber, "1");
    put(d, DCM_SoftwareVersions, series.software_version);
    put(d, DCM_ContentDate, date);
    put(d, DCM_ContentTime, time);
}

void put_wsi_series(DcmItem& d, const WsiSeriesIdentity& series) {
    put_series_identity(d, series);
    put_if_empty(d, DCM_AcquisitionDateTime, series.content_datetime);
    if (!d.tagExists(DCM_AcquisitionDuration))
        check_internal(d.putAndInsertFloat64(DCM_AcquisitionDuration, 0), "Acquisition Duration");
    ensure_sequence(d, DCM_AcquisitionContextSequence);
    put(d, DCM_BurnedInAnnotation, "NO");
    put(d, DCM_SpecimenLabelInImage, "NO");
    put(d, DCM_VolumetricProperties, "VOLUME");
}

void put_wsi_pyramid(DcmItem& d, const WsiPyramidPlacement& pyramid) {
    put_if_empty(d, DCM_ImageOrientationSlide, kImageOrientation);
    put_if_empty(d, DCM_FocusMethod, "AUTO");
    put_if_empty(d, DCM_ExtendedDepthOfField, "NO");
    check_internal(d.putAndInsertFloat32(DCM_ImagedVolumeDepth, Float32(pyramid.imaged_volume_depth_um)),
                   "Imaged Volume Depth");
    put_u32(d, DCM_TotalPixelMatrixFocalPlanes, 1);
    put(d, DCM_PyramidUID, pyramid.pyramid_uid);
}

SectionDepth source_section(DcmItem& source, double assumed_um) {
    std::optional<double> thickness_mm;
    if (DcmItem* shared = dcmtk::get_item(source, DCM_SharedFunctionalGroupsSequence))
        if (DcmItem* measures = dcmtk::get_item(*shared, DCM_PixelMeasuresSequence))
            thickness_mm = dcmtk::get_double(*measures, DCM_SliceThickness);
    if (thickness_mm && !(*thickness_mm > 0 && std::isfinite(*thickness_mm))) thickness_mm.reset();
    std::optional<double> depth_um = dcmtk::get_double(source, DCM_ImagedVolumeDepth);
    if (depth_um && !(*depth_um > 0 && std::isfinite(*depth_um))) depth_um.reset();
    if (!thickness_mm) thickness_mm = depth_um ? *depth_um / 1000.0 : assumed_um / 1000.0;
    if (!depth_um) depth_um = *thickness_mm * 1000.0;
    return {*thickness_mm, *depth_um};
}

DcmItem& put_wsi_level(DcmItem& d, const WsiLevelInstance& level) {
    put(d, DCM_SOPInstanceUID, level.sop_instance_uid);
    put(d, DCM_InstanceNumber, std::to_string(level.instance_number));
    put(d, DCM_ImageType, level.image_type);
    put(d, DCM_NumberOfFrames, std::to_string(level.frames));
    put_u32(d, DCM_TotalPixelMatrixColumns, Uint32(level.columns));
    put_u32(d, DCM_TotalPixelMatrixRows, Uint32(level.rows));
    check_internal(d.putAndInsertFloat32(DCM_ImagedVolumeWidth, Float32(level.geometry.imaged_volume_width_mm)),
                   "Imaged Volume Width");
    check_internal(d.putAndInsertFloat32(DCM_ImagedVolumeHeight, Float32(level.geometry.imaged_volume_height_mm)),
                   "Imaged Volume Height");
    DcmItem& origin = append_item(d, DCM_TotalPixelMatrixOriginSequence);
    put(origin, DCM_XOffsetInSlideCoordinateSystem, ds(level.geometry.origin_x_mm));
    put(origin, DCM_YOffsetInSlideCoordinateSystem, ds(level.geometry.origin_y_mm));
    if (level.downsample > 1) append_code(d, DCM_DerivationCodeSequence, kSpatialResampling);

    DcmItem& shared = append_item(d, DCM_SharedFunctionalGroupsSequence);
    DcmItem& measures = append_item(shared, DCM_PixelMeasuresSequence);
    put(measures, DCM_PixelSpacing, ds(level.geometry.spacing_row_mm) + "\\" + ds(level.geometry.spacing_column_mm));
    put(measures, DCM_SliceThickness, ds(level.slice_thickness_mm));
    put(append_item(shared, level.frame_type_sequence), DCM_FrameType, level.image_type);
    return shared;
}

void put_tile_dimensions(DcmItem& d, const std::string& series_instance_uid, bool sparse) {
    const std::string organization = derive_uid({"dimension-organization", series_instance_uid});
    put(append_item(d, DCM_DimensionOrganizationSequence), DCM_DimensionOrganizationUID, organization);
    put(d, DCM_DimensionOrganizationType, sparse ? "TILED_SPARSE" : "TILED_FULL");
    const std::pair<DcmTagKey, const char*> dimensions[] = {
        {DCM_RowPositionInTotalImagePixelMatrix, "Row position"},
        {DCM_ColumnPositionInTotalImagePixelMatrix, "Column position"},
    };
    for (const auto& [pointer, label] : dimensions) {
        DcmItem& index = append_item(d, DCM_DimensionIndexSequence);
        put(index, DCM_DimensionOrganizationUID, organization);
        check_internal(index.putAndInsertTagKey(DCM_DimensionIndexPointer, pointer), "Dimension Index Pointer");
        check_internal(index.putAndInsertTagKey(DCM_FunctionalGroupPointer, DCM_PlanePositionSlideSequence),
                       "Functional Group Pointer");
        put(index, DCM_DimensionDescriptionLabel, label);
    }
}

DcmItem& put_single_optical_path(DcmItem& d, std::string_view description, const Code& illumination) {
    DcmItem& path = append_item(d, DCM_OpticalPathSequence);
    put(path, DCM_OpticalPathIdentifier, "1");
    put(path, DCM_OpticalPathDescription, description);
    append_code(path, DCM_IlluminationTypeCodeSequence, illumination);
    append_code(path, DCM_IlluminationColorCodeSequence, kFullSpectrum);
    put_u32(d, DCM_NumberOfOpticalPaths, 1);
    return path;
}

DcmItem& put_source_optical_path(DcmItem& d, DcmItem& source, const std::string& identifier) {
    DcmItem* chosen = nullptr;
    const unsigned long paths = dcmtk::count_items(source, DCM_OpticalPathSequence);
    for (unsigned long i = 0; i < paths && !chosen; ++i) {
        DcmItem* path = dcmtk::get_item(source, DCM_OpticalPathSequence, i);
        if (path && dcmtk::get_string(*path, DCM_OpticalPathIdentifier) == identifier) chosen = path;
    }
    if (!chosen) chosen = dcmtk::get_item(source, DCM_OpticalPathSequence);
    if (!chosen) return put_single_optical_path(d, "Brightfield, full spectrum", kBrightfieldIllumination);
    d.findAndDeleteElement(DCM_OpticalPathSequence);
    DcmSequenceOfItems* sequence = new DcmSequenceOfItems(DCM_OpticalPathSequence);
    check_internal(d.insert(sequence, true), "Optical Path Sequence");
    DcmItem* copy = static_cast<DcmItem*>(chosen->clone());
    check_internal(sequence->insert(copy), "Optical Path Sequence item");
    put_if_empty(*copy, DCM_OpticalPathIdentifier, "1");
    if (!copy->tagExists(DCM_IlluminationTypeCodeSequence))
        append_code(*copy, DCM_IlluminationTypeCodeSequence, kBrightfieldIllumination);
    if (!copy->tagExists(DCM_IlluminationColorCodeSequence) && !copy->tagExists(DCM_IlluminationWaveLength))
        append_code(*copy, DCM_IlluminationColorCodeSequence, kFullSpectrum);
    put_u32(d, DCM_NumberOfOpticalPaths, 1);
    return *copy;
}

void put_palette(DcmItem& path, Rgb8 colour) {
    path.findAndDeleteElement(DCM_PaletteColorLookupTableSequence);
    DcmItem& palette = append_item(path, DCM_PaletteColorLookupTableSequence);
    // 256 entries, the first mapping pixel value 0, 16 bits each (8-bit entries would be packed two to a
    // word, which readers get wrong).
    const Uint16 descriptor[3] = {256, 0, 16};
    const std::pair<DcmTagKey, DcmTagKey> tables[] = {
        {DCM_RedPaletteColorLookupTableDescriptor, DCM_RedPaletteColorLookupTableData},
        {DCM_GreenPaletteColorLookupTableDescriptor, DCM_GreenPaletteColorLookupTableData},
        {DCM_BluePaletteColorLookupTableDescriptor, DCM_BluePaletteColorLookupTableData},
    };
    const std::uint8_t ends[3] = {colour.r, colour.g, colour.b};
    for (int c = 0; c < 3; ++c) {
        Uint16 data[256];
        // Linear from 0 to the colour, in 16 bits (x 257 maps 255 to 65535), rounded half up.
        for (int v = 0; v < 256; ++v)
            data[v] = Uint16((std::uint32_t(ends[c]) * 257u * std::uint32_t(v) + 127u) / 255u);
        check_internal(palette.putAndInsertUint16Array(tables[c].first, descriptor, 3), "palette descriptor");
        check_internal(palette.putAndInsertUint16Array(tables[c].second, data, 256), "palette data");
    }
}

void put_image_pixel(DcmItem& d, int samples_per_pixel, std::string_view photometric, int columns, int rows, int bits) {
    put_u16(d, DCM_SamplesPerPixel, Uint16(samples_per_pixel));
    put(d, DCM_PhotometricInterpretation, photometric);
    put_u16(d, DCM_Rows, Uint16(rows));
    put_u16(d, DCM_Columns, Uint16(columns));
    put_u16(d, DCM_BitsAllocated, Uint16(bits));
    put_u16(d, DCM_BitsStored, Uint16(bits));
    put_u16(d, DCM_HighBit, Uint16(bits - 1));
    put_u16(d, DCM_PixelRepresentation, 0);
}

LossyHistory representative_source_history(DcmDataset& source, const std::string& path) {
    std::error_code ec;
    const std::uintmax_t bytes = std::filesystem::file_size(path, ec);
    return source_lossy_history(source, DcmXfer(source.getOriginalXfer()).getXferID(), ec ? 0 : std::uint64_t(bytes));
}

void put_lossy_compression(DcmItem& d, LossyHistory history, FrameCodec codec) {
    // Lossy once, lossy forever: the source's steps come first, each method in the same value position as
    // its ratio; this instance's ratio is known once its frames are written.
    if (is_lossy(codec)) {
        history.lossy = true;
        history.methods.emplace_back(lossy_method(codec));
        history.ratios.emplace_back(kRatioPlaceholder);
    }
    put(d, DCM_LossyImageCompression, history.lossy ? "01" : "00");
    if (!history.methods.empty()) put(d, DCM_LossyImageCompressionMethod, joined(history.methods));
    if (!history.ratios.empty()) put(d, DCM_LossyImageCompressionRatio, joined(history.ratios));
}

}  // namespace scalestain
