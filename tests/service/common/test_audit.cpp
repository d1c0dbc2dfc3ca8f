// The audit writer bounds every value: a peer's huge identifier (a C-FIND listing thousands of UIDs) gives
// one line of a few KiB, each long value cut to kAuditValueMaxBytes with a marker saying how long it was.
#include "service/common/audit.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <iterator>
#include <string>

#include "service/common/log.hpp"
#include "temp_dir.hpp"

namespace scalestain {
namespace {

std::string read_file(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
}

// A Study Instance UID list as a C-FIND identifier carries it: `count` UIDs joined by backslashes.
std::string uid_list(std::size_t count) {
    std::string list;
    for (std::size_t i = 0; i < count; ++i) {
        if (i) list += '\\';
        list += "1.2.826.0.1.3680043.9.7433.3." + std::to_string(i);
    }
    return list;
}

TEST(Audit, EveryValueIsCutToTheBoundWithAMarker) {
    test::TempDir dir;
    const std::string path = dir / "audit.log";
    configure_audit(path);
    const std::string study = uid_list(3500);  // about 110 KB, as the probe's identifier
    ASSERT_GT(study.size(), 100000u);
    const std::string detail(5000, 'd');
    audit({"PEER_AE", "C-FIND", study, study, "10.0.0.1", "refused", detail});
    configure_audit("");

    const std::string text = read_file(path);
    ASSERT_FALSE(text.empty());
    EXPECT_EQ(text.find('\n'), text.size() - 1) << "one line";
    EXPECT_LT(text.size(), 4 * kAuditValueMaxBytes) << "three long values, each bounded";
    // (The UID list's backslashes are escaped in the quoted value: the marker alone is compared.)
    EXPECT_NE(text.find("study=\"1.2.826.0.1.3680043.9.7433.3.0\\\\"), std::string::npos) << text.substr(0, 200);
    EXPECT_NE(text.find("...(truncated, " + std::to_string(study.size()) + " bytes)\" series="), std::string::npos);
    EXPECT_NE(text.find(std::string(kAuditValueMaxBytes, 'd') + "...(truncated, 5000 bytes)"), std::string::npos);
    // Short values are untouched.
    EXPECT_NE(text.find("who=PEER_AE"), std::string::npos);
    EXPECT_NE(text.find("client=10.0.0.1"), std::string::npos);
}

TEST(Audit, AValueAtTheBoundStaysWholeAndACutKeepsWholeCharacters) {
    test::TempDir dir;
    const std::string path = dir / "audit.log";
    configure_audit(path);
    const std::string exact(kAuditValueMaxBytes, 'x');
    // "é" is two bytes: the bound falls inside the character at the end of 'a' * (bound - 1).
    const std::string accented = std::string(kAuditValueMaxBytes - 1, 'a') + "\xC3\xA9" + "tail";
    audit({"AE", "C-FIND", exact, accented, "10.0.0.1", "success", ""});
    configure_audit("");

    const std::string text = read_file(path);
    EXPECT_NE(text.find("study=" + exact + " "), std::string::npos);
    EXPECT_EQ(text.find("study=" + exact + "..."), std::string::npos);
    EXPECT_NE(text.find(std::string(kAuditValueMaxBytes - 1, 'a') + "...(truncated, " +
                        std::to_string(accented.size()) + " bytes)"),
              std::string::npos)
        << "the cut moves before the two-byte character";
    EXPECT_EQ(text.find('\xC3'), std::string::npos);
}

}  // namespace
}  // namespace scalestain
