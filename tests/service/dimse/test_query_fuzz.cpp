// C-FIND matching against a generated corpus of identifiers (random tags of every VR, binary VRs, sequences,
// empty, huge and binary values, bad UIDs, wildcards, ranges): at the STUDY, SERIES and IMAGE levels no
// identifier is refused, and no match carries what a C-FIND response cannot hold (bulk data, sequences);
// the PATIENT level is refused with the documented status (0xA900), nothing else.
#include <gtest/gtest.h>

#include <random>
#include <set>

#include "catalog_test_support.hpp"
#include "dicom/net/dimse_status.hpp"
#include "pipeline/base/error.hpp"
#include "service/dimse/query_handler.hpp"
#include "store_test_support.hpp"

namespace scalestain {
namespace {

TEST(QueryFuzz, NoIdentifierIsRefusedButThePatientLevelAndNoMatchCarriesBulkData) {
    test::TempDir dir;
    {
        InstanceStore store(dir.path());
        for (const char* name : {"hd_sm_image.dcm", "w2d_raw.dicom", "w2d_jpeg.dicom", "gmi_camelyon_jpeg.dcm"})
            test::store_data_file(store, name);
    }
    InstanceCatalog catalog(dir.path());
    QueryHandler handler(catalog, {}, "SCALESTAIN");
    const std::vector<std::string> vrs = {"AE", "AS", "AT", "CS", "DA", "DS", "DT", "FL", "FD", "IS", "LO", "LT",
                                          "OB", "OD", "OF", "OL", "OV", "OW", "PN", "SH", "SL", "SQ", "SS", "ST",
                                          "SV", "TM", "UC", "UI", "UL", "UN", "UR", "US", "UT", "UV"};
    // The catalog's attributes, so that generated keys also hit what is matched on.
    const std::vector<std::pair<std::uint16_t, std::uint16_t>> known = {
        {0x0010, 0x0010}, {0x0010, 0x0020}, {0x0008, 0x0020}, {0x0008, 0x0030}, {0x0008, 0x0050}, {0x0008, 0x0061},
        {0x0020, 0x000D}, {0x0020, 0x000E}, {0x0008, 0x0018}, {0x0008, 0x0016}, {0x0008, 0x0060}, {0x0020, 0x0011},
        {0x0020, 0x0013}, {0x0008, 0x1030}, {0x0008, 0x103E}, {0x0020, 0x1206}, {0x0020, 0x1208}, {0x0020, 0x1209},
        {0x0008, 0x0054}, {0x0008, 0x0005}, {0x7FE0, 0x0010}, {0x0028, 0x0010}};
    const std::vector<std::string> values = {"",
                                             "*",
                                             "?",
                                             "\\",
                                             "a\\b",
                                             "-",
                                             "1-",
                                             "-1",
                                             "20000101-20991231",
                                             "20991231-20000101",
                                             "1.2.3",
                                             "1..2",
                                             "1.2.3\\1.2.4",
                                             std::string(10000, 'A'),
                                             std::string("\0\1\xff", 3),
                                             "\r\n",
                                             "doe*",
                                             "*?*",
                                             "SM\\OT",
                                             "0",
                                             "-5",
                                             "NaN",
                                             "1e999",
                                             "\xc3\xa9"};
    const std::set<std::string> binary = {"OB", "OD", "OF", "OL", "OV", "OW", "UN", "SQ"};
    std::mt19937 random(20261221);
    const auto pick = [&](const auto& list) -> const auto& { return list[random() % list.size()]; };
    const QueryLevel levels[] = {QueryLevel::Study, QueryLevel::Series, QueryLevel::Image, QueryLevel::Patient};
    std::size_t matches = 0;
    for (int round = 0; round < 3000; ++round) {
        Query query;
        query.level = levels[random() % 4];
        query.calling_ae = "FUZZ";
        const int keys = int(random() % 6);
        for (int k = 0; k < keys; ++k) {
            QueryAttribute key;
            if (random() % 2) {
                std::tie(key.group, key.element) = pick(known);
            } else {
                key.group = std::uint16_t(random());
                key.element = std::uint16_t(random());
            }
            key.vr = random() % 10 ? pick(vrs) : std::string("XX");
            key.value = pick(values);
            query.keys.push_back(key);
        }
        try {
            handler.on_find(query, [&](const QueryMatch& m) {
                ++matches;
                for (const QueryAttribute& a : m.attributes)
                    EXPECT_EQ(binary.count(a.vr), 0u)
                        << "a match carries (" << a.group << "," << a.element << ") " << a.vr;
                return true;
            });
            EXPECT_NE(query.level, QueryLevel::Patient) << "round " << round;
        } catch (const Error& e) {
            // The one documented refusal: the PATIENT level, 0xA900 (docs/conformance-statement.md).
            EXPECT_EQ(query.level, QueryLevel::Patient) << "round " << round << ": " << e.what();
            EXPECT_EQ(query_failure_status(e.code()).code, 0xA900) << e.what();
        }
        if (::testing::Test::HasFailure()) break;
    }
    EXPECT_GT(matches, 0u);
}

TEST(QueryFuzz, UnmatchedKeysAreTheValuedOnesTheLevelDoesNotMatchOn) {
    Query query;
    query.level = QueryLevel::Study;
    query.keys = {{0x0010, 0x0010, "PN", "Doe*"}, {0x0008, 0x0070, "LO", "zzz"},  {0x0008, 0x0060, "CS", "SM"},
                  {0x0028, 0x0010, "US", ""},     {0x7FE0, 0x0010, "OB", "1"},    {0x0008, 0x0061, "CS", "SM"},
                  {0x0008, 0x0070, "LO", "*"},    {0x0020, 0x000D, "UI", "1.2.3"}};
    std::vector<std::string> names;
    for (const QueryAttribute& a : unmatched_keys(query))
        names.push_back(std::to_string(a.group) + "," + std::to_string(a.element));
    // Manufacturer, Modality (a series attribute), Pixel Data; not the return key Rows, nor "*".
    EXPECT_EQ(names, (std::vector<std::string>{"8,112", "8,96", "32736,16"}));
    query.level = QueryLevel::Series;
    EXPECT_EQ(unmatched_keys(query).size(), 3u);  // Modality matched, Modalities in Study not at this level
    query.level = QueryLevel::Image;
    EXPECT_EQ(unmatched_keys(query).size(), 3u);
}

}  // namespace
}  // namespace scalestain
