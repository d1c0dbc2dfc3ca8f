#include "service/dicomweb/detail/pushed_pieces.hpp"

#include <condition_variable>
#include <exception>
#include <memory>
#include <mutex>
#include <thread>
#include <utility>

namespace scalestain::dicomweb {
namespace {

// What the producer's thread and the reader share.
struct Pipe {
    std::mutex mutex;
    std::condition_variable changed;
    std::string pushed;  // not pulled yet
    bool done = false;
    bool cancelled = false;
    std::exception_ptr failure;
};

struct Cancelled {};  // thrown by the sink of a cancelled producer, never past its thread

// Owns the producer's thread: cancels and joins it when the last copy of the pieces goes.
struct Producer {
    std::shared_ptr<Pipe> pipe = std::make_shared<Pipe>();
    std::function<void(const PushSink&)> produce;
    std::thread thread;

    ~Producer() {
        {
            std::lock_guard lock(pipe->mutex);
            pipe->cancelled = true;
        }
        pipe->changed.notify_all();
        if (thread.joinable()) thread.join();
    }

    void start() {
        thread = std::thread([pipe = pipe, produce = std::move(produce)] {
            std::exception_ptr failure;
            try {
                produce([&pipe](std::string_view bytes) {
                    std::unique_lock lock(pipe->mutex);
                    pipe->changed.wait(lock, [&] { return pipe->cancelled || pipe->pushed.size() < kPushedAhead; });
                    if (pipe->cancelled) throw Cancelled{};
                    pipe->pushed.append(bytes);
                    pipe->changed.notify_all();
                });
            } catch (const Cancelled&) {
            } catch (...) {
                failure = std::current_exception();
            }
            std::lock_guard lock(pipe->mutex);
            pipe->failure = failure;
            pipe->done = true;
            pipe->changed.notify_all();
        });
    }
};

}  // namespace

std::function<std::string()> pushed_pieces(std::function<void(const PushSink&)> produce) {
    auto producer = std::make_shared<Producer>();
    producer->produce = std::move(produce);
    return [producer]() -> std::string {
        // One pull at a time (HttpResponse::stream): only the reader starts the thread.
        if (!producer->thread.joinable()) producer->start();
        Pipe& pipe = *producer->pipe;
        std::unique_lock lock(pipe.mutex);
        pipe.changed.wait(lock, [&] { return !pipe.pushed.empty() || pipe.done; });
        if (!pipe.pushed.empty()) {
            std::string out = std::exchange(pipe.pushed, std::string());
            pipe.changed.notify_all();
            return out;
        }
        if (pipe.failure) std::rethrow_exception(std::exchange(pipe.failure, nullptr));
        return std::string();
    };
}

}  // namespace scalestain::dicomweb
