#include "dicom/write/detail/parametric_map_attributes.hpp"

#include <vector>

#include <dcmtk/dcmdata/dcdeftag.h>

#include "dicom/core/dcmtk_util.hpp"
#include "dicom/core/stain_metadata_item.hpp"
#include "dicom/write/detail/output_file.hpp"
#include "dicom/write/detail/plane_position_items.hpp"
#include "dicom/write/detail/wsi_dataset_common.hpp"
#include "pipeline/stain_presets.hpp"

namespace scalestain {
namespace {

using dcmtk::append_code;
using dcmtk::append_item;
using dcmtk::check_internal;
using dcmtk::Code;
using dcmtk::put;

const Code kQuantity{"246205007", "SCT", "Quantity"};
// Optical density is a logarithm of a ratio: unity, annotated (UCUM allows any {annotation} as 1).
const Code kOpticalDensityUnit{"{OD}", "UCUM", "optical density"};

// Content Label is a CS of at most 16 characters: upper case, digits, space and underscore.
std::string content_label(const std::string& stain) {
    std::string label = "SCALESTAIN_";
    for (const char c : stain) {
        if (label.size() == 16) break;
        if (c >= 'a' && c <= 'z') label += char(c - 'a' + 'A');
        else if ((c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9')) label += c;
        else label += '_';
    }
    return label;
}

}  // namespace

void put_parametric_map_image(DcmItem& d, const DerivedSeriesSpec& spec, const std::string& title) {
    put_image_pixel(d, 1, "MONOCHROME2", spec.tile_columns, spec.tile_rows, 16);
    put(d, DCM_ContentQualification, "PRODUCT");
    put(d, DCM_RecognizableVisualFeatures, "NO");
    put(d, DCM_BurnedInAnnotation, "NO");
    put(d, DCM_PresentationLUTShape, "IDENTITY");
    const std::string stain = stain_display_name(spec.stain.channel_names[std::size_t(spec.stain.target_channel)]);
    put(d, DCM_ContentLabel, content_label(stain));
    put(d, DCM_ContentDescription, title);
    check_internal(d.insertEmptyElement(DCM_ContentCreatorName), "Content Creator's Name");
}

void put_parametric_map_shared_groups(DcmItem& shared, const DerivedSeriesSpec& spec) {
    const StainMetadata& s = spec.stain;
    const std::string stain = stain_display_name(s.channel_names[std::size_t(s.target_channel)]);
    // The importance map is clamp(round(255 (OD - od_background) / (od_full - od_background))): stored value
    // v stands for the OD od_background + v (od_full - od_background) / 255 (0 also for anything below).
    DcmItem& mapping = append_item(shared, DCM_RealWorldValueMappingSequence);
    put(mapping, DCM_LUTExplanation, stain + " optical density");
    put(mapping, DCM_LUTLabel, (stain + " OD").substr(0, 16));
    check_internal(mapping.putAndInsertUint16(DCM_RealWorldValueFirstValueMapped, 0), "First Value Mapped");
    check_internal(mapping.putAndInsertUint16(DCM_RealWorldValueLastValueMapped, 255), "Last Value Mapped");
    check_internal(mapping.putAndInsertFloat64(DCM_RealWorldValueIntercept, s.od_background), "RWV Intercept");
    check_internal(mapping.putAndInsertFloat64(DCM_RealWorldValueSlope, (s.od_full - s.od_background) / 255.0),
                   "RWV Slope");
    append_code(mapping, DCM_MeasurementUnitsCodeSequence, kOpticalDensityUnit);
    append_stain_item(mapping, DCM_QuantityDefinitionSequence, kQuantity, stain);

    // The whole stored range: 0 (no stain) to 255 (od_full and above).
    DcmItem& voi = append_item(shared, DCM_FrameVOILUTSequence);
    put(voi, DCM_WindowCenter, "128");
    put(voi, DCM_WindowWidth, "256");
    put(voi, DCM_WindowCenterWidthExplanation, "no stain to od_full");

    DcmItem& identity = append_item(shared, DCM_PixelValueTransformationSequence);
    put(identity, DCM_RescaleIntercept, "0");
    put(identity, DCM_RescaleSlope, "1");
    put(identity, DCM_RescaleType, "US");
}

void append_parametric_map_frames(const std::string& path, const DerivedSeriesSpec& spec, const DerivedLevel& level,
                                  const LevelGeometry& geometry, int first_frame, int frames) {
    const int across = (level.columns + spec.tile_columns - 1) / spec.tile_columns;
    File file = open_file(path, "ab");
    std::vector<std::uint8_t> bytes;
    append_per_frame_sequence_start(bytes);
    for (int frame = first_frame; frame < first_frame + frames; ++frame) {
        const int tile_row = frame / across, tile_column = frame % across;
        const int row0 = tile_row * spec.tile_rows, column0 = tile_column * spec.tile_columns;
        // Image Orientation (Slide) 0\-1\0\-1\0\0: rows run towards -X, columns towards -Y.
        append_indexed_plane_position_item(bytes, geometry.origin_x_mm - row0 * geometry.spacing_row_mm,
                                           geometry.origin_y_mm - column0 * geometry.spacing_column_mm, column0 + 1,
                                           row0 + 1, tile_row + 1, tile_column + 1);
        if (bytes.size() > (1u << 16)) {
            write_bytes(file.get(), bytes.data(), bytes.size(), path);
            bytes.clear();
        }
    }
    append_per_frame_sequence_end(bytes);
    write_bytes(file.get(), bytes.data(), bytes.size(), path);
    close_file(file, path);
}

}  // namespace scalestain
