// A pushing producer (the instance transcoder) read by a pulling server: bounded lead, failures passed on,
// and a producer stopped when its reader goes away.
#include "service/dicomweb/detail/pushed_pieces.hpp"

#include <gtest/gtest.h>

#include <atomic>

#include "pipeline/base/error.hpp"

namespace scalestain::dicomweb {
namespace {

constexpr std::size_t kPush = 64 * 1024;

TEST(PushedPieces, TheBytesArriveInOrderWithTheProducerABoundedWayAhead) {
    std::atomic<bool> started{false};
    std::atomic<std::size_t> pushed{0};
    auto pieces = pushed_pieces([&](const PushSink& sink) {
        started = true;
        for (int i = 0; i < 80; ++i) {
            sink(std::string(kPush, char('a' + i % 26)));
            pushed += kPush;
        }
    });
    EXPECT_FALSE(started);  // nothing is made before the first pull
    std::string body;
    for (std::string piece = pieces(); !piece.empty(); piece = pieces()) {
        EXPECT_LE(piece.size(), kPushedAhead + kPush);
        // The producer never gets further than its lead past what was pulled.
        EXPECT_LE(pushed.load(), body.size() + piece.size() + kPushedAhead + kPush);
        body += piece;
    }
    ASSERT_EQ(body.size(), 80 * kPush);
    for (int i = 0; i < 80; ++i) EXPECT_EQ(body[std::size_t(i) * kPush], char('a' + i % 26)) << i;
    EXPECT_TRUE(pieces().empty());
}

TEST(PushedPieces, AFailureIsThrownAfterWhatWasPushedBeforeIt) {
    auto pieces = pushed_pieces([](const PushSink& sink) {
        sink("header");
        throw Error(ErrorCode::CorruptData, "frame 3 does not decode");
    });
    std::string body;
    try {
        for (std::string piece = pieces(); !piece.empty(); piece = pieces()) body += piece;
        ADD_FAILURE() << "no failure";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ErrorCode::CorruptData);
    }
    EXPECT_EQ(body, "header");
}

TEST(PushedPieces, AReaderGoneAwayStopsTheProducer) {
    std::atomic<bool> stopped{false};
    {
        auto pieces = pushed_pieces([&](const PushSink& sink) {
            try {
                for (;;) sink(std::string(kPush, 'x'));  // endless without a reader that stops it
            } catch (...) {
                stopped = true;
                throw;
            }
        });
        EXPECT_FALSE(pieces().empty());
    }  // the destructor cancels the producer and waits for its thread
    EXPECT_TRUE(stopped);
    // Never pulled: no thread was started, nothing to stop.
    bool ran = false;
    {
        auto unused = pushed_pieces([&](const PushSink&) { ran = true; });
    }
    EXPECT_FALSE(ran);
}

}  // namespace
}  // namespace scalestain::dicomweb
