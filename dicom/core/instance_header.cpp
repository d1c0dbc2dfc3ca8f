#include "dicom/core/instance_header.hpp"

#include <filesystem>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdeftag.h>

#include "dicom/core/dcmtk_util.hpp"
#include "dicom/core/file_header.hpp"

namespace scalestain {
namespace {

using dcmtk::get_int;
using dcmtk::get_item;
using dcmtk::get_string;

// PS3.16 codes of a Specimen Preparation Step content item naming the substance used.
constexpr std::string_view kUsingSubstance = "424361007";  // SCT "Using substance"

CodedConcept read_code(DcmItem& code) {
    return {get_string(code, DCM_CodeValue), get_string(code, DCM_CodingSchemeDesignator),
            get_string(code, DCM_CodeMeaning)};
}

void read_stains(DcmItem& ds, InstanceHeader& h) {
    for (unsigned long s = 0; s < dcmtk::count_items(ds, DCM_SpecimenDescriptionSequence); ++s) {
        DcmItem* specimen = get_item(ds, DCM_SpecimenDescriptionSequence, s);
        for (unsigned long p = 0; specimen && p < dcmtk::count_items(*specimen, DCM_SpecimenPreparationSequence); ++p) {
            DcmItem* step = get_item(*specimen, DCM_SpecimenPreparationSequence, p);
            const unsigned long rows =
                step ? dcmtk::count_items(*step, DCM_SpecimenPreparationStepContentItemSequence) : 0;
            for (unsigned long r = 0; r < rows; ++r) {
                DcmItem* row = get_item(*step, DCM_SpecimenPreparationStepContentItemSequence, r);
                DcmItem* name = row ? get_item(*row, DCM_ConceptNameCodeSequence) : nullptr;
                if (!name || get_string(*name, DCM_CodeValue) != kUsingSubstance) continue;
                if (DcmItem* code = get_item(*row, DCM_ConceptCodeSequence)) {
                    h.coded_stains.push_back(read_code(*code));
                } else if (std::string text = get_string(*row, DCM_TextValue); !text.empty()) {
                    h.text_stains.push_back(std::move(text));
                }
            }
        }
    }
}

}  // namespace

InstanceHeader read_instance_header(const std::string& path, std::string_view required_sop_class) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) throw Error(ErrorCode::NotFound, path + ": no such file");

    const FileHeader header = read_file_header(path);
    if (header.sop_instance_uid.empty())
        throw Error(ErrorCode::CorruptData, path + ": not a DICOM file (no SOP Instance UID)");
    if (!required_sop_class.empty()) require_sop_class(path, header.sop_class_uid, required_sop_class);
    DcmDataset& ds = header.dataset();
    InstanceHeader h;
    h.sop_class_uid = header.sop_class_uid;
    h.sop_instance_uid = header.sop_instance_uid;
    h.transfer_syntax_uid = header.transfer_syntax_uid;

    h.study_uid = dcmtk::get_uid(ds, DCM_StudyInstanceUID);
    h.series_uid = dcmtk::get_uid(ds, DCM_SeriesInstanceUID);
    h.patient_id = get_string(ds, DCM_PatientID);
    h.patient_name = get_string(ds, DCM_PatientName);
    h.patient_birth_date = get_string(ds, DCM_PatientBirthDate);
    h.patient_sex = get_string(ds, DCM_PatientSex);
    h.study_date = get_string(ds, DCM_StudyDate);
    h.study_time = get_string(ds, DCM_StudyTime);
    h.study_description = get_string(ds, DCM_StudyDescription);
    h.study_id = get_string(ds, DCM_StudyID);
    h.accession_number = get_string(ds, DCM_AccessionNumber);
    h.referring_physician = get_string(ds, DCM_ReferringPhysicianName);
    h.modality = get_string(ds, DCM_Modality);
    h.series_description = get_string(ds, DCM_SeriesDescription);
    h.series_date = get_string(ds, DCM_SeriesDate);
    h.series_time = get_string(ds, DCM_SeriesTime);
    h.series_number = get_int(ds, DCM_SeriesNumber);
    h.instance_number = get_int(ds, DCM_InstanceNumber);
    h.number_of_frames = get_int(ds, DCM_NumberOfFrames);
    DcmElement* image_type = nullptr;
    if (ds.findAndGetElement(DCM_ImageType, image_type).good() && image_type != nullptr) {
        for (unsigned long i = 0; i < image_type->getVM(); ++i)
            h.image_type.push_back(get_string(ds, DCM_ImageType, i));
    }
    h.container_identifier = get_string(ds, DCM_ContainerIdentifier);
    read_stains(ds, h);
    return h;
}

}  // namespace scalestain
