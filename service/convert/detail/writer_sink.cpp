#include "service/convert/detail/writer_sink.hpp"

#include <utility>

namespace scalestain {

WriterSink::WriterSink(DerivedSeriesWriter& writer, const DerivedSeriesSpec& spec, int first_level, unsigned encoders)
    : writer_(writer), first_level_(first_level) {
    encoders_.reserve(encoders < 1 ? 1 : encoders);
    for (unsigned i = 0; i < (encoders < 1 ? 1 : encoders); ++i) encoders_.emplace_back(spec);
    try {
        for (DerivedTileEncoder& encoder : encoders_) threads_.emplace_back([this, &encoder] { encode_loop(encoder); });
        threads_.emplace_back([this] { write_loop(); });
    } catch (...) {
        {
            const std::lock_guard lock(mutex_);
            stopping_ = true;
        }
        work_.notify_all();
        encoded_.notify_all();
        for (std::thread& t : threads_) t.join();
        throw;
    }
}

WriterSink::~WriterSink() {
    {
        const std::lock_guard lock(mutex_);
        stopping_ = true;
    }
    work_.notify_all();
    encoded_.notify_all();
    for (std::thread& t : threads_)
        if (t.joinable()) t.join();
}

void WriterSink::write_tile(const PyramidTile& tile) {
    if (tile.level < first_level_) return;
    GrayImage copy(tile.pixels.width(), tile.pixels.height());
    copy_pixels<std::uint8_t>(tile.pixels, copy.view());
    std::unique_lock lock(mutex_);
    if (queue_.size() >= kMaxQueued && !failure_) {
        ++space_waiters_;
        space_.wait(lock, [this] { return queue_.size() < kMaxQueued || failure_; });
        --space_waiters_;
    }
    if (failure_) std::rethrow_exception(failure_);
    queue_.push_back({tile.level - first_level_, std::move(copy), {}, false});
    ++tiles;
    // Encoders are woken a batch at a time: one woken per tile preempted the threads decoding the slide on
    // every tile (three context switches per tile, with the writer). An awake encoder takes every tile
    // queued before it sleeps again; drain() wakes them for the last ones.
    if (front_sequence_ + queue_.size() - next_to_encode_ >= kWakeBatch) work_.notify_one();
}

void WriterSink::drain() {
    std::unique_lock lock(mutex_);
    work_.notify_all();
    ++space_waiters_;
    space_.wait(lock, [this] { return (queue_.empty() && !writing_) || failure_; });
    --space_waiters_;
    if (failure_) std::rethrow_exception(failure_);
}

void WriterSink::fail(std::exception_ptr error) {
    if (!failure_) failure_ = std::move(error);
    // Nothing more is written after a failure; whatever an encoder still holds is dropped when it returns.
    space_.notify_all();
    encoded_.notify_all();
}

void WriterSink::encode_loop(DerivedTileEncoder& encoder) {
    std::unique_lock lock(mutex_);
    for (;;) {
        work_.wait(lock,
                   [this] { return stopping_ || (!failure_ && next_to_encode_ < front_sequence_ + queue_.size()); });
        if (stopping_) return;
        Item& item = queue_[std::size_t(next_to_encode_ - front_sequence_)];
        ++next_to_encode_;
        lock.unlock();
        std::exception_ptr error;
        try {
            encoder.encode(item.pixels.view(), item.encoded);
        } catch (...) {
            error = std::current_exception();
        }
        lock.lock();
        if (error) {
            fail(error);
            continue;
        }
        item.ready = true;
        // Only the front tile lets the writer go on; it writes every ready tile behind it without waiting.
        if (&item == &queue_.front()) encoded_.notify_one();
    }
}

void WriterSink::write_loop() {
    std::unique_lock lock(mutex_);
    for (;;) {
        encoded_.wait(lock, [this] { return stopping_ || (!failure_ && !queue_.empty() && queue_.front().ready); });
        if (stopping_) return;
        Item item = std::move(queue_.front());
        queue_.pop_front();
        ++front_sequence_;
        writing_ = true;
        lock.unlock();
        std::exception_ptr error;
        try {
            writer_.add_encoded_tile(item.level, item.encoded);
        } catch (...) {
            error = std::current_exception();
        }
        lock.lock();
        writing_ = false;
        if (error) fail(error);
        if (space_waiters_ > 0) space_.notify_all();
    }
}

}  // namespace scalestain
