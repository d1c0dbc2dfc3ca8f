// An IHE IOCM rejection note (Imaging Object Change Management, IHE RAD TF-3 4.66 "Rejected for Quality
// Reasons"): a Key Object Selection Document whose Concept Name is (113001, DCM, "Rejected for Quality
// Reasons") and whose Current Requested Procedure Evidence Sequence and content items list the instances it
// withdraws. The daemon sends one to every destination that received a derived series a rerun replaced, so
// that the PACS hides (or deletes) the stale series instead of showing it beside the new one.
#pragma once

#include <string>
#include <vector>

#include "dicom/write/derived_series_writer.hpp"

namespace scalestain {

inline constexpr const char* kKeyObjectSelectionSopClass = "1.2.840.10008.5.1.4.1.1.88.59";

struct RejectionNoteSpec {
    // Re-read for the Patient and General Study attributes: one of the rejected instances.
    std::string representative_path;
    // The withdrawn instances, all of the study of the representative; at least one.
    std::vector<SourceInstanceRef> rejected;
    // The series the rejected instances were derived from: the note's series UID is derived from it, so the
    // notes of one source collect in one series.
    std::string derived_from_series;
    int series_number = 9999;
    std::string content_datetime;  // "YYYYMMDDHHMMSS" (local time); empty: now
    std::string output_directory;  // must exist; the note is written there as "<SOP Instance UID>.dcm"
};

struct RejectionNoteUids {
    std::string series_instance_uid;
    std::string sop_instance_uid;
};

// The note's UIDs: the series from derived_from_series, the instance from the rejected SOP Instance UIDs
// (in any order), so that writing the note again for the same instances (a job rerun after a crash) gives
// the same instance. Pure.
RejectionNoteUids rejection_note_uids(const RejectionNoteSpec& spec);

// Writes the note in Explicit VR Little Endian and returns it (level 0, part 0, 0 frames). Throws
// Error(InvalidArgument) for no rejected instance, one lacking a UID or of another study, a bad content
// datetime; Error(NotFound) when the representative or the output directory does not exist,
// Error(CorruptData) when the representative is not DICOM, Error(Io) when the file cannot be written.
WrittenInstance write_rejection_note(const RejectionNoteSpec& spec);

}  // namespace scalestain
