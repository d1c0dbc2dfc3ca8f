// StorageFaults: which errors are storage faults, the backoff of the jobs that meet them, and what /readyz
// says while one lasts.
#include "service/jobs/storage_faults.hpp"

#include <gtest/gtest.h>

#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

using namespace std::chrono_literals;

TEST(StorageFaults, AreTheStorageRefusingOrFullNotTheJobsOwnErrors) {
    EXPECT_TRUE(is_storage_fault(Error(ErrorCode::Unavailable, "read-only")));
    EXPECT_TRUE(is_storage_fault(Error(ErrorCode::ResourceExhausted, "disk full")));
    for (ErrorCode code : {ErrorCode::Io, ErrorCode::CorruptData, ErrorCode::Unsupported, ErrorCode::NotFound,
                           ErrorCode::InvalidArgument, ErrorCode::Internal, ErrorCode::Conflict})
        EXPECT_FALSE(is_storage_fault(Error(code, "x"))) << to_string(code);
    EXPECT_FALSE(is_storage_fault(std::runtime_error("x")));
}

TEST(StorageFaults, ErrnoOfAFailedWriteIsClassifiedOnce) {
    EXPECT_EQ(errno_code(ENOSPC), ErrorCode::ResourceExhausted);
    EXPECT_EQ(errno_code(EDQUOT), ErrorCode::ResourceExhausted);
    EXPECT_EQ(errno_code(EFBIG), ErrorCode::ResourceExhausted);
    EXPECT_EQ(errno_code(EACCES), ErrorCode::Unavailable);
    EXPECT_EQ(errno_code(EPERM), ErrorCode::Unavailable);
    EXPECT_EQ(errno_code(EROFS), ErrorCode::Unavailable);
    EXPECT_EQ(errno_code(ENOENT), ErrorCode::NotFound);
    EXPECT_EQ(errno_code(EIO), ErrorCode::Io);
}

TEST(StorageFaults, BackOffExponentiallyUpToTheMaximumAndClearOnSuccess) {
    StorageFaults faults({5s, 30s});
    EXPECT_FALSE(faults.active());
    EXPECT_EQ(faults.unready_reason(), "");
    const WallTime t = from_index_time(1'700'000'000'000);  // 2023-11-14T22:13:20Z
    EXPECT_EQ(faults.record("cannot write x: Read-only file system", t), 5s);
    EXPECT_EQ(faults.record("cannot write x: Read-only file system", t + 5s), 10s);
    EXPECT_EQ(faults.record("sqlite: database or disk is full", t + 15s), 20s);
    EXPECT_EQ(faults.record("sqlite: database or disk is full", t + 35s), 30s);
    EXPECT_EQ(faults.record("sqlite: database or disk is full", t + 65s), 30s);
    EXPECT_TRUE(faults.active());
    // The latest reason, since the first fault.
    EXPECT_EQ(faults.unready_reason(),
              "storage fault: sqlite: database or disk is full since 2023-11-14T22:13:20Z (met 5 times)");
    EXPECT_TRUE(faults.clear());
    EXPECT_FALSE(faults.clear());
    EXPECT_EQ(faults.unready_reason(), "");
    EXPECT_EQ(faults.record("again", t + 1h), 5s);  // a new fault starts the backoff again
}

}  // namespace
}  // namespace scalestain
