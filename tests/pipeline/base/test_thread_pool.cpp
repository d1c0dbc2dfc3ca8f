// parallel_for runs every index exactly once at any pool size, really runs on several threads, rethrows
// the first exception, stays usable afterwards, and tolerates nested and concurrent callers. A started
// (background) loop runs on the workers while the caller works, and its wait() completes and rethrows.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <mutex>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "pipeline/base/thread_pool.hpp"

namespace scalestain {
namespace {

TEST(ThreadPool, DefaultSizeIsHardwareConcurrency) {
    ThreadPool pool;
    EXPECT_EQ(pool.size(), std::max(1u, std::thread::hardware_concurrency()));
    EXPECT_EQ(ThreadPool(3).size(), 3u);
    EXPECT_EQ(ThreadPool(1).size(), 1u);
}

TEST(ThreadPool, RunsEveryIndexExactlyOnce) {
    for (unsigned threads : {1u, 2u, 4u, 7u}) {
        ThreadPool pool(threads);
        for (std::size_t n : {0u, 1u, 2u, 3u, 5u, 100u, 1000u}) {
            std::vector<std::atomic<int>> hits(n);
            pool.parallel_for(n, [&](std::size_t i) { hits[i].fetch_add(1); });
            for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(hits[i].load(), 1) << threads << " threads, n=" << n;
        }
    }
}

TEST(ThreadPool, SpreadsWorkOverItsThreads) {
    ThreadPool pool(4);
    std::mutex mutex;
    std::set<std::thread::id> ids;
    std::atomic<int> arrived{0};
    // Each call waits until all four have started, which only happens if four threads run them.
    pool.parallel_for(4, [&](std::size_t) {
        {
            std::lock_guard lock(mutex);
            ids.insert(std::this_thread::get_id());
        }
        arrived.fetch_add(1);
        while (arrived.load() < 4) std::this_thread::yield();
    });
    EXPECT_EQ(ids.size(), 4u);
}

TEST(ThreadPool, RethrowsTheExceptionAndStaysUsable) {
    for (unsigned threads : {1u, 3u}) {
        ThreadPool pool(threads);
        EXPECT_THROW(pool.parallel_for(50,
                                       [](std::size_t i) {
                                           if (i == 7) throw std::runtime_error("index 7");
                                       }),
                     std::runtime_error);
        std::atomic<int> sum{0};
        pool.parallel_for(10, [&](std::size_t i) { sum.fetch_add(int(i)); });
        EXPECT_EQ(sum.load(), 45);
    }
}

TEST(ThreadPool, RethrowsOneOfSeveralExceptions) {
    ThreadPool pool(4);
    try {
        pool.parallel_for(100, [](std::size_t i) { throw std::runtime_error("index " + std::to_string(i)); });
        FAIL() << "expected an exception";
    } catch (const std::runtime_error& e) {
        EXPECT_EQ(std::string(e.what()).rfind("index ", 0), 0u);
    }
}

TEST(ThreadPool, NestedCallsRunInline) {
    ThreadPool pool(3);
    std::vector<std::atomic<int>> hits(5 * 6);
    pool.parallel_for(
        5, [&](std::size_t i) { pool.parallel_for(6, [&](std::size_t j) { hits[i * 6 + j].fetch_add(1); }); });
    for (auto& h : hits) EXPECT_EQ(h.load(), 1);
}

TEST(ThreadPool, ConcurrentCallersAreServedOneAfterAnother) {
    ThreadPool pool(3);
    std::atomic<long> total{0};
    std::vector<std::thread> callers;
    for (int c = 0; c < 4; ++c)
        callers.emplace_back([&] {
            for (int round = 0; round < 50; ++round)
                pool.parallel_for(20, [&](std::size_t i) { total.fetch_add(long(i)); });
        });
    for (auto& t : callers) t.join();
    EXPECT_EQ(total.load(), 4L * 50 * 190);
}

TEST(ThreadPoolBackground, RunsEveryIndexOnceAlongsideTheCallersOwnLoops) {
    for (unsigned threads : {1u, 2u, 4u}) {
        ThreadPool pool(threads);
        for (std::size_t n : {0u, 1u, 3u, 200u}) {
            std::vector<std::atomic<int>> hits(n);
            ThreadPool::Background background = pool.start(n, [&](std::size_t i) { hits[i].fetch_add(1); });
            EXPECT_TRUE(background.running());
            // The caller's own loop meanwhile runs inline, every index once, on the calling thread.
            const std::thread::id caller = std::this_thread::get_id();
            std::vector<int> own(50, 0);
            bool all_on_caller = true;
            pool.parallel_for(own.size(), [&](std::size_t i) {
                ++own[i];
                all_on_caller = all_on_caller && std::this_thread::get_id() == caller;
            });
            EXPECT_TRUE(all_on_caller);
            EXPECT_TRUE(std::all_of(own.begin(), own.end(), [](int v) { return v == 1; }));
            background.wait();
            EXPECT_FALSE(background.running());
            for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(hits[i].load(), 1) << threads << " threads, n=" << n;
        }
    }
}

// The workers take the started loop without the caller: it can go on with other work.
TEST(ThreadPoolBackground, WorkersRunItWhileTheCallerDoesSomethingElse) {
    ThreadPool pool(2);
    std::atomic<int> done{0};
    ThreadPool::Background background = pool.start(4, [&](std::size_t) { done.fetch_add(1); });
    // Only the worker can make progress here; without it this loop would never end.
    while (done.load() < 4) std::this_thread::yield();
    background.wait();
    EXPECT_EQ(done.load(), 4);
}

TEST(ThreadPoolBackground, WaitRethrowsAndThePoolStaysUsable) {
    for (unsigned threads : {1u, 3u}) {
        ThreadPool pool(threads);
        ThreadPool::Background background = pool.start(40, [](std::size_t i) {
            if (i == 5) throw std::runtime_error("index 5");
        });
        EXPECT_THROW(background.wait(), std::runtime_error);
        std::atomic<int> count{0};
        pool.parallel_for(10, [&](std::size_t) { count.fetch_add(1); });
        EXPECT_EQ(count.load(), 10);
        // The destructor waits too, and drops the error.
        {
            ThreadPool::Background dropped = pool.start(10, [](std::size_t) { throw std::runtime_error("dropped"); });
        }
        pool.parallel_for(10, [&](std::size_t) { count.fetch_add(1); });
        EXPECT_EQ(count.load(), 20);
    }
}

}  // namespace
}  // namespace scalestain
