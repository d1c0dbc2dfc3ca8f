// Expected UIDs were computed with
// Python (hashlib + int.from_bytes) from the same length-prefixed message layout.
#include <gtest/gtest.h>

#include <string>

#include "dicom/core/uid_generator.hpp"

namespace scalestain {
namespace {

TEST(DeriveUid, MatchesIndependentComputation) {
    EXPECT_EQ(derive_uid({"series", "1.2.3", "10x"}), "2.25.175780441429046792525796306184891440224");
    EXPECT_EQ(derive_uid({}), "2.25.302652579918966106791432553938847512868");
}

TEST(DeriveUid, IsDeterministicAndSeparatesParts) {
    EXPECT_EQ(derive_uid({"instance", "1.2.3", "0"}), derive_uid({"instance", "1.2.3", "0"}));
    EXPECT_NE(derive_uid({"ab", "c"}), derive_uid({"a", "bc"}));
    EXPECT_NE(derive_uid({"series", "1.2.3"}), derive_uid({"pyramid", "1.2.3"}));
}

TEST(DeriveUid, IsAValidUid) {
    for (const char* input : {"", "x", "1.2.840.10008.5.1.4.1.1.77.1.6", "another input"}) {
        const std::string uid = derive_uid({"test", input});
        ASSERT_EQ(uid.rfind("2.25.", 0), 0u) << uid;
        EXPECT_LE(uid.size(), 64u);
        const std::string number = uid.substr(5);
        ASSERT_FALSE(number.empty());
        EXPECT_NE(number[0], '0') << uid;
        EXPECT_EQ(number.find_first_not_of("0123456789"), std::string::npos) << uid;
    }
}

}  // namespace
}  // namespace scalestain
