// The IOCM rejection note: a KOS that dciodvfy accepts, listing exactly the rejected instances, with UIDs
// that do not depend on the order they are given in.
#include "dicom/write/rejection_note.hpp"

#include <gtest/gtest.h>

#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcitem.h>

#include <set>
#include <string>

#include "dciodvfy_support.hpp"
#include "pipeline/base/error.hpp"
#include "temp_dir.hpp"
#include "error_code.hpp"

namespace scalestain {
namespace {

const std::string kData = std::string(SCALESTAIN_TEST_DATA) + "/dicom/";
constexpr const char* kWsi = "1.2.840.10008.5.1.4.1.1.77.1.6";

std::string text(DcmItem& item, const DcmTagKey& tag) {
    OFString value;
    item.findAndGetOFString(tag, value);
    return value.c_str();
}

RejectionNoteSpec spec_in(const test::TempDir& dir) {
    RejectionNoteSpec spec;
    spec.representative_path = kData + "w2d_raw.dicom";
    spec.rejected = {{kWsi, "1.2.3.1", "1.2.3.100", "1.2.3"},
                     {kWsi, "1.2.3.2", "1.2.3.100", "1.2.3"},
                     {kWsi, "1.2.3.3", "1.2.3.200", "1.2.3"}};
    spec.derived_from_series = "1.2.3.9";
    spec.series_number = 8999;
    spec.content_datetime = "20260102030405";
    spec.output_directory = dir.path();
    return spec;
}

TEST(RejectionNote, IsAValidKosRejectingExactlyTheListedInstances) {
    test::TempDir dir;
    const RejectionNoteSpec spec = spec_in(dir);
    const WrittenInstance note = write_rejection_note(spec);
    EXPECT_EQ(test::dciodvfy_errors(note.path), "");

    DcmFileFormat file;
    ASSERT_TRUE(file.loadFile(note.path.c_str()).good());
    DcmDataset& ds = *file.getDataset();
    EXPECT_EQ(text(ds, DCM_SOPClassUID), kKeyObjectSelectionSopClass);
    EXPECT_EQ(text(ds, DCM_SOPInstanceUID), note.sop_instance_uid);
    EXPECT_EQ(text(ds, DCM_Modality), "KO");
    EXPECT_EQ(text(ds, DCM_StudyInstanceUID), "1.2.3");
    EXPECT_EQ(text(ds, DCM_SeriesNumber), "8999");
    DcmItem* concept_name = nullptr;
    ASSERT_TRUE(ds.findAndGetSequenceItem(DCM_ConceptNameCodeSequence, concept_name, 0).good());
    EXPECT_EQ(text(*concept_name, DCM_CodeValue), "113001");
    EXPECT_EQ(text(*concept_name, DCM_CodingSchemeDesignator), "DCM");
    EXPECT_EQ(text(*concept_name, DCM_CodeMeaning), "Rejected for Quality Reasons");

    std::set<std::string> evidence;
    DcmItem* study = nullptr;
    ASSERT_TRUE(ds.findAndGetSequenceItem(DCM_CurrentRequestedProcedureEvidenceSequence, study, 0).good());
    EXPECT_EQ(text(*study, DCM_StudyInstanceUID), "1.2.3");
    DcmItem* series = nullptr;
    for (signed long s = 0; study->findAndGetSequenceItem(DCM_ReferencedSeriesSequence, series, s).good(); ++s) {
        DcmItem* sop = nullptr;
        for (signed long i = 0; series->findAndGetSequenceItem(DCM_ReferencedSOPSequence, sop, i).good(); ++i)
            evidence.insert(text(*series, DCM_SeriesInstanceUID) + "/" + text(*sop, DCM_ReferencedSOPInstanceUID));
    }
    EXPECT_EQ(evidence, (std::set<std::string>{"1.2.3.100/1.2.3.1", "1.2.3.100/1.2.3.2", "1.2.3.200/1.2.3.3"}));
    std::set<std::string> images;
    DcmItem* item = nullptr;
    for (signed long i = 0; ds.findAndGetSequenceItem(DCM_ContentSequence, item, i).good(); ++i) {
        EXPECT_EQ(text(*item, DCM_ValueType), "IMAGE");
        DcmItem* sop = nullptr;
        ASSERT_TRUE(item->findAndGetSequenceItem(DCM_ReferencedSOPSequence, sop, 0).good());
        images.insert(text(*sop, DCM_ReferencedSOPInstanceUID));
    }
    EXPECT_EQ(images, (std::set<std::string>{"1.2.3.1", "1.2.3.2", "1.2.3.3"}));
}

TEST(RejectionNote, UidsFollowTheRejectedSetNotItsOrder) {
    test::TempDir dir;
    RejectionNoteSpec spec = spec_in(dir);
    const RejectionNoteUids uids = rejection_note_uids(spec);
    std::swap(spec.rejected[0], spec.rejected[2]);
    EXPECT_EQ(rejection_note_uids(spec).sop_instance_uid, uids.sop_instance_uid);
    EXPECT_EQ(rejection_note_uids(spec).series_instance_uid, uids.series_instance_uid);
    spec.rejected.pop_back();
    EXPECT_NE(rejection_note_uids(spec).sop_instance_uid, uids.sop_instance_uid);
    EXPECT_EQ(rejection_note_uids(spec).series_instance_uid, uids.series_instance_uid);  // one series per source
}

TEST(RejectionNote, RefusesAnEmptyOrMixedList) {
    test::TempDir dir;
    RejectionNoteSpec spec = spec_in(dir);
    spec.rejected.clear();
    EXPECT_THROW(write_rejection_note(spec), Error);
    spec = spec_in(dir);
    spec.rejected[1].study_instance_uid = "1.2.4";
    EXPECT_EQ(test::code_of([&] { write_rejection_note(spec); }), ErrorCode::InvalidArgument);
}

}  // namespace
}  // namespace scalestain
