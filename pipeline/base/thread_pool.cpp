#include "pipeline/base/thread_pool.hpp"

#include <algorithm>
#include <string>
#include <system_error>

#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {
// The pool whose loop the current thread is running, to detect nested parallel_for calls.
thread_local const ThreadPool* running_pool = nullptr;
// The pool whose started loop the current thread has not finished yet: its parallel_for calls run inline.
thread_local const ThreadPool* background_pool = nullptr;

struct RunningPoolScope {
    const ThreadPool* previous;
    explicit RunningPoolScope(const ThreadPool* pool) : previous(running_pool) { running_pool = pool; }
    ~RunningPoolScope() { running_pool = previous; }
};
}  // namespace

ThreadPool::ThreadPool(unsigned threads) {
    if (threads == 0) threads = std::max(1u, std::thread::hardware_concurrency());
    try {
        workers_.reserve(threads - 1);
        for (unsigned i = 1; i < threads; ++i) workers_.emplace_back([this] { worker_loop(); });
    } catch (const std::system_error& e) {
        {
            std::lock_guard lock(mutex_);
            stopping_ = true;
        }
        wake_.notify_all();
        for (auto& w : workers_) w.join();
        throw Error(ErrorCode::ResourceExhausted,
                    "cannot start " + std::to_string(threads) + " pool threads: " + e.what());
    }
}

ThreadPool::~ThreadPool() {
    {
        std::lock_guard lock(mutex_);
        stopping_ = true;
    }
    wake_.notify_all();
    for (auto& w : workers_) w.join();
}

void ThreadPool::parallel_for(std::size_t n, const std::function<void(std::size_t)>& fn) {
    if (n == 0) return;
    if (workers_.empty() || n == 1 || running_pool == this || background_pool == this) {
        for (std::size_t i = 0; i < n; ++i) fn(i);
        return;
    }
    std::lock_guard call_lock(call_mutex_);
    publish(&fn, n);
    const std::exception_ptr error = join_loop();
    if (error) std::rethrow_exception(error);
}

void ThreadPool::publish(const std::function<void(std::size_t)>* fn, std::size_t n) {
    {
        std::lock_guard lock(mutex_);
        fn_ = fn;
        count_ = n;
        next_ = 0;
        error_ = nullptr;
        loop_open_ = true;
        ++generation_;
    }
    if (!workers_.empty() && n > 0) wake_.notify_all();
}

std::exception_ptr ThreadPool::join_loop() {
    run_indices();
    std::unique_lock lock(mutex_);
    // Every index is claimed; close the loop so late-waking workers do not touch fn after we return.
    loop_open_ = false;
    idle_.wait(lock, [this] { return busy_ == 0; });
    fn_ = nullptr;
    return std::exchange(error_, nullptr);
}

ThreadPool::Background ThreadPool::start(std::size_t n, std::function<void(std::size_t)> fn) {
    if (background_pool == this || running_pool == this)
        throw Error(ErrorCode::Internal, "a thread pool loop was started while another runs on this thread");
    background_call_ = std::unique_lock(call_mutex_);
    background_fn_ = std::move(fn);
    publish(&background_fn_, n);
    background_pool = this;
    return Background(this);
}

std::exception_ptr ThreadPool::finish_background() {
    background_pool = nullptr;
    const std::exception_ptr error = join_loop();
    background_fn_ = nullptr;
    background_call_.unlock();
    return error;
}

ThreadPool::Background::~Background() {
    if (pool_) pool_->finish_background();  // the error is dropped: a destructor must not throw
}

ThreadPool::Background& ThreadPool::Background::operator=(Background&& other) noexcept {
    if (this != &other) {
        if (pool_) pool_->finish_background();
        pool_ = std::exchange(other.pool_, nullptr);
    }
    return *this;
}

void ThreadPool::Background::wait() {
    if (!pool_) return;
    const std::exception_ptr error = std::exchange(pool_, nullptr)->finish_background();
    if (error) std::rethrow_exception(error);
}

void ThreadPool::run_indices() {
    RunningPoolScope scope(this);
    std::unique_lock lock(mutex_);
    while (next_ < count_) {
        const std::size_t i = next_++;
        const auto* fn = fn_;
        lock.unlock();
        try {
            (*fn)(i);
        } catch (...) {
            lock.lock();
            if (!error_) error_ = std::current_exception();
            next_ = count_;  // skip the indices nobody has started
            continue;
        }
        lock.lock();
    }
}

void ThreadPool::worker_loop() {
    std::size_t seen = 0;
    std::unique_lock lock(mutex_);
    for (;;) {
        wake_.wait(lock, [&] { return stopping_ || (generation_ != seen && loop_open_); });
        if (stopping_) return;
        seen = generation_;
        ++busy_;
        lock.unlock();
        run_indices();
        lock.lock();
        if (--busy_ == 0) idle_.notify_all();
    }
}

}  // namespace scalestain
