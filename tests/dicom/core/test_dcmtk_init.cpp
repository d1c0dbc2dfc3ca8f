// dcmtk::init_once turns Nagle's algorithm off for DCMTK's associations (TCP_NODELAY=1, which DCMTK reads
// for every association), and keeps an operator's own setting. Each case runs in a child process, whose
// environment and once-flag are its own.
#include <gtest/gtest.h>

#include <cstdlib>
#include <string>

#include "dicom/core/dcmtk_util.hpp"

namespace scalestain {
namespace {

std::string tcp_nodelay() {
    const char* value = std::getenv("TCP_NODELAY");
    return value ? value : "(unset)";
}

TEST(DcmtkInitDeathTest, DisablesNagleForAssociations) {
    EXPECT_EXIT(
        {
            ::unsetenv("TCP_NODELAY");
            dcmtk::init_once();
            std::exit(tcp_nodelay() == "1" ? 0 : 1);
        },
        ::testing::ExitedWithCode(0), "");
}

TEST(DcmtkInitDeathTest, KeepsTheOperatorsSetting) {
    EXPECT_EXIT(
        {
            ::setenv("TCP_NODELAY", "0", 1);
            dcmtk::init_once();
            std::exit(tcp_nodelay() == "0" ? 0 : 1);
        },
        ::testing::ExitedWithCode(0), "");
}

}  // namespace
}  // namespace scalestain
