// The pyramid builder's sink that feeds a DerivedSeriesWriter: tiles are encoded on `encoders` threads of
// their own and written, in the order the builder emitted them, by one more thread, so that encoding (most
// of a derived series' cost with JPEG 2000) runs on every core alongside decoding and deconvolution of the
// next strip. The output is byte-identical at any thread count: each frame's bytes depend on its tile
// only, and the writer sees the frames in builder order. The queue is bounded (kMaxQueued tiles, raw and
// encoded), so memory stays at a few tiles however far the builder runs ahead.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <exception>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

#include "dicom/write/derived_series_writer.hpp"
#include "pipeline/pyramid_builder.hpp"

namespace scalestain {

class WriterSink final : public TileSink {
public:
    // Builder levels below `first_level` are dropped; level L is written as the writer's L - first_level.
    // `spec` is the writer's (for its encoders); `encoders` >= 1.
    WriterSink(DerivedSeriesWriter& writer, const DerivedSeriesSpec& spec, int first_level, unsigned encoders);
    ~WriterSink() override;
    WriterSink(const WriterSink&) = delete;
    WriterSink& operator=(const WriterSink&) = delete;

    // Queues a copy of the tile; blocks while the queue is full. Rethrows an encoder's or the writer's error.
    void write_tile(const PyramidTile& tile) override;

    // Waits until every queued tile is written; rethrows the first encoder's or writer's error, if any.
    void drain();

    std::uint64_t tiles = 0;

private:
    static constexpr std::size_t kMaxQueued = 64;
    static constexpr std::size_t kWakeBatch = 8;  // tiles queued and not taken that wake an encoder
    struct Item {
        int level;
        GrayImage pixels;
        EncodedTile encoded;
        bool ready = false;  // encoded
    };

    void encode_loop(DerivedTileEncoder& encoder);
    void write_loop();
    void fail(std::exception_ptr error);  // with mutex_ held

    DerivedSeriesWriter& writer_;
    const int first_level_;
    std::mutex mutex_;
    std::condition_variable work_;      // an item to encode, or stopping_
    std::condition_variable encoded_;   // the front item is ready, or stopping_
    std::condition_variable space_;     // room in the queue, or the queue drained, or a failure
    std::deque<Item> queue_;            // references to elements stay valid across push_back and pop_front
    std::uint64_t front_sequence_ = 0;  // sequence number of queue_.front()
    std::uint64_t next_to_encode_ = 0;  // sequence number of the first item no encoder has taken
    bool writing_ = false;              // the writer thread holds an item taken off the queue
    int space_waiters_ = 0;             // threads in space_.wait: the writer wakes them only if there are
    bool stopping_ = false;
    std::exception_ptr failure_;
    std::vector<DerivedTileEncoder> encoders_;
    std::vector<std::thread> threads_;  // last: started once the members above exist
};

// Hands every tile to each of its sinks in turn (the WSI series' and the Parametric Map's writers).
class FanOutSink final : public TileSink {
public:
    explicit FanOutSink(std::vector<TileSink*> sinks) : sinks_(std::move(sinks)) {}
    void write_tile(const PyramidTile& tile) override {
        for (TileSink* sink : sinks_) sink->write_tile(tile);
    }

private:
    std::vector<TileSink*> sinks_;
};

}  // namespace scalestain
