// The one JSON string escaper: every byte a JSON parser must see escaped is escaped, nothing else changes.
#include <gtest/gtest.h>

#include <string>

#include "pipeline/base/json_quote.hpp"

namespace scalestain {
namespace {

TEST(JsonQuote, QuotesAndBackslashesAreEscaped) {
    EXPECT_EQ(json_quote(""), "\"\"");
    EXPECT_EQ(json_quote("a\"b\\c"), "\"a\\\"b\\\\c\"");
    EXPECT_EQ(json_quote("/"), "\"/\"");  // '/' may stay as it is
}

TEST(JsonQuote, EveryControlCharacterIsEscaped) {
    const auto shorthand = [](unsigned c) -> std::string {
        switch (c) {
            case 0x08:
                return "\\b";
            case 0x09:
                return "\\t";
            case 0x0A:
                return "\\n";
            case 0x0C:
                return "\\f";
            case 0x0D:
                return "\\r";
            default: {
                static constexpr char kHex[] = "0123456789abcdef";
                return std::string("\\u00") + kHex[c >> 4] + kHex[c & 0xF];
            }
        }
    };
    for (unsigned c = 0; c < 0x20; ++c) {
        const std::string text = std::string("x") + char(c) + "y";
        const std::string quoted = json_quote(text);
        EXPECT_EQ(quoted, "\"x" + shorthand(c) + "y\"") << "byte " << c;
        for (const char q : quoted) EXPECT_GE(static_cast<unsigned char>(q), 0x20u) << "byte " << c;
    }
}

TEST(JsonQuote, OtherBytesPassThrough) {
    EXPECT_EQ(json_quote("\x7f"), "\"\x7f\"");                              // DEL is no control character to JSON
    EXPECT_EQ(json_quote("gr\xc3\xbc\xc3\x9f"), "\"gr\xc3\xbc\xc3\x9f\"");  // UTF-8 unchanged
    EXPECT_EQ(json_quote(std::string("a\0b", 3)), "\"a\\u0000b\"");         // NUL in the middle too
}

}  // namespace
}  // namespace scalestain
