#include "service/forward/outbox.hpp"

#include <gtest/gtest.h>

#include "index_backends_support.hpp"
#include "pipeline/base/error.hpp"
#include "service/store/instance_store.hpp"
#include "store_test_support.hpp"

namespace scalestain {
namespace {

using namespace std::chrono_literals;

const WallTime t0 = from_index_time(1'700'000'000'000);

OutboxPolicy policy(int max_attempts = 0) {
    OutboxPolicy p;
    p.retry_initial = 10s;
    p.retry_max = 60s;
    p.max_attempts = max_attempts;
    p.lease = 120s;
    return p;
}

class OutboxTest : public test::IndexBackendTest {
protected:
    void SetUp() override {
        store_ = std::make_unique<InstanceStore>(index());
        for (const char* sop : {"1.1", "1.2"}) {
            const InstanceMeta meta = test::make_meta("9", "9.1", sop);
            const std::string temp = store_->new_temp_path();
            test::write_bytes(temp, test::instance_bytes(meta, 100, 1));
            store_->store(temp, meta);
        }
    }
    std::unique_ptr<InstanceStore> store_;
};
SCALESTAIN_ON_BOTH_BACKENDS(OutboxTest);

TEST(OutboxRetryDelay, DoublesFromInitialAndCapsAtMax) {
    const OutboxPolicy p = policy();
    EXPECT_EQ(retry_delay(p, 1), 10s);
    EXPECT_EQ(retry_delay(p, 2), 20s);
    EXPECT_EQ(retry_delay(p, 3), 40s);
    EXPECT_EQ(retry_delay(p, 4), 60s);
    EXPECT_EQ(retry_delay(p, 1000), 60s);
}

TEST_P(OutboxTest, RejectsABadPolicy) {
    OutboxPolicy p = policy();
    p.retry_max = 5s;
    EXPECT_THROW(Outbox(index(), p), Error);
}

TEST_P(OutboxTest, EnqueueIsIdempotentPerPendingPairAndNeedsAStoredInstance) {
    Outbox outbox(index(), policy());
    const std::int64_t a = outbox.enqueue("1.1", "PACS", t0);
    EXPECT_EQ(outbox.enqueue("1.1", "PACS", t0 + 5s), a);
    const std::int64_t b = outbox.enqueue("1.1", "ARCHIVE", t0);
    EXPECT_NE(a, b);
    EXPECT_EQ(outbox.depth(), 2);
    EXPECT_EQ(test::code_of([&] { outbox.enqueue("7.7", "PACS", t0); }), ErrorCode::NotFound);
    const OutboxEntry entry = outbox.get(a);
    EXPECT_EQ(entry.state, OutboxState::Pending);
    EXPECT_EQ(entry.path, dir / "instances/9/9.1/1.1.dcm");
    EXPECT_EQ(entry.next_attempt_at, t0);
}

TEST_P(OutboxTest, RecipientsAreTheDestinationsThatHoldOrMayHoldAnInstanceAndWithdrawForgetsThem) {
    Outbox outbox(index(), policy(1));
    outbox.enqueue("1.1", "QUEUED", t0 + 100s);  // not due yet, never handed out: nothing reached it
    const std::int64_t sent = outbox.enqueue("1.1", "SENT", t0);
    const std::int64_t failed = outbox.enqueue("1.1", "FAILED", t0);
    const std::int64_t leased = outbox.enqueue("1.2", "LEASED", t0 + 1s);
    for (const OutboxEntry& e : outbox.due(t0, 10)) {
        if (e.id == sent) outbox.mark_sent(e.id, t0);
        if (e.id == failed) outbox.mark_failed(e.id, "no context", t0, true);
    }
    ASSERT_EQ(outbox.due(t0 + 1s, 10).size(), 1u);  // the LEASED entry, now at a sender
    ASSERT_EQ(outbox.get(leased).state, OutboxState::Pending);
    EXPECT_EQ(outbox.recipients({"1.1"}), (std::vector<std::string>{"SENT"}));
    EXPECT_EQ(outbox.recipients({"1.1", "1.2"}), (std::vector<std::string>{"LEASED", "SENT"}));
    EXPECT_EQ(outbox.withdraw({"1.1", "7.7"}), 3u);
    EXPECT_TRUE(outbox.recipients({"1.1"}).empty());
    EXPECT_EQ(outbox.depth(), 1);  // 1.2's entry stays
}

TEST_P(OutboxTest, DueLeasesEntriesSoTheyAreHandedOutOnce) {
    Outbox outbox(index(), policy());
    const std::int64_t a = outbox.enqueue("1.1", "PACS", t0);
    const std::int64_t b = outbox.enqueue("1.2", "PACS", t0 + 1s);
    EXPECT_TRUE(outbox.due(t0 - 1s, 10).empty());
    auto first = outbox.due(t0 + 1s, 1);
    ASSERT_EQ(first.size(), 1u);
    EXPECT_EQ(first[0].id, a);  // oldest due first
    auto second = outbox.due(t0 + 1s, 10);
    ASSERT_EQ(second.size(), 1u);
    EXPECT_EQ(second[0].id, b);
    EXPECT_TRUE(outbox.due(t0 + 100s, 10).empty());
    // A sender that never reports back: the lease ends and the entries are due again.
    EXPECT_EQ(outbox.due(t0 + 122s, 10).size(), 2u);
}

TEST_P(OutboxTest, FailuresBackOffUntilSentAndSentIsFinal) {
    Outbox outbox(index(), policy());
    const std::int64_t id = outbox.enqueue("1.1", "PACS", t0);
    ASSERT_EQ(outbox.due(t0, 10).size(), 1u);
    OutboxEntry e = outbox.mark_failed(id, "association rejected", t0);
    EXPECT_EQ(e.state, OutboxState::Pending);
    EXPECT_EQ(e.attempts, 1);
    EXPECT_EQ(e.last_error, "association rejected");
    EXPECT_EQ(e.next_attempt_at, t0 + 10s);
    EXPECT_TRUE(outbox.due(t0 + 9s, 10).empty());
    ASSERT_EQ(outbox.due(t0 + 10s, 10).size(), 1u);
    e = outbox.mark_failed(id, "timeout", t0 + 10s);
    EXPECT_EQ(e.next_attempt_at, t0 + 30s);
    e = outbox.mark_failed(id, "timeout", t0 + 30s);
    EXPECT_EQ(e.next_attempt_at, t0 + 70s);
    e = outbox.mark_failed(id, "timeout", t0 + 70s);
    EXPECT_EQ(e.next_attempt_at, t0 + 130s);  // capped at 60 s
    outbox.mark_sent(id, t0 + 130s);
    EXPECT_EQ(outbox.get(id).state, OutboxState::Sent);
    EXPECT_EQ(outbox.depth(), 0);
    EXPECT_TRUE(outbox.due(t0 + 1000s, 10).empty());
    EXPECT_THROW(outbox.mark_sent(id, t0), Error);
    EXPECT_THROW(outbox.mark_failed(id, "x", t0), Error);
    // Sent once, the pair can be queued again (a re-send asked for later).
    EXPECT_NE(outbox.enqueue("1.1", "PACS", t0), id);
}

TEST_P(OutboxTest, GivesUpAfterMaxAttempts) {
    Outbox outbox(index(), policy(2));
    const std::int64_t id = outbox.enqueue("1.1", "PACS", t0);
    EXPECT_EQ(outbox.mark_failed(id, "refused", t0).state, OutboxState::Pending);
    const OutboxEntry e = outbox.mark_failed(id, "refused again", t0 + 10s);
    EXPECT_EQ(e.state, OutboxState::Failed);
    EXPECT_EQ(e.attempts, 2);
    EXPECT_EQ(outbox.depth(), 0);
    EXPECT_TRUE(outbox.due(t0 + 1000s, 10).empty());
}

TEST_P(OutboxTest, APermanentFailureEndsTheEntryAtOnce) {
    Outbox outbox(index(), policy());  // would retry forever otherwise
    const std::int64_t id = outbox.enqueue("1.1", "PACS", t0);
    const OutboxEntry e = outbox.mark_failed(id, "PACS accepted no presentation context", t0, true);
    EXPECT_EQ(e.state, OutboxState::Failed);
    EXPECT_EQ(e.attempts, 1);
    EXPECT_EQ(e.last_error, "PACS accepted no presentation context");
    EXPECT_EQ(outbox.depth(), 0);
    EXPECT_TRUE(outbox.due(t0 + 1000s, 10).empty());
}

TEST_P(OutboxTest, DeliveriesCountTheEntriesOfSeriesByDestinationAndState) {
    Outbox outbox(index(), policy());
    EXPECT_TRUE(outbox.deliveries({"9.1"}).empty());
    const std::int64_t a = outbox.enqueue("1.1", "PACS", t0);
    const std::int64_t b = outbox.enqueue("1.2", "PACS", t0);
    outbox.enqueue("1.1", "ARCHIVE", t0);
    outbox.mark_sent(a, t0);
    outbox.mark_failed(b, "no context", t0, true);
    const std::vector<DeliverySummary> got = outbox.deliveries({"9.1", "unknown"});
    ASSERT_EQ(got.size(), 2u);
    EXPECT_EQ(got[0], (DeliverySummary{"ARCHIVE", 1, 0, 0, ""}));
    EXPECT_EQ(got[1], (DeliverySummary{"PACS", 0, 1, 1, "no context"}));
    EXPECT_TRUE(outbox.deliveries({"unknown"}).empty());
}

TEST_P(OutboxTest, UnknownIdIsNotFound) {
    Outbox outbox(index(), policy());
    EXPECT_EQ(test::code_of([&] { outbox.mark_sent(42, t0); }), ErrorCode::NotFound);
}

TEST_P(OutboxTest, NothingIsDroppedAcrossARestart) {
    std::int64_t leased = 0, backing_off = 0, fresh = 0;
    {
        Outbox outbox(index(), policy());
        leased = outbox.enqueue("1.1", "PACS", t0);
        backing_off = outbox.enqueue("1.2", "PACS", t0);
        fresh = outbox.enqueue("1.1", "ARCHIVE", t0 + 1s);
        ASSERT_EQ(outbox.due(t0, 2).size(), 2u);  // leased and backing_off handed out
        outbox.mark_failed(backing_off, "refused", t0);
        // The process dies here with `leased` still handed out.
    }
    Outbox outbox(index(), policy());
    EXPECT_EQ(outbox.depth(), 3);
    EXPECT_EQ(outbox.recover_at_startup(), 1u);
    auto due = outbox.due(t0 + 1s, 10);
    ASSERT_EQ(due.size(), 2u);
    EXPECT_EQ(due[0].id, leased);
    EXPECT_EQ(due[1].id, fresh);
    auto later = outbox.due(t0 + 10s, 10);
    ASSERT_EQ(later.size(), 1u);
    EXPECT_EQ(later[0].id, backing_off);
    EXPECT_EQ(later[0].attempts, 1);
}

}  // namespace
}  // namespace scalestain
