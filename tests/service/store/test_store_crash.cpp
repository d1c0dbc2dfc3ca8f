// Kills a storing process with SIGKILL at a random moment and checks the promise made to senders: every
// instance whose store() returned success is, after restart and recovery, present, indexed and intact.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <random>
#include <set>

#include "pipeline/base/sha256.hpp"
#include "service/store/instance_catalog.hpp"
#include "service/store/instance_store.hpp"
#include "index_backends_support.hpp"
#include "store_test_support.hpp"

namespace scalestain {
namespace {

InstanceMeta meta_of(int i) { return test::make_meta("1.2", "1.2.1", "1.2.1." + std::to_string(i)); }

std::string bytes_of(int i) {
    return test::instance_bytes(meta_of(i), 1000 + std::size_t(i) * 7919 % 60000, unsigned(i));
}

// Child: stores instances 1, 2, 3... and reports each UID on `fd` once store() has returned.
[[noreturn]] void store_forever(const IndexLocation& index, int fd) {
    try {
        InstanceStore store(index);
        for (int i = 1;; ++i) {
            const std::string temp = store.new_temp_path();
            test::write_bytes(temp, bytes_of(i));
            store.store(temp, meta_of(i));
            const std::string line = std::to_string(i) + "\n";
            if (::write(fd, line.data(), line.size()) != ssize_t(line.size())) ::_exit(3);
        }
    } catch (...) {
        ::_exit(2);
    }
}

std::vector<int> read_acknowledged(int fd, std::size_t at_least, std::string& pending) {
    std::vector<int> ids;
    char buffer[4096];
    while (ids.size() < at_least) {
        const ssize_t n = ::read(fd, buffer, sizeof buffer);
        if (n <= 0) break;
        pending.append(buffer, std::size_t(n));
        for (std::size_t nl; (nl = pending.find('\n')) != std::string::npos; pending.erase(0, nl + 1)) {
            ids.push_back(std::stoi(pending.substr(0, nl)));
        }
    }
    return ids;
}

class StoreCrashTest : public test::IndexBackendTest {};
SCALESTAIN_ON_BOTH_BACKENDS(StoreCrashTest);

TEST_P(StoreCrashTest, EveryAcknowledgedInstanceSurvivesSigkill) {
    const unsigned seed = std::random_device{}();
    SCOPED_TRACE("seed " + std::to_string(seed));
    std::mt19937 rng(seed);
    for (int round = 0; round < 3; ++round) {
        test::TempDir dir;
        const IndexLocation where = fresh_index(dir.path());
        int fds[2];
        ASSERT_EQ(::pipe(fds), 0);
        const pid_t child = ::fork();
        ASSERT_GE(child, 0);
        if (child == 0) {
            ::close(fds[0]);
            store_forever(where, fds[1]);
        }
        ::close(fds[1]);

        // Let it store a random number of instances, then kill it a random moment later.
        std::string pending;
        std::vector<int> acknowledged =
            read_acknowledged(fds[0], std::uniform_int_distribution<std::size_t>(3, 30)(rng), pending);
        ::usleep(std::uniform_int_distribution<useconds_t>(0, 20000)(rng));
        ::kill(child, SIGKILL);
        int status = 0;
        ::waitpid(child, &status, 0);
        ASSERT_TRUE(WIFSIGNALED(status)) << "the storing process ended on its own, status " << status;
        // Lines written before the kill are acknowledged too.
        for (int id : read_acknowledged(fds[0], SIZE_MAX, pending)) acknowledged.push_back(id);
        ::close(fds[0]);
        ASSERT_FALSE(acknowledged.empty());

        InstanceStore store(where);
        const RecoveryReport report = store.recover(test::fake_header_reader);
        EXPECT_TRUE(report.missing.empty());
        EXPECT_TRUE(report.unindexable.empty());
        InstanceCatalog catalog(where);
        for (int id : acknowledged) {
            const auto found = catalog.find_instance(meta_of(id).sop_instance_uid);
            ASSERT_TRUE(found) << "acknowledged instance " << id << " is lost (round " << round << ")";
            const std::string expected = bytes_of(id);
            EXPECT_EQ(found->sha256, to_hex(sha256(expected))) << id;
            EXPECT_EQ(test::read_bytes(found->path), expected) << id;
        }
        // Nothing half-stored remains: every indexed instance is one the child fully wrote.
        for (const StoredInstance& s : catalog.instances_of_series("1.2.1")) {
            const int id = std::stoi(s.meta.sop_instance_uid.substr(6));
            EXPECT_EQ(test::read_bytes(s.path), bytes_of(id)) << id;
        }
        EXPECT_TRUE(std::filesystem::is_empty(dir / "tmp"));
    }
}

}  // namespace
}  // namespace scalestain
