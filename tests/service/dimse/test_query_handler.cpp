// C-FIND matching and retrieve resolution against a real index filled with the DICOM files of
// tests/data/dicom. Expected values were read from those files with pydicom (tests/data/ORIGIN.md lists
// them); the file bytes served for a retrieve are compared with the originals.
#include "service/dimse/query_handler.hpp"

#include <gtest/gtest.h>

#include <algorithm>

#include "catalog_test_support.hpp"
#include "log_capture.hpp"
#include "pipeline/base/error.hpp"
#include "service/common/audit.hpp"
#include "store_test_support.hpp"

namespace scalestain {
namespace {

// Study "A" (highdicom): Test^Patient, AA01, 20190604 101000, accession S19-1_A_1_1.
const std::string kStudyA = "1.2.826.0.1.3680043.9.7433.3.82970457260936734119270346325882945";
// Study "B" (camelyon J2K): GenLast^Penelope, PN-1-692-287-590-758-1, 16730303 214816, GO-1692287590758.
const std::string kStudyB = "1.3.6.1.4.1.11129.5.7.999.18649109954048068.909.1692287590758018";
// Study "C" (camelyon JPEG): no patient, no date; series "Congo Red-Lung test".
const std::string kStudyC = "1.3.6.1.4.1.11129.5.7.999.18649109954048068.740.1688792381777315";
const std::string kStudyRaw = "1.2.276.0.7230010.3.1.2.296485376.51.1646689307.999330";    // series "test12"
const std::string kStudyJpeg = "1.2.276.0.7230010.3.1.2.296485632.4444.1646683084.97877";  // series "test13"

const std::string kSeriesSm = "1.2.826.0.1.3680043.9.7433.3.57084118109582350083572639456817453";
const std::string kSeriesGray = "1.2.826.0.1.3680043.10.511.3.59305843297698225021751931266748324";
const std::string kSopSm = "1.2.826.0.1.3680043.9.7433.3.12857516184849951143044513877282227";
const std::string kSopJpegls = "1.2.826.0.1.3680043.10.511.3.20491635213490383329946159223084581";

constexpr const char* kWsiClass = "1.2.840.10008.5.1.4.1.1.77.1.6";

QueryAttribute key(std::uint16_t group, std::uint16_t element, const char* vr, std::string value = "") {
    return {group, element, vr, std::move(value)};
}
QueryAttribute study_uid(std::string v = "") { return key(0x0020, 0x000D, "UI", std::move(v)); }
QueryAttribute series_uid(std::string v = "") { return key(0x0020, 0x000E, "UI", std::move(v)); }
QueryAttribute sop_uid(std::string v = "") { return key(0x0008, 0x0018, "UI", std::move(v)); }
QueryAttribute patient_name(std::string v = "") { return key(0x0010, 0x0010, "PN", std::move(v)); }
QueryAttribute patient_id(std::string v = "") { return key(0x0010, 0x0020, "LO", std::move(v)); }
QueryAttribute study_date(std::string v = "") { return key(0x0008, 0x0020, "DA", std::move(v)); }
QueryAttribute study_time(std::string v = "") { return key(0x0008, 0x0030, "TM", std::move(v)); }

std::string value_of(const QueryMatch& match, std::uint16_t group, std::uint16_t element) {
    for (const QueryAttribute& a : match.attributes)
        if (a.group == group && a.element == element) return a.value;
    return "<absent>";
}

class QueryHandlerTest : public ::testing::Test {
protected:
    void SetUp() override {
        InstanceStore store(dir_.path());
        for (const char* name :
             {"hd_sm_image.dcm", "hd_sm_image_grayscale.dcm", "hd_sm_image_jpegls.dcm", "hd_sm_annotations.dcm",
              "gmi_camelyon_j2k.dcm", "gmi_camelyon_jpeg.dcm", "w2d_raw.dicom", "w2d_jpeg.dicom"})
            test::store_data_file(store, name);
        catalog_ = std::make_unique<InstanceCatalog>(dir_.path());
        std::map<std::string, Destination> destinations;
        destinations["pacs"] = {"PACS_AE", "10.1.2.3", 4242};
        handler_ = std::make_unique<QueryHandler>(*catalog_, destinations, "SCALESTAIN");
    }

    std::vector<QueryMatch> find(QueryLevel level, std::vector<QueryAttribute> keys) {
        std::vector<QueryMatch> out;
        handler_->find(Query{level, std::move(keys), "FINDSCU", 1}, [&](const QueryMatch& m) {
            out.push_back(m);
            return true;
        });
        return out;
    }
    // The values of one attribute over the matches, in match order.
    std::vector<std::string> column(QueryLevel level, std::vector<QueryAttribute> keys, std::uint16_t group,
                                    std::uint16_t element) {
        std::vector<std::string> values;
        for (const QueryMatch& m : find(level, std::move(keys))) values.push_back(value_of(m, group, element));
        return values;
    }
    std::vector<std::string> studies(std::vector<QueryAttribute> keys) {
        keys.push_back(study_uid());
        return column(QueryLevel::Study, std::move(keys), 0x0020, 0x000D);
    }

    test::TempDir dir_;
    std::unique_ptr<InstanceCatalog> catalog_;
    std::unique_ptr<QueryHandler> handler_;
};

using Uids = std::vector<std::string>;

TEST(AttributeMatches, FollowsPs34MatchingRules) {
    EXPECT_TRUE(attribute_matches("LO", "", "anything"));
    EXPECT_TRUE(attribute_matches("LO", "*", ""));
    EXPECT_TRUE(attribute_matches("LO", "a*c", "abbbc"));
    EXPECT_TRUE(attribute_matches("LO", "a*c", "ac"));
    EXPECT_FALSE(attribute_matches("LO", "a*c", "acb"));
    EXPECT_TRUE(attribute_matches("LO", "*b*b", "abab"));
    EXPECT_TRUE(attribute_matches("LO", "a?c", "abc"));
    EXPECT_FALSE(attribute_matches("LO", "a?c", "ac"));
    EXPECT_FALSE(attribute_matches("LO", "ABC", "abc"));  // case-sensitive
    EXPECT_TRUE(attribute_matches("PN", "doe^j*", "DOE^JANE"));
    EXPECT_TRUE(attribute_matches("PN", "doe^jane", "Doe^Jane"));
    EXPECT_FALSE(attribute_matches("UI", "1.2.*", "1.2.3"));  // no wildcards on UIDs
    EXPECT_TRUE(attribute_matches("UI", "1.2.3\\1.2.4", "1.2.4"));
    EXPECT_FALSE(attribute_matches("UI", "1.2.3\\1.2.4", "1.2.34"));
    EXPECT_TRUE(attribute_matches("DA", "20240101-20240131", "20240131"));
    EXPECT_FALSE(attribute_matches("DA", "20240101-20240131", "20240201"));
    EXPECT_TRUE(attribute_matches("DA", "-20240101", "19991231"));
    EXPECT_TRUE(attribute_matches("DA", "20240101-", "20991231"));
    EXPECT_FALSE(attribute_matches("DA", "20240101-", ""));
    EXPECT_TRUE(attribute_matches("TM", "-1015", "101530"));  // the bound has minute precision
    EXPECT_FALSE(attribute_matches("TM", "-1015", "101600"));
    EXPECT_FALSE(attribute_matches("IS", "1*", "12"));       // no wildcards on numbers
    EXPECT_TRUE(attribute_matches("CS", "ANN", "SM\\ANN"));  // any value of a multi-valued attribute
    EXPECT_TRUE(attribute_matches("LO", "AA01 ", "AA01"));   // padding is not part of the value
}

TEST_F(QueryHandlerTest, StudyLevelReturnsEveryStudyWithCountsAndAddedKeys) {
    const auto matches = find(QueryLevel::Study, {study_uid(), patient_name(), key(0x0020, 0x1206, "IS"),
                                                  key(0x0020, 0x1208, "IS"), key(0x0008, 0x0061, "CS")});
    ASSERT_EQ(matches.size(), 5u);
    std::map<std::string, const QueryMatch*> by_uid;
    for (const QueryMatch& m : matches) by_uid[value_of(m, 0x0020, 0x000D)] = &m;
    ASSERT_EQ(by_uid.size(), 5u);
    const QueryMatch& a = *by_uid.at(kStudyA);
    EXPECT_EQ(value_of(a, 0x0010, 0x0010), "Test^Patient");
    EXPECT_EQ(value_of(a, 0x0020, 0x1206), "4");  // three SM series and the annotations
    EXPECT_EQ(value_of(a, 0x0020, 0x1208), "4");
    EXPECT_EQ(value_of(a, 0x0008, 0x0061), "SM\\ANN");
    EXPECT_EQ(value_of(a, 0x0008, 0x0054), "SCALESTAIN");
    EXPECT_EQ(value_of(a, 0x0008, 0x0005), "ISO_IR 192");
    const QueryMatch& b = *by_uid.at(kStudyB);
    EXPECT_EQ(value_of(b, 0x0010, 0x0010), "GenLast^Penelope");
    EXPECT_EQ(value_of(b, 0x0020, 0x1206), "1");
    EXPECT_EQ(value_of(b, 0x0008, 0x0061), "SM");
    // Keys not asked for are not returned.
    EXPECT_EQ(value_of(a, 0x0010, 0x0020), "<absent>");
}

TEST_F(QueryHandlerTest, PersonNamesMatchCaseInsensitivelyOtherStringsCaseSensitively) {
    EXPECT_EQ(studies({patient_name("test^*")}), Uids{kStudyA});
    EXPECT_EQ(studies({patient_name("TEST^PATIENT")}), Uids{kStudyA});
    EXPECT_EQ(studies({patient_name("Gen?ast^*")}), Uids{kStudyB});
    EXPECT_EQ(studies({patient_name("Test")}), Uids{});  // single value matching is the whole value
    EXPECT_EQ(studies({patient_id("AA0?")}), Uids{kStudyA});
    EXPECT_EQ(studies({patient_id("aa01")}), Uids{});
    EXPECT_EQ(studies({key(0x0008, 0x0050, "SH", "GO-*")}), Uids{kStudyB});
    EXPECT_EQ(studies({key(0x0008, 0x0050, "SH", "go-*")}), Uids{});
}

TEST_F(QueryHandlerTest, DateAndTimeRanges) {
    EXPECT_EQ(studies({study_date("20190101-20191231")}), Uids{kStudyA});
    EXPECT_EQ(studies({study_date("-17000101")}), Uids{kStudyB});
    EXPECT_EQ(studies({study_date("20000101-")}), Uids{kStudyA});
    EXPECT_EQ(studies({study_date("16730303")}), Uids{kStudyB});
    EXPECT_EQ(studies({study_date("20190605-")}), Uids{});
    EXPECT_EQ(studies({study_time("2100-2200")}), Uids{kStudyB});
    EXPECT_EQ(studies({study_date("19000101-"), study_time("-1010")}), Uids{kStudyA});
}

TEST_F(QueryHandlerTest, UidListsAndUnknownKeys) {
    // A list is answered in its own order; an unknown UID in it is no error.
    EXPECT_EQ(column(QueryLevel::Study, {study_uid(kStudyB + "\\" + kStudyA + "\\1.2.3")}, 0x0020, 0x000D),
              (Uids{kStudyB, kStudyA}));
    // Patient's Birth Date is not in the catalog: a return key, empty, that excludes nothing.
    const auto matches = find(QueryLevel::Study, {study_uid(kStudyA), key(0x0010, 0x0030, "DA", "20000101")});
    ASSERT_EQ(matches.size(), 1u);
    EXPECT_EQ(value_of(matches[0], 0x0010, 0x0030), "");
}

TEST_F(QueryHandlerTest, SeriesLevel) {
    const auto sm = find(QueryLevel::Series, {study_uid(kStudyA), series_uid(), key(0x0008, 0x0060, "CS", "SM"),
                                              key(0x0020, 0x1209, "IS"), key(0x0020, 0x0011, "IS")});
    ASSERT_EQ(sm.size(), 3u);
    for (const QueryMatch& m : sm) {
        EXPECT_EQ(value_of(m, 0x0020, 0x1209), "1");
        EXPECT_EQ(value_of(m, 0x0020, 0x0011), "1");
        EXPECT_EQ(value_of(m, 0x0020, 0x000D), kStudyA);
    }
    const std::vector<std::string> described =
        column(QueryLevel::Series, {series_uid(), key(0x0008, 0x103E, "LO", "*test1?")}, 0x0008, 0x103E);
    EXPECT_EQ(std::multiset<std::string>(described.begin(), described.end()),
              (std::multiset<std::string>{"test12", "test13"}));
    EXPECT_EQ(column(QueryLevel::Series, {series_uid(), key(0x0008, 0x103E, "LO", "congo*")}, 0x0008, 0x103E), Uids{});
    EXPECT_EQ(column(QueryLevel::Series, {series_uid(kSeriesGray + "\\" + kSeriesSm)}, 0x0020, 0x000E).size(), 2u);
    // Relational: a series found by a study attribute without the study's UID.
    EXPECT_EQ(column(QueryLevel::Series, {series_uid(), study_uid(), key(0x0008, 0x0050, "SH", "GO-1692287590758")},
                     0x0020, 0x000D),
              Uids{kStudyB});
}

TEST_F(QueryHandlerTest, ImageLevel) {
    const auto images = find(QueryLevel::Image, {study_uid(kStudyA), sop_uid(), key(0x0008, 0x0016, "UI", kWsiClass),
                                                 key(0x0020, 0x0013, "IS")});
    ASSERT_EQ(images.size(), 3u);  // not the annotations
    for (const QueryMatch& m : images) EXPECT_EQ(value_of(m, 0x0020, 0x0013), "2");
    const auto one = find(QueryLevel::Image, {sop_uid(kSopJpegls), patient_name()});
    ASSERT_EQ(one.size(), 1u);
    EXPECT_EQ(value_of(one[0], 0x0010, 0x0010), "Test^Patient");
}

TEST_F(QueryHandlerTest, StopsWhenTheSinkSaysSoAndRefusesPatientLevel) {
    int calls = 0;
    handler_->find(Query{QueryLevel::Study, {study_uid()}, "", 0}, [&](const QueryMatch&) { return ++calls < 2; });
    EXPECT_EQ(calls, 2);
    EXPECT_EQ(
        test::code_of([&] {
            handler_->find(Query{QueryLevel::Patient, {patient_id()}, "", 0}, [](const QueryMatch&) { return true; });
        }),
        ErrorCode::InvalidArgument);
}

// A peer's 110 KB identifier (a list of thousands of Study and Series UIDs) gives an audit line of a few
// KiB: each value is cut to the audit writer's bound, with the marker naming its length.
TEST_F(QueryHandlerTest, AHugeIdentifierMakesABoundedAuditLine) {
    std::string uids = kStudyA;
    while (uids.size() < 110000) uids += "\\1.2.826.0.1.3680043.9.7433.3." + std::to_string(uids.size());
    test::LogCapture log;
    try {
        handler_->on_find(Query{QueryLevel::Series, {study_uid(uids), series_uid(uids)}, "FINDSCU", 1, "10.0.0.9"},
                          [](const QueryMatch&) { return true; });
    } catch (const Error&) {
        // Matched or refused, the access is audited either way.
    }
    const auto lines = log.with("event=audit");
    ASSERT_EQ(lines.size(), 1u);
    EXPECT_NE(lines[0].find("how=C-FIND"), std::string::npos) << lines[0].substr(0, 300);
    EXPECT_LT(lines[0].size(), 4 * kAuditValueMaxBytes);
    EXPECT_NE(lines[0].find("...(truncated, " + std::to_string(uids.size()) + " bytes)"), std::string::npos);
}

TEST_F(QueryHandlerTest, RetrieveResolvesTheStoredFilesOfAStudySeriesOrImages) {
    const auto study = handler_->retrieve_files(Query{QueryLevel::Study, {study_uid(kStudyA)}, "", 0});
    ASSERT_EQ(study.size(), 4u);
    const auto series = handler_->retrieve_files(Query{QueryLevel::Series, {series_uid(kSeriesSm)}, "", 0});
    ASSERT_EQ(series.size(), 1u);
    EXPECT_EQ(test::read_bytes(series[0]), test::read_bytes(test::data_file("hd_sm_image.dcm")));
    const auto images =
        handler_->retrieve_files(Query{QueryLevel::Image, {sop_uid(kSopSm + "\\" + kSopJpegls)}, "", 0});
    ASSERT_EQ(images.size(), 2u);
    std::set<std::string> contents;
    for (const std::string& p : images) contents.insert(test::read_bytes(p));
    EXPECT_EQ(contents, (std::set<std::string>{test::read_bytes(test::data_file("hd_sm_image.dcm")),
                                               test::read_bytes(test::data_file("hd_sm_image_jpegls.dcm"))}));
    EXPECT_TRUE(handler_->retrieve_files(Query{QueryLevel::Series, {series_uid("1.2.3")}, "", 0}).empty());
    for (const Query& bad :
         {Query{QueryLevel::Series, {study_uid(kStudyA)}, "", 0}, Query{QueryLevel::Study, {study_uid("")}, "", 0}}) {
        EXPECT_EQ(test::code_of([&] { handler_->retrieve_files(bad); }), ErrorCode::InvalidArgument);
    }
}

// Under Patient Root (what findscu -P, getscu and movescu use by default).
Query patient_root(QueryLevel level, std::vector<QueryAttribute> keys) {
    Query q{level, std::move(keys), "FINDSCU", 1};
    q.model = QueryModel::PatientRoot;
    return q;
}

QueryAttribute patient_count(std::uint16_t element) { return key(0x0020, element, "IS"); }

TEST_F(QueryHandlerTest, PatientLevelUnderPatientRootListsEachPatientWithItsCounts) {
    std::vector<QueryMatch> all;
    handler_->find(patient_root(QueryLevel::Patient, {patient_id(), patient_name(), patient_count(0x1200),
                                                      patient_count(0x1202), patient_count(0x1204), study_uid()}),
                   [&](const QueryMatch& m) {
                       all.push_back(m);
                       return true;
                   });
    // By Patient ID; the three studies without one make one patient "".
    ASSERT_EQ(all.size(), 3u);
    EXPECT_EQ(value_of(all[0], 0x0010, 0x0020), "");
    EXPECT_EQ(value_of(all[0], 0x0020, 0x1200), "3");
    EXPECT_EQ(value_of(all[1], 0x0010, 0x0020), "AA01");
    EXPECT_EQ(value_of(all[1], 0x0010, 0x0010), "Test^Patient");
    EXPECT_EQ(value_of(all[1], 0x0020, 0x1200), "1");
    EXPECT_EQ(value_of(all[1], 0x0020, 0x1202), "4");
    EXPECT_EQ(value_of(all[1], 0x0020, 0x1204), "4");
    EXPECT_EQ(value_of(all[2], 0x0010, 0x0020), "PN-1-692-287-590-758-1");
    // A key of a lower level is no patient attribute: returned empty, it excludes nothing.
    EXPECT_EQ(value_of(all[1], 0x0020, 0x000D), "");

    auto ids = [&](std::vector<QueryAttribute> keys) {
        std::vector<std::string> out;
        handler_->find(patient_root(QueryLevel::Patient, std::move(keys)), [&](const QueryMatch& m) {
            out.push_back(value_of(m, 0x0010, 0x0020));
            return true;
        });
        return out;
    };
    EXPECT_EQ(ids({patient_id(), patient_name("test^*")}), Uids{"AA01"});  // PN: wildcards, any case
    EXPECT_EQ(ids({patient_id("PN-1-*")}), Uids{"PN-1-692-287-590-758-1"});
    EXPECT_EQ(ids({patient_id("AA0?")}), Uids{"AA01"});
    EXPECT_TRUE(ids({patient_id("ZZ*")}).empty());
}

TEST_F(QueryHandlerTest, LowerLevelsUnderPatientRootAreRestrictedByThePatientId) {
    auto study_uids = [&](std::vector<QueryAttribute> keys) {
        std::vector<std::string> out;
        handler_->find(patient_root(QueryLevel::Study, std::move(keys)), [&](const QueryMatch& m) {
            out.push_back(value_of(m, 0x0020, 0x000D));
            return true;
        });
        return out;
    };
    EXPECT_EQ(study_uids({patient_id("AA01"), study_uid()}), Uids{kStudyA});
    EXPECT_EQ(study_uids({patient_id("PN-1-692-287-590-758-1"), study_uid()}), Uids{kStudyB});
    EXPECT_TRUE(study_uids({patient_id("AA01"), study_uid(kStudyB)}).empty());  // that study is not AA01's
    // No Patient ID: the study UID alone names the study (getscu and movescu typed with a UID only).
    EXPECT_EQ(study_uids({study_uid(kStudyB)}), Uids{kStudyB});

    std::vector<std::string> series;
    handler_->find(patient_root(QueryLevel::Series, {patient_id("AA01"), study_uid(kStudyA), series_uid()}),
                   [&](const QueryMatch& m) {
                       series.push_back(value_of(m, 0x0020, 0x000E));
                       return true;
                   });
    EXPECT_EQ(series.size(), 4u);
}

TEST_F(QueryHandlerTest, RetrieveAtPatientLevelIsEveryInstanceOfThePatient) {
    const auto aa01 = handler_->retrieve_files(patient_root(QueryLevel::Patient, {patient_id("AA01")}));
    EXPECT_EQ(aa01.size(), 4u);
    EXPECT_EQ(aa01, handler_->retrieve_files(Query{QueryLevel::Study, {study_uid(kStudyA)}, "", 0}));
    EXPECT_EQ(
        handler_->retrieve_files(patient_root(QueryLevel::Patient, {patient_id("PN-1-692-287-590-758-1")})).size(), 1u);
    EXPECT_TRUE(handler_->retrieve_files(patient_root(QueryLevel::Patient, {patient_id("NOBODY")})).empty());
    // Under Patient Root the lower levels retrieve as under Study Root, Patient ID restricting.
    EXPECT_EQ(handler_->retrieve_files(patient_root(QueryLevel::Study, {study_uid(kStudyA)})).size(), 4u);
    EXPECT_TRUE(
        handler_->retrieve_files(patient_root(QueryLevel::Study, {patient_id("X"), study_uid(kStudyA)})).empty());
    for (const Query& bad : {patient_root(QueryLevel::Patient, {}), patient_root(QueryLevel::Patient, {patient_id("")}),
                             patient_root(QueryLevel::Patient, {patient_id("AA*")}),
                             Query{QueryLevel::Patient, {patient_id("AA01")}, "", 0}}) {  // no PATIENT in Study Root
        EXPECT_EQ(test::code_of([&] { handler_->retrieve_files(bad); }), ErrorCode::InvalidArgument);
    }
}

TEST_F(QueryHandlerTest, AFinishedRetrieveIsAuditedWithItsOutcomeAndEachFailureLogged) {
    test::LogCapture log;
    RetrieveOutcome whole;
    whole.instances = whole.completed = 4;
    handler_->on_retrieve_finished(patient_root(QueryLevel::Study, {study_uid(kStudyA)}), whole);
    RetrieveOutcome partial;
    partial.instances = 3;
    partial.completed = 1;
    partial.failed = 2;
    partial.move_destination = "RX";
    partial.failures = {{"1.2.3", "/store/a.dcm", "cannot be decoded to 1.2.840.10008.1.2.1: broken"},
                        {"1.2.4", "/store/b.dcm", "the peer answered Refused"}};
    handler_->on_retrieve_finished(patient_root(QueryLevel::Study, {study_uid(kStudyA)}), partial);
    RetrieveOutcome none;
    none.instances = none.failed = 1;
    none.failures = {{"1.2.5", "/store/c.dcm", "no context"}};
    handler_->on_retrieve_finished(patient_root(QueryLevel::Study, {study_uid(kStudyA)}), none);

    const auto audits = log.with("event=audit");
    ASSERT_EQ(audits.size(), 3u);
    EXPECT_NE(audits[0].find("how=C-GET"), std::string::npos) << audits[0];
    EXPECT_NE(audits[0].find("outcome=success detail=\"instances=4\""), std::string::npos) << audits[0];
    EXPECT_NE(audits[1].find("how=C-MOVE"), std::string::npos) << audits[1];
    EXPECT_NE(audits[1].find("outcome=partial"), std::string::npos) << audits[1];
    EXPECT_NE(audits[1].find("completed=1 failed=2 warning=0 destination=RX"), std::string::npos) << audits[1];
    EXPECT_NE(audits[2].find("outcome=failure"), std::string::npos) << audits[2];
    const auto failures = log.with("event=retrieve_instance_failed");
    ASSERT_EQ(failures.size(), 3u);
    EXPECT_NE(failures[0].find("sop_instance_uid=1.2.3"), std::string::npos) << failures[0];
    EXPECT_NE(failures[0].find("path=/store/a.dcm"), std::string::npos) << failures[0];
    EXPECT_NE(failures[0].find("broken"), std::string::npos) << failures[0];
}

TEST_F(QueryHandlerTest, MoveDestinationsAreLookedUpByAeTitle) {
    const auto pacs = handler_->move_destination("PACS_AE");
    ASSERT_TRUE(pacs.has_value());
    EXPECT_EQ(pacs->host, "10.1.2.3");
    EXPECT_EQ(pacs->port, 4242);
    EXPECT_FALSE(handler_->move_destination("pacs").has_value());  // the table name is not the AE title
}

}  // namespace
}  // namespace scalestain
