// The daemon's JSON spelling: escaping as RFC 8259 asks, bytes that are not UTF-8 replaced instead of
// refused, and the DICOM JSON model of dicom/core spelled through it (a Latin-1 patient name, a control
// character in a value).
#include <gtest/gtest.h>

#include <string>

#include "dicom/core/dicom_json.hpp"
#include "service/common/json_text.hpp"

using namespace scalestain;

namespace {

constexpr const char* kReplacement = "\xEF\xBF\xBD";  // U+FFFD in UTF-8

TEST(JsonText, EscapesQuotesBackslashesAndControlCharacters) {
    EXPECT_EQ(json_string(""), "\"\"");
    EXPECT_EQ(json_string("a\"b\\c"), "\"a\\\"b\\\\c\"");
    EXPECT_EQ(json_string("\b\f\n\r\t"), "\"\\b\\f\\n\\r\\t\"");
    EXPECT_EQ(json_string(std::string("a\0b\x01\x1f", 5)), "\"a\\u0000b\\u0001\\u001f\"");
    EXPECT_EQ(json_string("\x7f"), "\"\x7f\"");                              // DEL is no control character to JSON
    EXPECT_EQ(json_string("gr\xc3\xbc\xc3\x9f"), "\"gr\xc3\xbc\xc3\x9f\"");  // UTF-8 unchanged
}

TEST(JsonText, ReplacesBytesThatAreNotUtf8InsteadOfThrowing) {
    // "M\xFCller" is ISO 8859-1, as a DICOM data set without Specific Character Set ISO_IR 192 may hold it.
    const nlohmann::ordered_json value = {{"name", "M\xFCller\x01"}, {"n", 3}};
    std::string text;
    ASSERT_NO_THROW(text = json_text(value));
    EXPECT_EQ(text, std::string("{\"name\":\"M") + kReplacement + "ller\\u0001\",\"n\":3}");
    // What is written reads back: valid JSON and valid UTF-8.
    EXPECT_EQ(nlohmann::ordered_json::parse(text)["name"], std::string("M") + kReplacement + "ller\x01");
    EXPECT_EQ(json_string("a\xC3"), std::string("\"a") + kReplacement + "\"");  // a sequence cut short
}

TEST(JsonText, KeepsTheOrderKeysWereGivenIn) {
    EXPECT_EQ(json_text({{"z", 1}, {"a", nullptr}, {"m", {1.5, "x"}}}), "{\"z\":1,\"a\":null,\"m\":[1.5,\"x\"]}");
}

TEST(DicomJsonText, AttributesWithBytesThatAreNotUtf8AndControlCharactersStayValidJson) {
    const nlohmann::ordered_json object = dicom_json_object({{0x0008, 0x0060, "CS", "SM"},
                                                             {0x0010, 0x0010, "PN", "M\xFCller^Hans=Ideo"},
                                                             {0x0010, 0x4000, "LT", "line one\x01\ttabbed"},
                                                             {0x0020, 0x0013, "IS", "7"},
                                                             {0x0028, 0x0030, "DS", "0.25\\0.5"},
                                                             {0x0028, 0x0010, "US", "512"},
                                                             {0x0008, 0x0050, "SH", ""}});
    const std::string text = json_text(object);
    EXPECT_EQ(text, std::string("{\"00080050\":{\"vr\":\"SH\"},"
                                "\"00080060\":{\"vr\":\"CS\",\"Value\":[\"SM\"]},"
                                "\"00100010\":{\"vr\":\"PN\",\"Value\":[{\"Alphabetic\":\"M") +
                        kReplacement +
                        "ller^Hans\",\"Ideographic\":\"Ideo\"}]},"
                        "\"00104000\":{\"vr\":\"LT\",\"Value\":[\"line one\\u0001\\ttabbed\"]},"
                        "\"00200013\":{\"vr\":\"IS\",\"Value\":[7]},"
                        "\"00280010\":{\"vr\":\"US\",\"Value\":[512]},"
                        "\"00280030\":{\"vr\":\"DS\",\"Value\":[0.25,0.5]}}");
    EXPECT_TRUE(nlohmann::ordered_json::accept(text));
}

}  // namespace
