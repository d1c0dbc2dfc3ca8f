// The writing of an HttpResponse::stream body (http_server.hpp), private to service/http: the header the
// session prepared, then each piece of the producer as one chunk of chunked transfer coding, asked for only
// once the previous one is written. Memory holds one piece whatever the answer's size, and the write
// timeout applies to each piece, so a slow reader is cut when it stalls, not for a long answer.
#pragma once

#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <chrono>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "service/common/log.hpp"

namespace scalestain {

template <class Stream>
class StreamedResponse final : public std::enable_shared_from_this<StreamedResponse<Stream>> {
public:
    using Done = std::function<void(boost::beast::error_code)>;

    // Writes `header` (its Content-Length dropped; chunked set when `chunked`, else the body ends with the
    // connection, for HTTP/1.0 clients) and the producer's pieces over `stream`,
    // `lowest` being its TCP layer (for the timeout), then calls `done`: with no error once the last chunk
    // is written, with one when a write fails, a piece throws or `stopping` says so before a piece (the
    // answer is then cut off; the caller closes the connection). The producer is released as soon as it
    // has returned its last piece.
    static void start(Stream& stream, boost::beast::tcp_stream& lowest, std::chrono::milliseconds timeout,
                      boost::beast::http::response_header<> header, bool chunked, std::function<std::string()> producer,
                      std::function<bool()> stopping, Done done) {
        auto self = std::shared_ptr<StreamedResponse>(new StreamedResponse(stream, lowest, timeout, std::move(header),
                                                                           chunked, std::move(producer),
                                                                           std::move(stopping), std::move(done)));
        self->next();
    }

private:
    StreamedResponse(Stream& stream, boost::beast::tcp_stream& lowest, std::chrono::milliseconds timeout,
                     boost::beast::http::response_header<> header, bool chunked, std::function<std::string()> producer,
                     std::function<bool()> stopping, Done done)
        : stream_(stream),
          lowest_(lowest),
          timeout_(timeout),
          res_(std::move(header)),
          producer_(std::move(producer)),
          stopping_(std::move(stopping)),
          done_(std::move(done)) {
        res_.erase(boost::beast::http::field::content_length);
        res_.chunked(chunked);
        serializer_.emplace(res_);
    }

    void next() {
        // A stopping server cuts a long answer off at its next piece: each piece has its own timeout, so a
        // client reading slowly but steadily would otherwise hold the stop up without bound.
        if (stopping_()) {
            producer_ = nullptr;
            return done_(boost::asio::error::operation_aborted);
        }
        try {
            piece_ = producer_();
        } catch (const std::exception& e) {
            log_warn("http_stream_failed", {{"error", e.what()}});
            producer_ = nullptr;
            return done_(boost::system::errc::make_error_code(boost::system::errc::io_error));
        }
        auto& body = res_.body();
        if (piece_.empty()) {
            producer_ = nullptr;  // what it holds (a concurrency slot, an open file) is free before the end is sent
            body.data = nullptr;
            body.size = 0;
            body.more = false;
        } else {
            body.data = piece_.data();
            body.size = piece_.size();
            body.more = true;
        }
        lowest_.expires_after(timeout_);
        boost::beast::http::async_write(
            stream_, *serializer_,
            [self = this->shared_from_this()](boost::beast::error_code ec, std::size_t) { self->on_write(ec); });
    }

    void on_write(boost::beast::error_code ec) {
        // need_buffer: the piece is written and the serializer waits for the next.
        if (ec == boost::beast::http::error::need_buffer) ec = {};
        if (ec || serializer_->is_done()) return done_(ec);
        next();
    }

    Stream& stream_;
    boost::beast::tcp_stream& lowest_;
    std::chrono::milliseconds timeout_;
    boost::beast::http::response<boost::beast::http::buffer_body> res_;
    std::optional<boost::beast::http::response_serializer<boost::beast::http::buffer_body>> serializer_;
    std::function<std::string()> producer_;
    std::function<bool()> stopping_;
    std::string piece_;  // the piece being written
    Done done_;
};

}  // namespace scalestain
