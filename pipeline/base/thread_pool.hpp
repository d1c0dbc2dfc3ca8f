// A fixed set of worker threads for data-parallel loops over the pixels of a strip.
#pragma once

#include <condition_variable>
#include <cstddef>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

namespace scalestain {

class ThreadPool {
public:
    // threads == 0 means std::thread::hardware_concurrency() (1 when that is unknown). The calling thread
    // of parallel_for takes part in the work, so the pool starts threads - 1 workers: a pool of 1 runs
    // everything inline on the caller. Throws Error(ResourceExhausted) if a thread cannot be started.
    explicit ThreadPool(unsigned threads = 0);
    // Stops and joins the workers. Must not run while a parallel_for is in progress.
    ~ThreadPool();
    ThreadPool(const ThreadPool&) = delete;
    ThreadPool& operator=(const ThreadPool&) = delete;

    // Number of threads that run a parallel_for's work, the caller included (>= 1).
    unsigned size() const noexcept { return unsigned(workers_.size()) + 1; }

    // Calls fn(i) once for every i in [0, n), spread over the pool's threads in no particular order, and
    // returns when all calls have finished. If calls throw, the remaining unstarted indices are skipped and
    // the first exception is rethrown here. Thread-safe: concurrent callers are served one after another;
    // a call from inside fn (nested) runs its loop inline on the calling thread.
    void parallel_for(std::size_t n, const std::function<void(std::size_t)>& fn);

    // A loop started by start(): its indices run on the workers while the starting thread does other work.
    // wait() (or the destructor) runs on the caller the indices no worker has claimed and returns once every
    // call has finished; wait() rethrows the first exception, the destructor drops it.
    class Background {
    public:
        Background() = default;
        ~Background();
        Background(Background&& other) noexcept : pool_(std::exchange(other.pool_, nullptr)) {}
        Background& operator=(Background&& other) noexcept;
        Background(const Background&) = delete;
        Background& operator=(const Background&) = delete;

        bool running() const noexcept { return pool_ != nullptr; }
        void wait();

    private:
        friend class ThreadPool;
        explicit Background(ThreadPool* pool) : pool_(pool) {}
        ThreadPool* pool_ = nullptr;
    };

    // Starts fn(i) for every i in [0, n) on the workers and returns at once, so that the caller overlaps its
    // own serial work with the loop (a strip's gate and subsampling with the decoding of the next one). Until
    // the Background finishes, the starting thread's parallel_for calls run inline (the workers are busy with
    // the loop) and other threads' calls wait; it must be finished on the thread that started it. A pool of
    // one runs the whole loop in wait().
    Background start(std::size_t n, std::function<void(std::size_t)> fn);

private:
    // Makes fn the current loop of n indices and wakes the workers (the caller holds call_mutex_).
    void publish(const std::function<void(std::size_t)>* fn, std::size_t n);
    // Runs the current loop's unclaimed indices on the caller, waits for the workers, closes the loop and
    // returns its first exception.
    std::exception_ptr join_loop();
    // join_loop for the started loop, then releases call_mutex_.
    std::exception_ptr finish_background();
    void worker_loop();
    // Claims and runs indices of the current loop until none are left.
    void run_indices();

    std::vector<std::thread> workers_;
    std::mutex call_mutex_;  // one parallel_for at a time

    std::mutex mutex_;
    std::condition_variable wake_;  // a loop was published, or the pool stops
    std::condition_variable idle_;  // a worker left the current loop
    bool stopping_ = false;
    std::size_t generation_ = 0;  // incremented for every published loop
    bool loop_open_ = false;      // workers may still join the current loop
    unsigned busy_ = 0;           // workers inside the current loop

    // The current loop; written under mutex_ before it is published.
    const std::function<void(std::size_t)>* fn_ = nullptr;
    std::size_t count_ = 0;
    std::size_t next_ = 0;      // next unclaimed index, under mutex_
    std::exception_ptr error_;  // first exception, under mutex_

    std::function<void(std::size_t)> background_fn_;  // the started loop's, while a Background runs
    std::unique_lock<std::mutex> background_call_;    // call_mutex_, held from start() to its finish
};

}  // namespace scalestain
