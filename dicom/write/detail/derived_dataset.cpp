#include "dicom/write/detail/derived_dataset.hpp"

#include <optional>

#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>

#include "dicom/core/dcmtk_util.hpp"
#include "dicom/write/detail/source_copy.hpp"
#include "dicom/core/stain_metadata_item.hpp"
#include "dicom/core/uid_generator.hpp"
#include "dicom/write/detail/wsi_dataset_common.hpp"
#include "pipeline/stain_presets.hpp"

namespace scalestain {
namespace {

using dcmtk::append_item;
using dcmtk::check_internal;
using dcmtk::ds;
using dcmtk::ensure_sequence;
using dcmtk::get_item;
using dcmtk::get_string;
using dcmtk::put;
using dcmtk::put_if_empty;
using dcmtk::put_u16;
using dcmtk::put_u32;

// Source Pixel Measures Slice Thickness (mm), if any.
std::optional<double> source_slice_thickness(DcmItem& source) {
    DcmItem* shared = get_item(source, DCM_SharedFunctionalGroupsSequence);
    DcmItem* measures = shared ? get_item(*shared, DCM_PixelMeasuresSequence) : nullptr;
    const std::optional<double> value = measures ? dcmtk::get_double(*measures, DCM_SliceThickness) : std::nullopt;
    if (value && *value > 0) return value;
    return std::nullopt;
}

std::string target_name(const StainMetadata& stain) {
    return stain_display_name(stain.channel_names[std::size_t(stain.target_channel)]);
}

// Container Identifier and Specimen Description: copied, completed where the source is silent.
void complete_specimen(DcmItem& dataset, const DerivedSeriesSpec& spec) {
    put_if_empty(dataset, DCM_ContainerIdentifier, "UNKNOWN");
    const std::string container = get_string(dataset, DCM_ContainerIdentifier);
    if (!dataset.tagExists(DCM_SpecimenDescriptionSequence)) append_item(dataset, DCM_SpecimenDescriptionSequence);
    DcmSequenceOfItems* specimens = nullptr;
    check_internal(dataset.findAndGetSequence(DCM_SpecimenDescriptionSequence, specimens),
                   "Specimen Description Sequence");
    if (specimens->card() == 0) append_item(dataset, DCM_SpecimenDescriptionSequence);
    for (unsigned long i = 0; i < specimens->card(); ++i) {
        DcmItem& specimen = *specimens->getItem(i);
        put_if_empty(specimen, DCM_SpecimenIdentifier, container);
        const std::string identifier = get_string(specimen, DCM_SpecimenIdentifier);
        // A Specimen UID the source did not give is derived, so every derived series names the same one.
        put_if_empty(specimen, DCM_SpecimenUID,
                     derive_uid({"specimen", spec.study_instance_uid, container, identifier}));
        ensure_sequence(specimen, DCM_IssuerOfTheSpecimenIdentifierSequence);
        ensure_sequence(specimen, DCM_SpecimenPreparationSequence);
        append_staining_step(specimen, identifier, spec.stain);
    }
}

void put_optical_path(DcmItem& dataset, DcmItem& source, const StainMetadata& stain) {
    // The illumination is the source's (how the deconvolved light was acquired); no ICC profile: MONOCHROME2.
    DcmItem* source_path = get_item(source, DCM_OpticalPathSequence);
    DcmItem* illumination = source_path ? get_item(*source_path, DCM_IlluminationTypeCodeSequence) : nullptr;
    const std::string value = illumination ? get_string(*illumination, DCM_CodeValue) : std::string();
    const std::string scheme = illumination ? get_string(*illumination, DCM_CodingSchemeDesignator) : std::string();
    const std::string meaning = illumination ? get_string(*illumination, DCM_CodeMeaning) : std::string();
    put_single_optical_path(dataset, "Scale Stain map of " + target_name(stain) + " from a brightfield image",
                            value.empty() ? kBrightfieldIllumination : dcmtk::Code{value, scheme, meaning});
}

}  // namespace

DerivedDatasetBuilder::DerivedDatasetBuilder(const DerivedSeriesSpec& spec, const DerivedSeriesUids& uids)
    : spec_(spec), uids_(uids) {
    std::unique_ptr<DcmFileFormat> file = load_source_header(spec.representative_source_path);
    DcmDataset& source = *file->getDataset();
    DcmDataset& d = common_;
    copy_source_modules(source, d);

    const std::string title =
        "Scale Stain " + target_name(spec.stain) + ", sensitivity " + spec.stain.sensitivity_label;
    put_wsi_series(d, {spec.study_instance_uid, uids.series_instance_uid, spec.frame_of_reference_uid,
                       spec.series_number, title, spec.content_datetime, "scalestain", spec.stain.software_version});
    put_source_references(d, spec.source_instances, spec.study_instance_uid);
    // A map computed from lossy pixels is lossy too, and so is a lossy codec.
    put_lossy_compression(d, representative_source_history(source, spec.representative_source_path), spec.codec);

    // Image Pixel: 8-bit grayscale importance map.
    put_image_pixel_8bit(d, 1, "MONOCHROME2", spec.tile_columns, spec.tile_rows);
    put(d, DCM_RescaleIntercept, "0");
    put(d, DCM_RescaleSlope, "1");
    put(d, DCM_PresentationLUTShape, "IDENTITY");

    // The map is as deep as the section it was computed from: the source's Slice Thickness or Imaged Volume
    // Depth, else the spec's assumed section thickness (both attributes are Type 1 here and must be > 0).
    Float32 depth_um = 0;
    const bool source_depth = source.findAndGetFloat32(DCM_ImagedVolumeDepth, depth_um).good() && depth_um > 0;
    std::optional<double> thickness_mm = source_slice_thickness(source);
    if (!thickness_mm && source_depth) thickness_mm = depth_um / 1000.0;
    if (!thickness_mm) thickness_mm = spec.assumed_section_thickness_um / 1000.0;
    put_wsi_pyramid(d, {uids.pyramid_uid, spec.origin_x_mm, spec.origin_y_mm,
                        source_depth ? double(depth_um) : *thickness_mm * 1000.0});
    put(d, DCM_PyramidDescription, title);
    put_tile_dimensions(d, uids.series_instance_uid, false);

    put_optical_path(d, source, spec.stain);
    complete_specimen(d, spec);
    put_stain_metadata(d, spec.stain);
    slice_thickness_mm_ = *thickness_mm;
}

std::unique_ptr<DcmDataset> DerivedDatasetBuilder::instance(const InstancePlacement& p) const {
    auto d = std::make_unique<DcmDataset>(common_);
    const DerivedLevel& level = spec_.levels[std::size_t(p.level)];
    WsiLevelInstance instance;
    instance.sop_instance_uid = uids_.instance_uids[std::size_t(p.level)][std::size_t(p.part)];
    instance.instance_number = p.instance_number;
    instance.image_type =
        level.downsample == 1 ? "DERIVED\\PRIMARY\\VOLUME\\NONE" : "DERIVED\\PRIMARY\\VOLUME\\RESAMPLED";
    instance.frames = p.frames;
    instance.columns = level.columns;
    instance.rows = level.rows;
    instance.downsample = level.downsample;
    instance.spacing_row_mm = spec_.pixel_spacing_row_mm * level.downsample;
    instance.spacing_column_mm = spec_.pixel_spacing_column_mm * level.downsample;
    instance.slice_thickness_mm = slice_thickness_mm_;
    put_wsi_level(*d, instance);

    std::string description = "Scale Stain importance map of " + target_name(spec_.stain) + " (stain preset " +
                              spec_.stain.preset + "): colour deconvolution at source level " +
                              std::to_string(spec_.stain.start_level) + ", optical density " +
                              ds(spec_.stain.od_background) + " to " + ds(spec_.stain.od_full) + " mapped to 0 to 255";
    if (level.downsample > 1)
        description += ", then maximum of 2x2 blocks down to 1/" + std::to_string(level.downsample);
    put(*d, DCM_DerivationDescription, description);

    if (p.parts > 1) {
        put(*d, DCM_ConcatenationUID,
            derive_uid({"concatenation", uids_.series_instance_uid, std::to_string(p.level)}));
        put(*d, DCM_SOPInstanceUIDOfConcatenationSource,
            derive_uid({"concatenation-source", uids_.series_instance_uid, std::to_string(p.level)}));
        put_u16(*d, DCM_InConcatenationNumber, Uint16(p.part + 1));
        put_u16(*d, DCM_InConcatenationTotalNumber, Uint16(p.parts));
        put_u32(*d, DCM_ConcatenationFrameOffsetNumber, Uint32(p.first_frame));
    }
    return d;
}

}  // namespace scalestain
