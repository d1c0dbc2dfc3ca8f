// Concurrent stores of different objects under one SOP Instance UID: however they interleave, exactly one
// object wins the UID, the file in place is the one whose hash the index holds, every other object is a
// Conflict kept once under conflicts/, and nothing is left in tmp/. No timing: the threads start together
// at a barrier and the checks look only at outcomes, files and rows.
#include <gtest/gtest.h>

#include <barrier>
#include <filesystem>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "pipeline/base/sha256.hpp"
#include "service/store/instance_catalog.hpp"
#include "service/store/instance_store.hpp"
#include "index_backends_support.hpp"
#include "store_test_support.hpp"

namespace scalestain {
namespace {

namespace fs = std::filesystem;
using test::TempDir;

constexpr int kSenders = 4;  // different objects under each UID
constexpr int kRepeats = 3;  // times each sender sends its object
constexpr int kRounds = 12;  // UIDs raced for

// Hashes, not bytes, in the comparisons: a failure prints 64 digits, not 20 KB.
std::string sha_of_file(const std::string& path) { return to_hex(sha256(test::read_bytes(path))); }

struct Attempt {
    int sender = 0;
    StoreOutcome outcome = StoreOutcome::Stored;
    std::string path;
};

// Races kSenders threads, each storing its own object kRepeats times under one SOP Instance UID per round,
// through `stores` (sender i uses stores[i % size]); then checks every round's invariants.
void race_and_check(const IndexLocation& index, const std::vector<InstanceStore*>& stores) {
    const std::string& root = index.storage_root;
    for (int round = 0; round < kRounds; ++round) {
        const InstanceMeta meta = test::make_meta("1.2", "1.2.1", "1.2.1." + std::to_string(round + 1));
        std::vector<std::string> objects;
        for (int s = 0; s < kSenders; ++s)
            objects.push_back(test::instance_bytes(meta, 20000, unsigned(round * 10 + s)));

        std::mutex mutex;
        std::vector<Attempt> attempts;
        std::vector<std::string> errors;
        std::barrier start(kSenders);
        std::vector<std::thread> threads;
        for (int s = 0; s < kSenders; ++s) {
            threads.emplace_back([&, s] {
                InstanceStore& store = *stores[std::size_t(s) % stores.size()];
                start.arrive_and_wait();
                for (int r = 0; r < kRepeats; ++r) {
                    const std::string temp = store.new_temp_path();
                    test::write_bytes(temp, objects[std::size_t(s)]);
                    try {
                        const StoreResult result = store.store(temp, meta);
                        std::lock_guard lock(mutex);
                        attempts.push_back({s, result.outcome, result.path});
                    } catch (const std::exception& e) {
                        std::lock_guard lock(mutex);
                        errors.push_back(e.what());
                    }
                }
            });
        }
        for (std::thread& t : threads) t.join();

        SCOPED_TRACE("round " + std::to_string(round));
        EXPECT_TRUE(errors.empty()) << errors.size() << " stores failed, the first: " << errors.front();
        int winner = -1, stored = 0;
        for (const Attempt& a : attempts)
            if (a.outcome == StoreOutcome::Stored) ++stored, winner = a.sender;
        ASSERT_EQ(stored, 1) << "exactly one object wins the UID";
        for (const Attempt& a : attempts) {
            if (a.sender == winner)
                EXPECT_NE(a.outcome, StoreOutcome::Conflict) << "the winner's repeats are duplicates";
            else EXPECT_EQ(a.outcome, StoreOutcome::Conflict) << "sender " << a.sender << " lost and is told so";
        }

        InstanceCatalog catalog(index);
        const auto row = catalog.find_instance(meta.sop_instance_uid);
        ASSERT_TRUE(row);
        const std::string winning = objects[std::size_t(winner)];
        EXPECT_EQ(row->sha256, to_hex(sha256(winning)));
        // The file in place is the winner's: the index and the disk agree.
        EXPECT_EQ(sha_of_file(row->path), row->sha256);
        // Every losing object kept once, whole, where its Conflict said.
        for (const Attempt& a : attempts) {
            if (a.outcome == StoreOutcome::Conflict) {
                EXPECT_EQ(sha_of_file(a.path), to_hex(sha256(objects[std::size_t(a.sender)])));
            }
        }
    }
    InstanceCatalog catalog(index);
    EXPECT_EQ(catalog.instances_of_series("1.2.1").size(), std::size_t(kRounds));
    EXPECT_EQ(catalog.conflict_count(), std::int64_t(kRounds * (kSenders - 1)));
    EXPECT_TRUE(fs::is_empty(fs::path(root) / "tmp"));
}

class InstanceStoreConcurrencyTest : public test::IndexBackendTest {};
SCALESTAIN_ON_BOTH_BACKENDS(InstanceStoreConcurrencyTest);

TEST_P(InstanceStoreConcurrencyTest, OneObjectWinsEachUidAndItsFileIsTheIndexedOne) {
    InstanceStore store(index());
    race_and_check(index(), {&store});
}

// Two stores on one index (as two connections, or processes, holding it would be): the winner is decided
// by the index, not by a mutex of one of them, so neither renames its file over the other's.
TEST_P(InstanceStoreConcurrencyTest, TwoConnectionsToOneIndexNeverReplaceEachOthersFile) {
    InstanceStore first(index());
    InstanceStore second(index());
    race_and_check(index(), {&first, &second});
}

}  // namespace
}  // namespace scalestain
