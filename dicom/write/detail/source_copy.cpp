#include "dicom/write/detail/source_copy.hpp"

#include <filesystem>
#include <map>

#include <dcmtk/dcmdata/dcdeftag.h>

#include "dicom/core/dcmtk_util.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

using dcmtk::append_code;
using dcmtk::append_item;
using dcmtk::check_internal;
using dcmtk::Code;
using dcmtk::ensure_sequence;
using dcmtk::put;

// Attributes copied unchanged from the source when present: Patient, General Study, Patient Study,
// Specimen and the slide geometry that overlays must share with the source.
const DcmTagKey kCopied[] = {
    DCM_SpecificCharacterSet,
    // Patient
    DCM_PatientName,
    DCM_PatientID,
    DCM_IssuerOfPatientID,
    DCM_IssuerOfPatientIDQualifiersSequence,
    DCM_TypeOfPatientID,
    DCM_PatientBirthDate,
    DCM_PatientBirthTime,
    DCM_PatientSex,
    DCM_OtherPatientIDsSequence,
    DCM_OtherPatientNames,
    DCM_EthnicGroup,
    DCM_PatientComments,
    DCM_PatientSpeciesDescription,
    DCM_PatientSpeciesCodeSequence,
    DCM_PatientBreedDescription,
    DCM_PatientBreedCodeSequence,
    DCM_BreedRegistrationSequence,
    DCM_ResponsiblePerson,
    DCM_ResponsiblePersonRole,
    DCM_ResponsibleOrganization,
    DCM_PatientIdentityRemoved,
    DCM_DeidentificationMethod,
    DCM_DeidentificationMethodCodeSequence,
    DCM_QualityControlSubject,
    // General Study
    DCM_StudyDate,
    DCM_StudyTime,
    DCM_ReferringPhysicianName,
    DCM_ReferringPhysicianIdentificationSequence,
    DCM_StudyID,
    DCM_AccessionNumber,
    DCM_IssuerOfAccessionNumberSequence,
    DCM_StudyDescription,
    DCM_PhysiciansOfRecord,
    DCM_NameOfPhysiciansReadingStudy,
    DCM_ProcedureCodeSequence,
    DCM_ReasonForPerformedProcedureCodeSequence,
    DCM_ReferencedStudySequence,
    // Patient Study
    DCM_AdmittingDiagnosesDescription,
    DCM_AdmittingDiagnosesCodeSequence,
    DCM_PatientAge,
    DCM_PatientSize,
    DCM_PatientWeight,
    DCM_Occupation,
    DCM_AdditionalPatientHistory,
    DCM_PatientSexNeutered,
    // Frame of Reference
    DCM_PositionReferenceIndicator,
    // Specimen
    DCM_ContainerIdentifier,
    DCM_IssuerOfTheContainerIdentifierSequence,
    DCM_AlternateContainerIdentifierSequence,
    DCM_ContainerTypeCodeSequence,
    DCM_ContainerDescription,
    DCM_ContainerComponentSequence,
    DCM_SpecimenDescriptionSequence,
    // Acquisition: the derived pixels show what the source acquired
    DCM_AcquisitionDateTime,
    DCM_AcquisitionDuration,
    DCM_AcquisitionContextSequence,
    // Whole Slide Microscopy Image
    DCM_ImageOrientationSlide,
    DCM_FocusMethod,
    DCM_ExtendedDepthOfField,
};

// Type 2 attributes that must be present, empty when the source does not know them.
const DcmTagKey kType2[] = {
    DCM_PatientName,
    DCM_PatientID,
    DCM_PatientBirthDate,
    DCM_PatientSex,
    DCM_StudyDate,
    DCM_StudyTime,
    DCM_ReferringPhysicianName,
    DCM_StudyID,
    DCM_AccessionNumber,
    DCM_PositionReferenceIndicator,
};
const DcmTagKey kType2Sequences[] = {
    DCM_IssuerOfTheContainerIdentifierSequence,
    DCM_ContainerTypeCodeSequence,
    DCM_AcquisitionContextSequence,
};

const Code kSourceForProcessing{"121322", "DCM", "Source image for image processing operation"};

}  // namespace

std::unique_ptr<DcmFileFormat> load_source_header(const std::string& path) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec))
        throw Error(ErrorCode::NotFound, "representative source instance not found: " + path);
    auto file = std::make_unique<DcmFileFormat>();
    // Up to Pixel Data only: every module copied lies before it, and loading the pixel items (each one
    // smaller than any read limit) would read the whole level into memory, once per derived series.
    const OFCondition cond =
        file->loadFileUntilTag(path.c_str(), EXS_Unknown, EGL_noChange, 64 * 1024, ERM_autoDetect, DCM_PixelData);
    if (cond.bad())
        throw Error(ErrorCode::CorruptData, "cannot read representative source " + path + ": " + cond.text());
    return file;
}

void copy_source_modules(DcmItem& source, DcmItem& dest) {
    for (const DcmTagKey& tag : kCopied)
        if (source.tagExists(tag))
            check_internal(source.findAndInsertCopyOfElement(tag, &dest), "copying from the source");
    // Clinical Trial modules: all of group 0012, found in one pass over the top level (a search per
    // possible element would scan the dataset 65535 times).
    for (unsigned long i = 0; i < source.card(); ++i) {
        DcmElement* element = source.getElement(i);
        if (element && element->getGTag() == 0x0012)
            check_internal(dest.insert(static_cast<DcmElement*>(element->clone()), true),
                           "copying a clinical trial attribute");
    }
    for (const DcmTagKey& tag : kType2)
        if (!dest.tagExists(tag)) check_internal(dest.insertEmptyElement(tag), "adding a Type 2 attribute");
    for (const DcmTagKey& tag : kType2Sequences) ensure_sequence(dest, tag);
}

void put_source_references(DcmItem& dataset, const std::vector<SourceInstanceRef>& refs,
                           const std::string& study_instance_uid) {
    for (const SourceInstanceRef& ref : refs) {
        DcmItem& item = append_item(dataset, DCM_SourceImageSequence);
        put(item, DCM_ReferencedSOPClassUID, ref.sop_class_uid);
        put(item, DCM_ReferencedSOPInstanceUID, ref.sop_instance_uid);
        append_code(item, DCM_PurposeOfReferenceCodeSequence, kSourceForProcessing);
    }
    std::map<std::string, std::map<std::string, std::vector<const SourceInstanceRef*>>> by_study;
    for (const SourceInstanceRef& ref : refs) by_study[ref.study_instance_uid][ref.series_instance_uid].push_back(&ref);
    auto put_series = [](DcmItem& parent, const std::map<std::string, std::vector<const SourceInstanceRef*>>& all) {
        for (const auto& [series_uid, list] : all) {
            DcmItem& series = append_item(parent, DCM_ReferencedSeriesSequence);
            put(series, DCM_SeriesInstanceUID, series_uid);
            for (const SourceInstanceRef* ref : list) {
                DcmItem& instance = append_item(series, DCM_ReferencedInstanceSequence);
                put(instance, DCM_ReferencedSOPClassUID, ref->sop_class_uid);
                put(instance, DCM_ReferencedSOPInstanceUID, ref->sop_instance_uid);
            }
        }
    };
    for (const auto& [study_uid, series] : by_study) {
        if (study_uid == study_instance_uid) {
            put_series(dataset, series);
        } else {
            DcmItem& study = append_item(dataset, DCM_StudiesContainingOtherReferencedInstancesSequence);
            put(study, DCM_StudyInstanceUID, study_uid);
            put_series(study, series);
        }
    }
}

}  // namespace scalestain
