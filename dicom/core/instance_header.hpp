// The identifying attributes of one DICOM file of any SOP class, read from the attributes before its Pixel
// Data: what the daemon needs to file a received instance into studies and series, to choose how to
// process it, and to answer C-FIND. describe_instance() (instance_description.hpp) is the WSI-specific
// reading with the tile geometry; this one never looks at geometry and accepts every SOP class.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace scalestain {

// A coded concept: (0008,0100) Code Value, (0008,0102) Coding Scheme Designator, (0008,0104) Code Meaning.
struct CodedConcept {
    std::string value, scheme, meaning;
    friend bool operator==(const CodedConcept&, const CodedConcept&) = default;
};

struct InstanceHeader {
    std::string sop_class_uid, sop_instance_uid, study_uid, series_uid;
    std::string transfer_syntax_uid;  // from the file meta information (or detected when it has none)
    std::string patient_id, patient_name, patient_birth_date, patient_sex;
    std::string study_date, study_time, study_description, study_id, accession_number, referring_physician;
    std::string modality, series_description, series_date, series_time;
    std::optional<long> series_number, instance_number, number_of_frames;
    std::vector<std::string> image_type;  // all values of (0008,0008), e.g. ORIGINAL, PRIMARY, VOLUME, NONE
    std::string container_identifier;
    // Stains of the Specimen Preparation steps (Specimen Description Sequence): the coded ones, and the
    // ones given only as text (value of a TEXT "Using substance" row).
    std::vector<CodedConcept> coded_stains;
    std::vector<std::string> text_stains;
};

// Reads the header of the DICOM file at `path` (Part 10 file, or a bare data set with detectable
// encoding), stopping before Pixel Data. When `required_sop_class` is not empty, a file of another SOP
// class is refused. Throws Error(CorruptData) naming the file when it is not DICOM or has no SOP Class or
// SOP Instance UID, Error(Unsupported) for a SOP class other than `required_sop_class`, Error(NotFound)
// when the file does not exist. Thread-safe.
InstanceHeader read_instance_header(const std::string& path, std::string_view required_sop_class = {});

}  // namespace scalestain
