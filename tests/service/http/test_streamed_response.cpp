// Streamed answers (HttpResponse::stream) through real sockets: the pieces arrive in order as chunked
// transfer coding, HEAD gets the header without producing anything, keep-alive goes on after a streamed
// answer, what the producer holds is released once the answer is sent, and a piece that throws cuts the
// answer off instead of sending a wrong one.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>

#include "service/http/http_server.hpp"

using namespace scalestain;
namespace beast = boost::beast;
namespace http = boost::beast::http;
namespace net = boost::asio;
using tcp = net::ip::tcp;

namespace {

// The pieces "piece-0" .. "piece-{n-1}" of `size` bytes each (the label then padding), counting the calls.
std::function<std::string()> pieces(int n, std::size_t size, std::shared_ptr<std::atomic<int>> calls,
                                    int throw_at = -1) {
    auto next = std::make_shared<int>(0);
    return [=]() -> std::string {
        ++*calls;
        if (*next == throw_at) throw std::runtime_error("frame unreadable");
        if (*next >= n) return {};
        std::string piece = "piece-" + std::to_string((*next)++);
        piece.resize(std::max(size, piece.size()), '.');
        return piece;
    };
}

std::string expected(int n, std::size_t size) {
    std::string out;
    for (int i = 0; i < n; ++i) {
        std::string piece = "piece-" + std::to_string(i);
        piece.resize(std::max(size, piece.size()), '.');
        out += piece;
    }
    return out;
}

struct Fixture {
    std::shared_ptr<std::atomic<int>> calls = std::make_shared<std::atomic<int>>(0);
    std::weak_ptr<int> held;  // what the last producer captured
    std::unique_ptr<HttpServer> server;

    Fixture() {
        HttpRouter router;
        router.add("GET", "/stream/{n}/{size}", [this](const HttpRequest& r) {
            HttpResponse response;
            response.content_type = "application/octet-stream";
            auto token = std::make_shared<int>(1);
            held = token;
            const int throw_at = r.query == "fail" ? 2 : -1;
            response.stream = [token, next = pieces(std::stoi(r.params.at("n")), std::stoul(r.params.at("size")), calls,
                                                    throw_at)] { return next(); };
            return response;
        });
        router.add("GET", "/plain", [](const HttpRequest&) { return HttpResponse::text(200, "plain"); });
        HttpServerOptions options;
        options.port = 0;
        server = std::make_unique<HttpServer>(std::move(router), options);
        server->start();
    }
};

class Connection {
public:
    explicit Connection(unsigned short port) : stream_(ioc_) {
        stream_.connect(tcp::endpoint(net::ip::make_address("127.0.0.1"), port));
    }

    http::response<http::string_body> send(http::verb method, const std::string& target, beast::error_code& ec,
                                           unsigned version = 11) {
        http::request<http::empty_body> req{method, target, version};
        req.set(http::field::host, "127.0.0.1");
        http::write(stream_, req);
        http::response_parser<http::string_body> parser;
        parser.body_limit(1ull << 30);
        if (method == http::verb::head) parser.skip(true);
        http::read(stream_, buffer_, parser, ec);
        return parser.release();
    }

    http::response<http::string_body> send(http::verb method, const std::string& target) {
        beast::error_code ec;
        auto res = send(method, target, ec);
        EXPECT_FALSE(ec) << ec.message();
        return res;
    }

private:
    net::io_context ioc_;
    beast::tcp_stream stream_;
    beast::flat_buffer buffer_;
};

TEST(StreamedResponse, PiecesArriveChunkedAndTheConnectionStaysOpen) {
    Fixture f;
    Connection c(f.server->port());
    const auto res = c.send(http::verb::get, "/stream/5/1000");
    EXPECT_EQ(res.result_int(), 200u);
    EXPECT_TRUE(res.chunked());
    EXPECT_EQ(res.count(http::field::content_length), 0u);
    EXPECT_EQ(res.body(), expected(5, 1000));
    EXPECT_TRUE(res.keep_alive());
    EXPECT_EQ(f.calls->load(), 6);  // five pieces and the end
    EXPECT_TRUE(f.held.expired());  // the producer is gone once the answer is sent
    // Keep-alive: the same connection serves the next requests, streamed or not.
    EXPECT_EQ(c.send(http::verb::get, "/plain").body(), "plain");
    EXPECT_EQ(c.send(http::verb::get, "/stream/2/3").body(), expected(2, 3));
}

TEST(StreamedResponse, AnHttp10ClientGetsThePiecesUnchunkedUntilTheConnectionCloses) {
    Fixture f;
    Connection c(f.server->port());
    beast::error_code ec;
    const auto res = c.send(http::verb::get, "/stream/5/1000", ec, 10);  // HTTP/1.0 knows no chunked coding
    EXPECT_FALSE(ec) << ec.message();
    EXPECT_EQ(res.result_int(), 200u);
    EXPECT_FALSE(res.chunked());
    EXPECT_EQ(res.count(http::field::transfer_encoding), 0u);
    EXPECT_EQ(res.count(http::field::content_length), 0u);
    EXPECT_FALSE(res.keep_alive());  // the body's end is the connection's
    EXPECT_EQ(res.body(), expected(5, 1000));
}

TEST(StreamedResponse, ALargeAnswerArrivesWhole) {
    Fixture f;
    Connection c(f.server->port());
    const auto res = c.send(http::verb::get, "/stream/40/1048576");  // 40 MiB in 1 MiB pieces
    EXPECT_EQ(res.body().size(), 40u << 20);
    EXPECT_EQ(res.body(), expected(40, 1048576));
}

TEST(StreamedResponse, HeadGetsTheHeaderAndNothingIsProduced) {
    Fixture f;
    Connection c(f.server->port());
    const auto head = c.send(http::verb::head, "/stream/5/10");
    EXPECT_EQ(head.result_int(), 200u);
    EXPECT_EQ(head[http::field::content_type], "application/octet-stream");
    EXPECT_EQ(f.calls->load(), 0);
    EXPECT_TRUE(head.keep_alive());
    EXPECT_EQ(c.send(http::verb::get, "/plain").body(), "plain");  // the connection goes on
    EXPECT_TRUE(f.held.expired());
}

TEST(StreamedResponse, APieceThatThrowsCutsTheAnswerOff) {
    Fixture f;
    Connection c(f.server->port());
    beast::error_code ec;
    c.send(http::verb::get, "/stream/5/10?fail", ec);
    // Two pieces were sent, then the connection closed without the last chunk: never a complete wrong body.
    EXPECT_TRUE(ec == http::error::partial_message || ec == net::error::eof || ec == net::error::connection_reset)
        << ec.message();
    EXPECT_TRUE(f.held.expired());
    // The server goes on serving other connections.
    Connection other(f.server->port());
    EXPECT_EQ(other.send(http::verb::get, "/plain").body(), "plain");
}

// An answer that would never end (or a client reading it slowly for ever) does not hold the stop up: the
// stop cuts it off at its next piece.
TEST(StreamedResponse, StopCutsAStreamedAnswerOffAtItsNextPiece) {
    auto calls = std::make_shared<std::atomic<int>>(0);
    HttpRouter router;
    router.add("GET", "/endless", [calls](const HttpRequest&) {
        HttpResponse response;
        response.stream = [calls] {
            ++*calls;
            return std::string(65536, 'x');
        };
        return response;
    });
    HttpServerOptions options;
    options.port = 0;
    HttpServer server(std::move(router), options);
    server.start();
    Connection c(server.port());
    beast::error_code ec;
    std::thread reader([&] { c.send(http::verb::get, "/endless", ec); });  // reads until the answer ends
    while (calls->load() < 3) std::this_thread::yield();
    server.stop();
    reader.join();
    EXPECT_TRUE(ec == http::error::partial_message || ec == net::error::eof || ec == net::error::connection_reset)
        << ec.message();
}

TEST(StreamedResponse, WholeBodyJoinsTheBodyAndThePieces) {
    HttpResponse r;
    r.body = "head:";
    auto calls = std::make_shared<std::atomic<int>>(0);
    r.stream = pieces(3, 2, calls);
    EXPECT_EQ(whole_body(r), "head:" + expected(3, 2));
    EXPECT_FALSE(r.stream);
}

}  // namespace
