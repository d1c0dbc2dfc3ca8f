// QIDO-RS against odd and hostile queries: binary attributes are never inlined (a match never carries bulk
// data), keys the search cannot match on are named in a Warning, and a generated corpus of keys and values
// (random tags, keywords of every kind of VR, empty, huge and binary values, bad UIDs, wildcards, ranges,
// includefield lists, limit and offset extremes) never gets a 5xx nor an answer that is not JSON.
#include <gtest/gtest.h>

#include <random>

#include "dicomweb_test_support.hpp"
#include "json_test_support.hpp"

namespace scalestain {
namespace {

std::string percent_encoded(const std::string& bytes) {
    static const char* hex = "0123456789ABCDEF";
    std::string out;
    for (const unsigned char c : bytes) {
        out += '%';
        out += hex[c >> 4];
        out += hex[c & 15];
    }
    return out;
}

const char* const kSearches[] = {"/dicom-web/studies", "/dicom-web/series", "/dicom-web/instances"};

TEST(QidoOddKeys, BinaryAttributesAreNeverInlined) {
    test::DicomWebFiles web;
    for (const char* search : kSearches) {
        for (const std::string query : {"7FE00010=1", "PixelData=", "includefield=PixelData", "includefield=7FE00010",
                                        "includefield=all,PixelData,FloatPixelData,00420011", "EncapsulatedDocument=x",
                                        "ReferencedSeriesSequence=", "IconImageSequence=1", "00091010=abc"}) {
            const HttpResponse r = web.get(std::string(search) + "?" + query);
            EXPECT_EQ(r.status, 200) << search << "?" << query << ": " << r.body;
            EXPECT_TRUE(test::valid_json(r.body)) << r.body;
            EXPECT_EQ(r.body.find("InlineBinary"), std::string::npos) << r.body;
            EXPECT_EQ(r.body.find("\"7FE00010\""), std::string::npos) << r.body;
            EXPECT_EQ(r.body.find("\"00081115\""), std::string::npos) << r.body;  // no sequence either
        }
    }
    // Every instance is still found: the binary key matched nothing away.
    const HttpResponse all = web.get("/dicom-web/instances?7FE00010=1");
    EXPECT_NE(all.body.find(web.metas[2].sop_instance_uid), std::string::npos);
}

TEST(QidoOddKeys, KeysThatAreNotMatchedOnAreNamedInAWarning) {
    test::DicomWebFiles web;
    const auto warning = [&](const std::string& target) {
        const HttpResponse r = web.get(target);
        EXPECT_EQ(r.status, 200) << target << ": " << r.body;
        const auto it = r.headers.find("Warning");
        return it == r.headers.end() ? std::string() : it->second;
    };
    const std::string rows = warning("/dicom-web/instances?Rows=1");
    EXPECT_EQ(rows.rfind("299 ", 0), 0u) << rows;
    EXPECT_NE(rows.find("not supported"), std::string::npos) << rows;
    EXPECT_NE(rows.find(": Rows\""), std::string::npos) << rows;
    const std::string two = warning("/dicom-web/studies?Manufacturer=zzz&00280010=1&PatientID=*");
    EXPECT_NE(two.find("Manufacturer, 00280010\""), std::string::npos) << two;
    EXPECT_NE(warning("/dicom-web/series?7FE00010=1").find("7FE00010"), std::string::npos);
    // Series attributes are matched on at the series level, not at the study level.
    EXPECT_EQ(warning("/dicom-web/series?Modality=SM"), "");
    EXPECT_NE(warning("/dicom-web/studies?Modality=SM").find("Modality"), std::string::npos);
    // Keys matched on, return keys (empty, "*") and includefield get none.
    for (const std::string target :
         {"/dicom-web/studies?PatientName=*", "/dicom-web/studies?Manufacturer=", "/dicom-web/instances?Rows=*",
          "/dicom-web/studies?includefield=Manufacturer", "/dicom-web/instances?SOPInstanceUID=1.2.3",
          "/dicom-web/studies?StudyDate=20000101-&ModalitiesInStudy=SM", "/dicom-web/instances?InstanceNumber=1"})
        EXPECT_EQ(warning(target), "") << target;
}

// The generated corpus: deterministic (a fixed seed), so a failure reproduces.
TEST(QidoOddKeys, AGeneratedCorpusNeverGetsA5xxAndAlwaysJson) {
    test::DicomWebFiles web;
    const InstanceMeta& m = web.metas[0];
    const std::vector<std::string> searches = {
        "/dicom-web/studies",
        "/dicom-web/series",
        "/dicom-web/instances",
        "/dicom-web/studies/" + m.study_instance_uid + "/series",
        "/dicom-web/studies/" + m.study_instance_uid + "/instances",
        "/dicom-web/studies/" + m.study_instance_uid + "/series/" + m.series_instance_uid + "/instances",
        "/dicom-web/studies/1.2.3/series",
    };
    // Keywords of every kind of VR the dictionary has: strings, numbers, dates, UIDs, binary, sequences,
    // AT, UN, group lengths, command and file meta attributes, item delimiters, private tags.
    const std::vector<std::string> keywords = {
        "PatientName",
        "PatientID",
        "StudyDate",
        "StudyTime",
        "AccessionNumber",
        "ModalitiesInStudy",
        "StudyInstanceUID",
        "SeriesInstanceUID",
        "SOPInstanceUID",
        "SOPClassUID",
        "Modality",
        "SeriesNumber",
        "InstanceNumber",
        "StudyDescription",
        "SeriesDescription",
        "NumberOfStudyRelatedSeries",
        "NumberOfStudyRelatedInstances",
        "NumberOfSeriesRelatedInstances",
        "Rows",
        "Columns",
        "BitsAllocated",
        "NumberOfFrames",
        "Manufacturer",
        "PixelData",
        "FloatPixelData",
        "DoubleFloatPixelData",
        "OverlayData",
        "EncapsulatedDocument",
        "IconImageSequence",
        "ReferencedSeriesSequence",
        "SpecificCharacterSet",
        "RetrieveAETitle",
        "RetrieveURL",
        "TimezoneOffsetFromUTC",
        "AcquisitionDateTime",
        "PatientAge",
        "PatientWeight",
        "SelectorATValue",
        "FrameIncrementPointer",
        "ImagePositionPatient",
        "QueryRetrieveLevel",
        "00000000",
        "00000900",
        "00020010",
        "00080000",
        "7FE00000",
        "FFFEE000",
        "FFFEE00D",
        "FFFEE0DD",
        "00091010",
        "00090010",
        "00111000",
        "7FE00010",
        "00280010",
        "FFFFFFFF",
        "00000001",
        "60003000",
        "54000100",
        "00189807",
        "00400275",
    };
    const std::vector<std::string> values = {
        "",
        "*",
        "?",
        "**",
        "*?*",
        "\\",
        "\\\\",
        "a\\b\\c",
        "-",
        "--",
        "1-",
        "-1",
        "20000101-20991231",
        "20991231-20000101",
        "2000-01-01",
        "0000",
        "99999999999999999999",
        "-5",
        "3.5e308",
        "NaN",
        "1.2.3",
        "1..2",
        ".1",
        "1.2.",
        "00.1",
        "1.2.abc",
        "1.2.3,1.2.4",
        ",",
        ",,,",
        "a,b",
        std::string(70, '9'),
        std::string(10000, 'A'),
        std::string(100000, '1'),
        std::string("\0\1\2\xff\xfe", 5),
        "\r\n",
        "\"",
        "'",
        "<x>",
        "%",
        "\xc3\xa9\xe2\x82\xac",
        "=^Name=",
        "Doe^John",
        "doe*",
        "SM\\OT",
        "(0010,0010)",
        "0x10",
        "true",
        "null",
        "[]",
        "{}",
        m.study_instance_uid,
        m.series_instance_uid + "\\" + m.study_instance_uid,
    };
    const std::vector<std::string> includefields = {
        "all",
        "PixelData",
        "all,all,all",
        "",
        ",",
        "NoSuchKeyword",
        "00000000",
        "FFFEE000",
        "7FE00010,Rows",
        "ReferencedSeriesSequence",
        "PatientName.FamilyName",
        "00091010",
        "00080020,00080030,00100010",
    };
    const std::vector<std::string> counts = {
        "0",   "1",  "-1", "",   "18446744073709551615", "18446744073709551616", "99999999999999999999999",
        "1e3", " 1", "2",  "abc"};
    std::mt19937 random(20261221);
    const auto pick = [&](const auto& list) -> const auto& { return list[random() % list.size()]; };
    const auto random_tag = [&] {
        static const char* hex = "0123456789ABCDEF";
        std::string tag(8, '0');
        for (char& c : tag) c = hex[random() % 16];
        return tag;
    };
    const auto random_bytes = [&] {
        std::string bytes(random() % 40, '\0');
        for (char& c : bytes) c = char(random() % 256);
        return bytes;
    };
    int answered = 0, found = 0;
    for (int round = 0; round < 1500; ++round) {
        std::string query;
        const int pairs = 1 + int(random() % 4);
        for (int p = 0; p < pairs; ++p) {
            std::string key, value;
            switch (random() % 8) {
                case 0:
                    key = random_tag();
                    break;
                case 1:
                    key = "includefield", value = pick(includefields);
                    break;
                case 2:
                    key = random() % 2 ? "limit" : "offset", value = pick(counts);
                    break;
                case 3:
                    key = "fuzzymatching", value = random() % 2 ? "true" : "maybe";
                    break;
                default:
                    key = pick(keywords);
                    break;
            }
            if (value.empty() && key != "includefield") value = random() % 5 ? pick(values) : random_bytes();
            query += (query.empty() ? "" : "&") + percent_encoded(key) + "=" + percent_encoded(value);
        }
        const std::string target = pick(searches) + "?" + query;
        const HttpResponse r = web.get(target);
        ++answered;
        EXPECT_TRUE(r.status == 200 || r.status == 400 || r.status == 404)
            << r.status << " for " << target.substr(0, 300) << ": " << r.body.substr(0, 300);
        EXPECT_TRUE(test::valid_json(r.body)) << target.substr(0, 300) << ": " << r.body.substr(0, 300);
        if (r.status == 200) {
            ++found;
            EXPECT_EQ(r.content_type, "application/dicom+json");
            EXPECT_EQ(r.body.find("InlineBinary"), std::string::npos) << target.substr(0, 300);
        }
        if (::testing::Test::HasFailure()) break;  // one reproducible case is enough to read
    }
    EXPECT_EQ(answered, 1500);
    EXPECT_GT(found, 300) << "the corpus should mostly reach the search, not only the parameter checks";
}

}  // namespace
}  // namespace scalestain
