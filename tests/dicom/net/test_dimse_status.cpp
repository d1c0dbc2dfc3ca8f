// The one table from refusals to DIMSE statuses: intake faults (InvalidInstance) get their own status,
// other errors their ErrorCode's, anything else that of an internal error.
#include <gtest/gtest.h>

#include <stdexcept>

#include "dicom/net/dimse_status.hpp"

namespace scalestain {
namespace {

InvalidInstance invalid(InstanceFault fault) { return InvalidInstance({fault, "Rows (0028,0010)", "0 is below 1"}); }

TEST(DimseStatus, IntakeFaultsHaveTheirStatus) {
    EXPECT_EQ(store_refusal_status(InstanceFault::IodViolation).code, 0xA900);
    EXPECT_EQ(store_refusal_status(InstanceFault::CannotUnderstand).code, 0xC000);
    EXPECT_EQ(store_refusal_status(InstanceFault::Unsupported).code, 0x0122);
    // Through the exception, as the C-STORE and STOW-RS intake see it.
    EXPECT_EQ(store_status_of(invalid(InstanceFault::IodViolation)).code, 0xA900);
    EXPECT_EQ(store_status_of(invalid(InstanceFault::CannotUnderstand)).code, 0xC000);
    EXPECT_EQ(store_status_of(invalid(InstanceFault::Unsupported)).code, 0x0122);
    // InvalidArgument alone (not a typed intake fault) keeps its 0xC000.
    EXPECT_EQ(store_status_of(Error(ErrorCode::InvalidArgument, "x")).code, 0xC000);
    EXPECT_EQ(store_status_of(Error(ErrorCode::ResourceExhausted, "x")).code, 0xA700);
    // A storage that refuses writes for now (read-only, index busy): the sender may retry later.
    EXPECT_EQ(store_status_of(Error(ErrorCode::Unavailable, "x")).code, 0xA700);
    EXPECT_EQ(query_failure_status(ErrorCode::Unavailable).code, 0xA700);
    EXPECT_EQ(store_status_of(std::runtime_error("x")).code, 0x0110);
    // Other content under a stored SOP Instance UID: the Failure "Duplicate SOP Instance" (PS3.7 C.5.8),
    // for C-STORE and as the STOW-RS Failure Reason alike.
    EXPECT_EQ(store_status_of(Error(ErrorCode::Conflict, "x")).code, 0x0111);
    EXPECT_FALSE(is_dimse_success(0x0111));
    EXPECT_FALSE(is_dimse_warning(0x0111));
}

TEST(DimseStatus, AnInvalidInstanceIsAnErrorNamingTheAttributeFirst) {
    const InvalidInstance e = invalid(InstanceFault::IodViolation);
    EXPECT_EQ(e.code(), ErrorCode::InvalidArgument);
    EXPECT_STREQ(e.what(), "Rows (0028,0010): 0 is below 1");
    EXPECT_EQ(invalid(InstanceFault::CannotUnderstand).code(), ErrorCode::CorruptData);
    EXPECT_EQ(invalid(InstanceFault::Unsupported).code(), ErrorCode::Unsupported);
}

}  // namespace
}  // namespace scalestain
