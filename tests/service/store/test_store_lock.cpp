// StoreLock: one process per storage root, the holder's PID in the refusal, released at the end; and the
// owner named in temp file names, which recovery respects.
#include "service/store/store_lock.hpp"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "pipeline/base/error.hpp"
#include "service/store/instance_store.hpp"
#include "index_backends_support.hpp"
#include "store_test_support.hpp"

namespace scalestain {
namespace {

namespace fs = std::filesystem;
using test::TempDir;

std::string read_text(const std::string& path) {
    std::ifstream in(path);
    return std::string(std::istreambuf_iterator<char>(in), {});
}

TEST(StoreLock, IsExclusiveNamesItsHolderAndIsReleasedAtTheEnd) {
    TempDir dir;
    const std::string root = dir / "storage";  // created by the lock
    std::optional<StoreLock> first(std::in_place, root);
    EXPECT_EQ(first->path(), root + "/scalestaind.lock");
    EXPECT_EQ(read_text(first->path()), std::to_string(::getpid()) + "\n");

    // flock is per open file: a second lock on the same root conflicts even within one process.
    {
        const test::ThrownError e = test::error_of([&] { StoreLock second(root); });
        EXPECT_EQ(e.code, ErrorCode::Unavailable);
        EXPECT_EQ(e.message, "storage " + root + " is in use by process " + std::to_string(::getpid()) +
                                 " (lock file " + root + "/scalestaind.lock)");
    }
    first.reset();
    StoreLock again(root);  // the file left behind does not block
    EXPECT_EQ(read_text(again.path()), std::to_string(::getpid()) + "\n");
}

TEST(StoreLock, AProcessThatEndsReleasesItWhateverItsEnd) {
    TempDir dir;
    const std::string root = dir / "storage";
    int ready[2];
    ASSERT_EQ(::pipe(ready), 0);
    const pid_t child = ::fork();
    if (child == 0) {
        StoreLock held(root);
        (void)!::write(ready[1], "x", 1);
        ::pause();
        ::_exit(0);
    }
    char c;
    ASSERT_EQ(::read(ready[0], &c, 1), 1);
    {
        const test::ThrownError e = test::error_of([&] { StoreLock blocked(root); });
        EXPECT_NE(e.message.find("in use by process " + std::to_string(child)), std::string::npos) << e.message;
    }
    ::kill(child, SIGKILL);
    ::waitpid(child, nullptr, 0);
    StoreLock mine(root);
    EXPECT_EQ(read_text(mine.path()), std::to_string(::getpid()) + "\n");
}

TEST(StoreLock, TempNamesCarryTheirWritersPid) {
    EXPECT_EQ(owner_pid_of_temp_name("incoming-4242-1700000000000-3.part"), 4242);
    EXPECT_EQ(owner_pid_of_temp_name("http-body-77-123456-0.part"), 77);
    EXPECT_EQ(owner_pid_of_temp_name("job-99-12"), 99);
    EXPECT_EQ(owner_pid_of_temp_name("leftover.part"), 0);
    EXPECT_EQ(owner_pid_of_temp_name("x.123"), 0);
    EXPECT_EQ(owner_pid_of_temp_name(""), 0);
}

// Recovery deletes what dead writers left in tmp/, and leaves the files of a writer that still runs.
class StoreLockTest : public test::IndexBackendTest {};
SCALESTAIN_ON_BOTH_BACKENDS(StoreLockTest);

TEST_P(StoreLockTest, RecoveryRemovesOnlyTempFilesWhoseWriterIsGone) {
    const std::string root = dir / "storage";
    InstanceStore store(index(root));
    const pid_t alive = ::fork();
    if (alive == 0) {
        ::pause();
        ::_exit(0);
    }
    const pid_t dead = ::fork();
    if (dead == 0) ::_exit(0);
    ::waitpid(dead, nullptr, 0);
    const fs::path tmp = fs::path(root) / "tmp";
    const std::string live_file = "incoming-" + std::to_string(alive) + "-1-0.part";
    const std::string live_job = "job-" + std::to_string(alive) + "-7";
    test::write_bytes((tmp / live_file).string(), "being received");
    fs::create_directories(tmp / live_job / "sub");
    test::write_bytes((tmp / live_job / "sub" / "a.dcm").string(), "being converted");
    test::write_bytes((tmp / ("incoming-" + std::to_string(dead) + "-1-0.part")).string(), "x");
    test::write_bytes((tmp / ("http-body-" + std::to_string(::getpid()) + "-1-0.part")).string(), "x");
    test::write_bytes((tmp / "unnamed.part").string(), "x");

    const RecoveryReport report = store.recover(test::fake_header_reader);
    ::kill(alive, SIGKILL);
    ::waitpid(alive, nullptr, 0);
    // This process's own PID before it wrote anything is a previous process's that had the same PID.
    EXPECT_EQ(report.temp_files_removed, 3u);
    EXPECT_TRUE(fs::exists(tmp / live_file));
    EXPECT_TRUE(fs::exists(tmp / live_job / "sub" / "a.dcm"));

    EXPECT_EQ(store.recover(test::fake_header_reader).temp_files_removed, 2u);  // their writer is gone now
}

}  // namespace
}  // namespace scalestain
