#include "dicom/write/rejection_note.hpp"

#include <algorithm>
#include <filesystem>
#include <map>

#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>

#include "dicom/core/dcmtk_util.hpp"
#include "dicom/core/uid_generator.hpp"
#include "dicom/write/detail/series_spec_checks.hpp"
#include "dicom/write/detail/source_copy.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

using dcmtk::put;

constexpr std::string_view kNote = "rejection note";
// IHE IOCM's rejection reason for objects withdrawn because better ones replace them (CID 7011).
constexpr dcmtk::Code kRejectedForQualityReasons{"113001", "DCM", "Rejected for Quality Reasons"};

[[noreturn]] void invalid(const std::string& what) {
    throw Error(ErrorCode::InvalidArgument, std::string(kNote) + ": " + what);
}

void validate(const RejectionNoteSpec& spec) {
    if (spec.rejected.empty()) invalid("no rejected instances");
    for (const SourceInstanceRef& ref : spec.rejected)
        if (ref.sop_class_uid.empty() || ref.sop_instance_uid.empty() || ref.series_instance_uid.empty() ||
            ref.study_instance_uid.empty())
            invalid("a rejected instance lacks a UID");
    for (const SourceInstanceRef& ref : spec.rejected)
        if (ref.study_instance_uid != spec.rejected.front().study_instance_uid)
            invalid("rejected instances of two studies (" + ref.study_instance_uid + ", " +
                    spec.rejected.front().study_instance_uid + ")");
    if (spec.derived_from_series.empty()) invalid("the series the rejected instances derive from is required");
    if (spec.series_number < 0) invalid("Series Number must not be negative");
    if (!spec.content_datetime.empty()) check_content_datetime(kNote, spec.content_datetime);
}

// The Patient and General Study attributes of a KOS, taken from the instance it rejects (they share its
// study); the Type 2 ones it lacks stay present and empty.
void copy_patient_and_study(DcmItem& source, DcmItem& note) {
    static const DcmTagKey kCopied[] = {
        DCM_PatientName, DCM_PatientID,       DCM_IssuerOfPatientID, DCM_PatientBirthDate,
        DCM_PatientSex,  DCM_StudyDate,       DCM_StudyTime,         DCM_ReferringPhysicianName,
        DCM_StudyID,     DCM_AccessionNumber, DCM_StudyDescription,
    };
    for (const DcmTagKey& tag : kCopied) {
        const std::string value = dcmtk::get_string(source, tag);
        if (!value.empty()) put(note, tag, value);
    }
    for (const DcmTagKey& tag : {DCM_PatientName, DCM_PatientID, DCM_PatientBirthDate, DCM_PatientSex, DCM_StudyDate,
                                 DCM_StudyTime, DCM_ReferringPhysicianName, DCM_StudyID, DCM_AccessionNumber})
        dcmtk::put_if_empty(note, tag, "");
    const std::string charset = dcmtk::get_string(source, DCM_SpecificCharacterSet);
    if (!charset.empty()) put(note, DCM_SpecificCharacterSet, charset);
}

// Current Requested Procedure Evidence Sequence: the rejected instances by study, then series.
void put_evidence(DcmItem& note, const std::vector<SourceInstanceRef>& rejected) {
    std::map<std::string, std::vector<const SourceInstanceRef*>> by_series;
    for (const SourceInstanceRef& ref : rejected) by_series[ref.series_instance_uid].push_back(&ref);
    DcmItem& study = dcmtk::append_item(note, DCM_CurrentRequestedProcedureEvidenceSequence);
    put(study, DCM_StudyInstanceUID, rejected.front().study_instance_uid);
    for (const auto& [series_uid, refs] : by_series) {
        DcmItem& series = dcmtk::append_item(study, DCM_ReferencedSeriesSequence);
        put(series, DCM_SeriesInstanceUID, series_uid);
        for (const SourceInstanceRef* ref : refs) {
            DcmItem& sop = dcmtk::append_item(series, DCM_ReferencedSOPSequence);
            put(sop, DCM_ReferencedSOPClassUID, ref->sop_class_uid);
            put(sop, DCM_ReferencedSOPInstanceUID, ref->sop_instance_uid);
        }
    }
}

// The SR content of TID 2010 (Key Object Selection): a CONTAINER titled with the rejection reason that
// CONTAINS one IMAGE item per rejected instance.
void put_content(DcmItem& note, const std::vector<SourceInstanceRef>& rejected) {
    put(note, DCM_ValueType, "CONTAINER");
    dcmtk::append_code(note, DCM_ConceptNameCodeSequence, kRejectedForQualityReasons);
    put(note, DCM_ContinuityOfContent, "SEPARATE");
    DcmItem& templ = dcmtk::append_item(note, DCM_ContentTemplateSequence);
    put(templ, DCM_MappingResource, "DCMR");
    put(templ, DCM_TemplateIdentifier, "2010");
    for (const SourceInstanceRef& ref : rejected) {
        DcmItem& item = dcmtk::append_item(note, DCM_ContentSequence);
        put(item, DCM_RelationshipType, "CONTAINS");
        put(item, DCM_ValueType, "IMAGE");
        DcmItem& sop = dcmtk::append_item(item, DCM_ReferencedSOPSequence);
        put(sop, DCM_ReferencedSOPClassUID, ref.sop_class_uid);
        put(sop, DCM_ReferencedSOPInstanceUID, ref.sop_instance_uid);
    }
}

}  // namespace

RejectionNoteUids rejection_note_uids(const RejectionNoteSpec& spec) {
    std::vector<std::string> uids;
    for (const SourceInstanceRef& ref : spec.rejected) uids.push_back(ref.sop_instance_uid);
    std::sort(uids.begin(), uids.end());
    std::string joined;
    for (const std::string& uid : uids) joined += uid + ",";
    return {derive_uid({"rejection-series", spec.derived_from_series}), derive_uid({"rejection-note", joined})};
}

WrittenInstance write_rejection_note(const RejectionNoteSpec& spec) {
    validate(spec);
    std::error_code ec;
    if (!std::filesystem::is_directory(spec.output_directory, ec))
        throw Error(ErrorCode::NotFound, "output directory does not exist: " + spec.output_directory);
    const RejectionNoteUids uids = rejection_note_uids(spec);
    const std::unique_ptr<DcmFileFormat> source = load_source_header(spec.representative_path);
    const std::string datetime = spec.content_datetime.empty() ? local_datetime_now() : spec.content_datetime;

    DcmFileFormat file;
    DcmDataset& note = *file.getDataset();
    copy_patient_and_study(*source->getDataset(), note);
    put(note, DCM_SOPClassUID, kKeyObjectSelectionSopClass);
    put(note, DCM_SOPInstanceUID, uids.sop_instance_uid);
    put(note, DCM_StudyInstanceUID, spec.rejected.front().study_instance_uid);
    // Key Object Document Series
    put(note, DCM_Modality, "KO");
    put(note, DCM_SeriesInstanceUID, uids.series_instance_uid);
    put(note, DCM_SeriesNumber, std::to_string(spec.series_number));
    put(note, DCM_SeriesDescription, "Scale Stain rejected series");
    dcmtk::ensure_sequence(note, DCM_ReferencedPerformedProcedureStepSequence);
    // General Equipment
    put(note, DCM_Manufacturer, "scalestain");
    // Key Object Document
    put(note, DCM_InstanceNumber, "1");
    put(note, DCM_ContentDate, datetime.substr(0, 8));
    put(note, DCM_ContentTime, datetime.substr(8));
    put_evidence(note, spec.rejected);
    put_content(note, spec.rejected);

    const std::string path = (std::filesystem::path(spec.output_directory) / (uids.sop_instance_uid + ".dcm")).string();
    dcmtk::check(file.saveFile(path.c_str(), EXS_LittleEndianExplicit, EET_ExplicitLength, EGL_withoutGL),
                 "cannot write " + path, ErrorCode::Io);
    return {path, uids.sop_instance_uid, 0, 0, 0};
}

}  // namespace scalestain
