#include "dicom/write/detail/derived_dataset.hpp"

#include <optional>

#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcuid.h>

#include "dicom/core/dcmtk_util.hpp"
#include "dicom/write/detail/parametric_map_attributes.hpp"
#include "dicom/write/detail/source_copy.hpp"
#include "dicom/core/stain_metadata_item.hpp"
#include "dicom/core/uid_generator.hpp"
#include "dicom/write/detail/wsi_dataset_common.hpp"
#include "dicom/write/srgb_profile.hpp"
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

// The source's optical path (how the deconvolved light was acquired: identification, illumination, lenses),
// described as the map it now carries, with (when asked) a palette from black to the stain's colour. The
// palette's colours are sRGB display colours, so the path's ICC profile (required with a palette) is sRGB's,
// not the source's.
void put_optical_path(DcmItem& dataset, DcmItem& source, const DerivedSeriesSpec& spec) {
    DcmItem& path = put_source_optical_path(dataset, source, spec.source_optical_path);
    put(path, DCM_OpticalPathDescription,
        "Scale Stain map of " + target_name(spec.stain) + " from a brightfield image");
    if (!spec.palette) {
        // A monochrome path without a palette takes no ICC profile (PS3.3 C.8.12.5: only colour images and
        // palettes have one); the source's was for its RGB pixels.
        path.findAndDeleteElement(DCM_ICCProfile);
        path.findAndDeleteElement(DCM_ColorSpace);
        return;
    }
    put_palette(path, spec.display_colour);
    const std::vector<std::uint8_t> profile = srgb_icc_profile();
    check_internal(path.putAndInsertUint8Array(DCM_ICCProfile, profile.data(), profile.size()), "ICC Profile");
    put(path, DCM_ColorSpace, "SRGB");
}

}  // namespace

DerivedDatasetBuilder::DerivedDatasetBuilder(const DerivedSeriesSpec& spec, const DerivedSeriesUids& uids)
    : spec_(spec), uids_(uids) {
    std::unique_ptr<DcmFileFormat> file = load_source_header(spec.representative_source_path);
    DcmDataset& source = *file->getDataset();
    DcmDataset& d = common_;
    copy_source_modules(source, d);

    const bool map = parametric_map();
    const std::string title = "Scale Stain " + target_name(spec.stain) + (map ? " parametric map" : "") +
                              ", sensitivity " + spec.stain.sensitivity_label;
    WsiSeriesIdentity identity{spec.study_instance_uid,
                               uids.series_instance_uid,
                               spec.frame_of_reference_uid,
                               spec.series_number,
                               title,
                               spec.content_datetime,
                               "scalestain",
                               spec.stain.software_version};
    if (map) {
        identity.sop_class_uid = UID_ParametricMapStorage;
        put_series_identity(d, identity);
    } else {
        put_wsi_series(d, identity);
    }
    put_source_references(d, spec.source_instances, spec.study_instance_uid);
    // A map computed from lossy pixels is lossy too, and so is a lossy codec.
    put_lossy_compression(d, representative_source_history(source, spec.representative_source_path), spec.codec);

    if (map) {
        put_parametric_map_image(d, spec, title);
    } else {
        // Image Pixel: 8-bit grayscale importance map.
        put_image_pixel(d, 1, "MONOCHROME2", spec.tile_columns, spec.tile_rows);
        put(d, DCM_RescaleIntercept, "0");
        put(d, DCM_RescaleSlope, "1");
        put(d, DCM_PresentationLUTShape, "IDENTITY");
    }

    // The map is as deep as the section it was computed from: the source's Slice Thickness and Imaged Volume
    // Depth, else the spec's assumed section thickness (both attributes are Type 1 here and must be > 0).
    const SectionDepth section = source_section(source, spec.assumed_section_thickness_um);
    put_wsi_pyramid(d, {uids.pyramid_uid, section.imaged_volume_depth_um});
    put(d, DCM_PyramidDescription, title);
    // A Parametric Map lists every frame's position (dicom-microscopy-viewer reads no TILED_FULL one).
    put_tile_dimensions(d, uids.series_instance_uid, map);

    // A Parametric Map has no optical path (its pixels are a quantity, not light), nor the acquisition's
    // focus and duration, which its IOD does not hold.
    if (map) {
        for (const DcmTagKey& tag : {DCM_AcquisitionDuration, DCM_FocusMethod, DCM_ExtendedDepthOfField})
            d.findAndDeleteElement(tag);
    } else {
        put_optical_path(d, source, spec);
    }
    complete_specimen(d, spec);
    put_stain_metadata(d, spec.stain);
    slice_thickness_mm_ = section.slice_thickness_mm;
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
    instance.geometry = derived_level_geometry(spec_, p.level);
    instance.slice_thickness_mm = slice_thickness_mm_;
    if (parametric_map()) {
        instance.frame_type_sequence = DCM_ParametricMapFrameTypeSequence;
        put_parametric_map_shared_groups(put_wsi_level(*d, instance), spec_);
    } else {
        put_wsi_level(*d, instance);
    }

    std::string description = "Scale Stain importance map of " + target_name(spec_.stain) + " (stain preset " +
                              spec_.stain.preset + "): colour deconvolution at source level " +
                              std::to_string(spec_.stain.start_level) + ", optical density " +
                              ds(spec_.stain.od_background) + " to " + ds(spec_.stain.od_full) + " mapped to 0 to 255";
    if (spec_.stain.gate_kind == GateKind::Median)
        description += ", kept where the " + std::to_string(spec_.stain.gate_size) + "x" +
                       std::to_string(spec_.stain.gate_size) + " median reaches " + ds(spec_.stain.od_background) +
                       " or the pixel " + ds(spec_.stain.od_strong);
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

void DerivedDatasetBuilder::append_per_frame_groups(const InstancePlacement& p, const std::string& path) const {
    if (!parametric_map()) return;
    append_parametric_map_frames(path, spec_, spec_.levels[std::size_t(p.level)],
                                 derived_level_geometry(spec_, p.level), p.first_frame, p.frames);
}

}  // namespace scalestain
