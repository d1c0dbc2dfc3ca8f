#include "dicom/write/detail/source_dataset.hpp"

#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>

#include "dicom/core/dcmtk_util.hpp"
#include "dicom/write/detail/source_copy.hpp"
#include "dicom/core/stain_metadata_item.hpp"
#include "dicom/core/uid_generator.hpp"
#include "dicom/write/detail/wsi_dataset_common.hpp"

namespace scalestain {
namespace {

using dcmtk::append_code;
using dcmtk::append_item;
using dcmtk::check_internal;
using dcmtk::Code;
using dcmtk::ensure_sequence;
using dcmtk::put;
using dcmtk::put_if_empty;
using dcmtk::put_u16;

const Code kMicroscopeSlide{"433466003", "SCT", "Microscope slide"};
constexpr const char* kSpecimenIdentifier = "SPECIMEN-1";

// The invented Patient and Study of a scanner-side series.
void put_invented_patient_study(DcmItem& d, const SourceSeriesSpec& spec) {
    put(d, DCM_PatientName, spec.patient_name);
    put(d, DCM_PatientID, spec.patient_id);
    check_internal(d.insertEmptyElement(DCM_PatientBirthDate), "Patient's Birth Date");
    put(d, DCM_PatientSex, "O");
    put(d, DCM_StudyDate, spec.content_datetime.substr(0, 8));
    put(d, DCM_StudyTime, spec.content_datetime.substr(8, 6));
    check_internal(d.insertEmptyElement(DCM_ReferringPhysicianName), "Referring Physician's Name");
    put(d, DCM_StudyID, "1");
    check_internal(d.insertEmptyElement(DCM_AccessionNumber), "Accession Number");
    put(d, DCM_PositionReferenceIndicator, "SLIDE_CORNER");
    put(d, DCM_AcquisitionDateTime, spec.content_datetime);
    check_internal(d.putAndInsertFloat64(DCM_AcquisitionDuration, 0), "Acquisition Duration");
}

void put_specimen(DcmItem& d, const SourceSeriesSpec& spec) {
    put_if_empty(d, DCM_ContainerIdentifier, spec.container_identifier);
    ensure_sequence(d, DCM_IssuerOfTheContainerIdentifierSequence);
    append_code(d, DCM_ContainerTypeCodeSequence, kMicroscopeSlide);
    DcmItem& specimen = append_item(d, DCM_SpecimenDescriptionSequence);
    put(specimen, DCM_SpecimenIdentifier, kSpecimenIdentifier);
    put(specimen, DCM_SpecimenUID, derive_uid({"specimen", spec.identity}));
    ensure_sequence(specimen, DCM_IssuerOfTheSpecimenIdentifierSequence);
    // The staining step helper names every channel but the residual one; the stains fill the channels.
    StainMetadata stains;
    for (std::size_t i = 0; i < stains.channel_names.size(); ++i)
        stains.channel_names[i] = i < spec.stains.size() ? spec.stains[i] : std::string(kResidualChannel);
    append_staining_step(specimen, kSpecimenIdentifier, stains);
}

// A scanner-side series: a brightfield path with the spec's (sRGB) profile. A derived series: the source's
// path, its colour management included (its pixels are the source's, blended), given the spec's profile only
// when the source has none. Returns the path's identifier.
std::string put_optical_path(DcmItem& d, const SourceSeriesSpec& spec, DcmItem* source) {
    DcmItem& path = source ? put_source_optical_path(d, *source, spec.derived_from->source_optical_path)
                           : put_single_optical_path(d, "Brightfield, full spectrum", kBrightfieldIllumination);
    if (!path.tagExists(DCM_ICCProfile)) {
        check_internal(path.putAndInsertUint8Array(DCM_ICCProfile, spec.icc_profile.data(), spec.icc_profile.size()),
                       "ICC Profile");
        put(path, DCM_ColorSpace, "SRGB");
    }
    path.findAndDeleteElement(DCM_PaletteColorLookupTableSequence);  // RGB pixels take no palette
    if (!source) check_internal(path.putAndInsertFloat64(DCM_ObjectiveLensPower, 40), "Objective Lens Power");
    return dcmtk::get_string(path, DCM_OpticalPathIdentifier);
}

void put_pixel_description(DcmItem& d, const SourceSeriesSpec& spec) {
    put_image_pixel(d, 3, source_photometric(spec.codec), spec.tile_columns, spec.tile_rows);
    put_u16(d, DCM_PlanarConfiguration, 0);
}

}  // namespace

const char* source_photometric(FrameCodec codec) noexcept {
    switch (codec) {
        case FrameCodec::JpegBaseline:
            return "YBR_FULL_422";
        case FrameCodec::Jpeg2000Lossless:
        case FrameCodec::Htj2kLossless:
            return "YBR_RCT";  // the reversible colour transform of the codestream
        default:
            return "RGB";
    }
}

std::unique_ptr<DcmDataset> source_instance_dataset(const SourceSeriesSpec& spec, const SourceSeriesUids& uids,
                                                    int level_index, int frames) {
    auto owned = std::make_unique<DcmDataset>();
    DcmDataset& d = *owned;
    const SourceSeriesLevel& level = spec.levels[std::size_t(level_index)];
    const LevelGeometry geometry = source_level_geometry(spec, level_index);
    const SourceSeriesDerivation* from = spec.derived_from ? &*spec.derived_from : nullptr;
    std::unique_ptr<DcmFileFormat> source_file;
    LossyHistory history;
    if (from) {
        source_file = load_source_header(from->representative_source_path);
        copy_source_modules(*source_file->getDataset(), d);
        history = representative_source_history(*source_file->getDataset(), from->representative_source_path);
    } else {
        put_invented_patient_study(d, spec);
    }

    put_wsi_series(d, {uids.study_instance_uid, uids.series_instance_uid, uids.frame_of_reference_uid,
                       from ? from->series_number : 1, spec.series_description, spec.content_datetime,
                       from ? "scalestain" : "scalestain synthetic slide", spec.software_version});
    WsiLevelInstance instance;
    instance.sop_instance_uid = uids.instance_uids[std::size_t(level_index)];
    instance.instance_number = level_index + 1;
    instance.image_type = level.downsample > 1 ? "DERIVED\\PRIMARY\\VOLUME\\RESAMPLED"
                          : from               ? "DERIVED\\PRIMARY\\VOLUME\\NONE"
                                               : "ORIGINAL\\PRIMARY\\VOLUME\\NONE";
    instance.frames = frames;
    instance.columns = level.columns;
    instance.rows = level.rows;
    instance.downsample = level.downsample;
    instance.geometry = geometry;
    // A derived series shows the source's section; a scanner-side one the spec's.
    const SectionDepth section = source_file
                                     ? source_section(*source_file->getDataset(), spec.section_thickness_um)
                                     : SectionDepth{spec.section_thickness_um / 1000.0, spec.section_thickness_um};
    instance.slice_thickness_mm = section.slice_thickness_mm;
    DcmItem& shared = put_wsi_level(d, instance);
    const std::string optical_path = put_optical_path(d, spec, source_file ? source_file->getDataset() : nullptr);
    put(append_item(shared, DCM_OpticalPathIdentificationSequence), DCM_OpticalPathIdentifier, optical_path);
    if (from) {
        put(d, DCM_DerivationDescription, from->derivation_descriptions[std::size_t(level_index)]);
        put_source_references(d, from->source_instances, uids.study_instance_uid);
    } else if (level.downsample > 1) {
        put(d, DCM_DerivationDescription,
            "mean of 2x2 blocks of the base level, down to 1/" + std::to_string(level.downsample));
    }
    put_pixel_description(d, spec);
    put_lossy_compression(d, std::move(history), spec.codec);

    put_wsi_pyramid(d, {uids.pyramid_uid, section.imaged_volume_depth_um});
    put(d, DCM_PyramidLabel, from ? from->pyramid_label : std::string("Synthetic slide pyramid"));
    put_tile_dimensions(d, uids.series_instance_uid, spec.sparse);
    // A source silent about its container: the value derived Scale Stain series write too.
    if (from) put_if_empty(d, DCM_ContainerIdentifier, "UNKNOWN");
    if (!d.tagExists(DCM_SpecimenDescriptionSequence)) put_specimen(d, spec);
    return owned;
}

}  // namespace scalestain
