// PS3.5 9.1 on the values the hostile peer sent: refused, with the reason, never repaired.
#include <gtest/gtest.h>

#include "dicom/core/uid_syntax.hpp"

namespace scalestain {
namespace {

TEST(UidSyntax, AcceptsUids) {
    for (const char* uid : {"1.2.840.10008.1.2", "2.25.0", "0.1", "1.20.300", "2.25.339547038287914374390113290318434"})
        EXPECT_TRUE(is_valid_uid(uid)) << uid;
    EXPECT_TRUE(is_valid_uid(std::string(64, '1')));
    EXPECT_EQ(uid_syntax_problem("1.2.3"), "");
}

TEST(UidSyntax, RefusesWithTheReason) {
    const std::pair<std::string, std::string> cases[] = {
        {"", "empty"},
        {std::string(65, '1'), "longer than 64 characters (65)"},
        {"1.2 3", "character 0x20 at 4"},
        {"1.2\n3", "character 0x0A at 4"},
        {std::string("1.2.3\0/../../X", 14), "character 0x00 at 6"},
        {"1.02.3", "component '02' starts with 0"},
        {"1..2", "empty component at 3"},
        {".1", "empty component at 1"},
        {"1.2.", "empty component at 5"},
        {"../etc", "empty component at 1"},
        {"1.2/3", "character 0x2F at 4"},
    };
    for (const auto& [uid, why] : cases) {
        EXPECT_FALSE(is_valid_uid(uid)) << uid;
        EXPECT_EQ(uid_syntax_problem(uid), why) << uid;
    }
}

}  // namespace
}  // namespace scalestain
