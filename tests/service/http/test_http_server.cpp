// The HTTP server through real sockets with a Beast client: routing, statuses of throwing handlers,
// size limits, keep-alive, concurrency, the health routes, stopping with a client connected, and requests
// refused from their header (ambiguous framing, Host) written as raw bytes.
#include <gtest/gtest.h>

#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/time.h>

#include <array>
#include <atomic>
#include <csignal>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <future>
#include <string>
#include <thread>
#include <vector>

#include "log_capture.hpp"
#include "pipeline/base/error.hpp"
#include "service/http/health_routes.hpp"
#include "service/http/http_server.hpp"
#include "temp_dir.hpp"
#include "error_code.hpp"

using namespace scalestain;
namespace beast = boost::beast;
namespace http = boost::beast::http;
namespace net = boost::asio;
using tcp = net::ip::tcp;

namespace {

struct Reply {
    int status = 0;
    std::string body;
    std::string content_type;
    std::string allow;
    std::string nosniff;  // X-Content-Type-Options
    bool keep_alive = false;
};

// A blocking client on one connection.
class Client {
public:
    explicit Client(unsigned short port) : stream_(ioc_) {
        stream_.connect(tcp::endpoint(net::ip::make_address("127.0.0.1"), port));
    }

    Reply send(http::verb method, const std::string& target, const std::string& body = {},
               const std::vector<std::pair<std::string, std::string>>& headers = {}) {
        http::request<http::string_body> req{method, target, 11};
        req.set(http::field::host, "127.0.0.1");
        for (const auto& [k, v] : headers) req.set(k, v);
        req.body() = body;
        req.prepare_payload();
        http::write(stream_, req);
        return read();
    }

    Reply read() {
        beast::flat_buffer buffer;
        http::response<http::string_body> res;
        http::read(stream_, buffer, res);
        return Reply{int(res.result_int()),
                     res.body(),
                     std::string(res[http::field::content_type]),
                     std::string(res[http::field::allow]),
                     std::string(res["X-Content-Type-Options"]),
                     res.keep_alive()};
    }

    // Every byte the server sends until it closes the connection. A server that keeps it open is left after
    // 10 s without a byte (and the caller's check of what came then fails), not waited for forever.
    std::string read_until_closed() {
        timeval limit{10, 0};
        ::setsockopt(stream_.socket().native_handle(), SOL_SOCKET, SO_RCVTIMEO, &limit, sizeof limit);
        std::string out;
        std::array<char, 4096> piece;
        while (true) {
            beast::error_code ec;
            const std::size_t n = stream_.socket().read_some(net::buffer(piece), ec);
            out.append(piece.data(), n);
            if (ec) return out;
        }
    }

    void write_raw(const std::string& bytes) { net::write(stream_.socket(), net::buffer(bytes)); }

    // True when the server closed the connection (the next read sees end of stream).
    bool closed_by_server() {
        char c;
        beast::error_code ec;
        stream_.socket().read_some(net::buffer(&c, 1), ec);
        return ec == net::error::eof || ec == net::error::connection_reset;
    }

private:
    net::io_context ioc_;
    beast::tcp_stream stream_;
};

Reply get(unsigned short port, const std::string& target) { return Client(port).send(http::verb::get, target); }

// The responses in `bytes`, one after the other; a trailing part that is no whole response fails the test.
std::vector<http::response<http::string_body>> responses_in(std::string_view bytes) {
    std::vector<http::response<http::string_body>> out;
    while (!bytes.empty()) {
        http::response_parser<http::string_body> parser;
        parser.eager(true);
        beast::error_code ec;
        const std::size_t used = parser.put(net::buffer(bytes.data(), bytes.size()), ec);
        if (ec || !parser.is_done()) {
            ADD_FAILURE() << "not a whole response: " << bytes;
            break;
        }
        out.push_back(parser.release());
        bytes.remove_prefix(used);
    }
    return out;
}

HttpRouter test_router() {
    HttpRouter router;
    router.add("GET", "/hello", [](const HttpRequest&) { return HttpResponse::text(200, "hello"); });
    router.add("GET", "/jobs/{id}", [](const HttpRequest& r) {
        return HttpResponse::json(200, "{\"id\":\"" + r.params.at("id") + "\",\"query\":\"" + r.query + "\"}");
    });
    router.add("POST", "/echo", [](const HttpRequest& r) { return HttpResponse::text(201, r.body); });
    router.add("GET", "/fail/{code}", [](const HttpRequest& r) -> HttpResponse {
        const std::string c = r.params.at("code");
        if (c == "invalid") throw Error(ErrorCode::InvalidArgument, "bad \"id\"");
        if (c == "missing") throw Error(ErrorCode::NotFound, "no job 9");
        if (c == "unsupported") throw Error(ErrorCode::Unsupported, "grayscale");
        if (c == "full") throw Error(ErrorCode::ResourceExhausted, "queue full");
        if (c == "io") throw Error(ErrorCode::Io, "disk");
        throw std::runtime_error("boom");
    });
    return router;
}

HttpServerOptions small_limits() {
    HttpServerOptions o;
    o.port = 0;
    o.max_body_bytes = 1000;
    o.max_header_bytes = 2000;
    return o;
}

TEST(HttpServer, ServesRoutesOnAnEphemeralPort) {
    HttpServer server(test_router(), small_limits());
    server.start();
    ASSERT_NE(server.port(), 0);
    const Reply hello = get(server.port(), "/hello");
    EXPECT_EQ(hello.status, 200);
    EXPECT_EQ(hello.body, "hello");
    EXPECT_EQ(hello.content_type, "text/plain; charset=utf-8");
    EXPECT_EQ(hello.nosniff, "nosniff");  // on every response the server sends
    const Reply job = get(server.port(), "/jobs/42?verbose=1");
    EXPECT_EQ(job.status, 200);
    EXPECT_EQ(job.body, "{\"id\":\"42\",\"query\":\"verbose=1\"}");
    EXPECT_EQ(job.content_type, "application/json");
}

TEST(HttpServer, UnknownPathsAre404AndWrongMethods405) {
    HttpServer server(test_router(), small_limits());
    server.start();
    const Reply missing = get(server.port(), "/nothing");
    EXPECT_EQ(missing.status, 404);
    EXPECT_EQ(missing.body, "{\"error\":\"not_found\",\"message\":\"no resource at /nothing\"}");
    EXPECT_EQ(get(server.port(), "/jobs").status, 404);
    EXPECT_EQ(get(server.port(), "/jobs/1/2").status, 404);
    const Reply wrong = Client(server.port()).send(http::verb::delete_, "/hello");
    EXPECT_EQ(wrong.status, 405);
    EXPECT_EQ(wrong.allow, "GET");
    EXPECT_EQ(missing.nosniff, "nosniff");
    EXPECT_EQ(wrong.nosniff, "nosniff");
}

TEST(HttpServer, ThrowingHandlersGetTheMappedStatusAndAJsonBody) {
    HttpServer server(test_router(), small_limits());
    server.start();
    const Reply invalid = get(server.port(), "/fail/invalid");
    EXPECT_EQ(invalid.status, 400);
    EXPECT_EQ(invalid.body, "{\"error\":\"invalid_argument\",\"message\":\"bad \\\"id\\\"\"}");
    EXPECT_EQ(invalid.content_type, "application/json");
    EXPECT_EQ(get(server.port(), "/fail/missing").status, 404);
    EXPECT_EQ(get(server.port(), "/fail/unsupported").status, 422);
    EXPECT_EQ(get(server.port(), "/fail/full").status, 503);
    EXPECT_EQ(get(server.port(), "/fail/io").status, 500);
    const Reply other = get(server.port(), "/fail/other");
    EXPECT_EQ(other.status, 500);
    EXPECT_EQ(other.body, "{\"error\":\"internal\",\"message\":\"boom\"}");
}

TEST(HttpServer, BodiesUpToTheLimitPassAndLargerOnesAre413) {
    HttpServer server(test_router(), small_limits());
    server.start();
    const std::string fits(1000, 'x');
    const Reply ok = Client(server.port()).send(http::verb::post, "/echo", fits);
    EXPECT_EQ(ok.status, 201);
    EXPECT_EQ(ok.body, fits);
    // Only the header is sent: the server must answer from the announced length alone.
    Client big(server.port());
    big.write_raw("POST /echo HTTP/1.1\r\nHost: x\r\nContent-Length: 1001\r\n\r\n");
    const Reply too_large = big.read();
    EXPECT_EQ(too_large.status, 413);
    EXPECT_EQ(too_large.body.find("{\"error\":\"payload_too_large\""), 0u) << too_large.body;
    EXPECT_TRUE(big.closed_by_server());
}

TEST(HttpServer, ARouteBodyLimitReplacesTheDefaultForItsRequestsOnly) {
    HttpRouter router = test_router();
    router.add("POST", "/upload/{what}", [](const HttpRequest& r) { return HttpResponse::text(201, r.body); });
    HttpServerOptions options = small_limits();
    options.body_limits.push_back({"POST", "/upload", 5000});
    HttpServer server(std::move(router), options);
    server.start();
    const std::string large(5000, 'y');
    const Reply ok = Client(server.port()).send(http::verb::post, "/upload/slide", large);
    EXPECT_EQ(ok.status, 201);
    EXPECT_EQ(ok.body, large);
    // The default still holds elsewhere, and the route's limit is a limit too.
    EXPECT_EQ(Client(server.port()).send(http::verb::post, "/echo", std::string(1001, 'x')).status, 413);
    Client big(server.port());
    big.write_raw("POST /upload/slide HTTP/1.1\r\nHost: x\r\nContent-Length: 5001\r\n\r\n");
    const Reply too_large = big.read();
    EXPECT_EQ(too_large.status, 413);
    EXPECT_NE(too_large.body.find("5000 bytes"), std::string::npos) << too_large.body;
}

TEST(HttpServer, OversizeHeadersAre431AndGarbageIs400) {
    HttpServer server(test_router(), small_limits());
    server.start();
    const Reply huge = Client(server.port()).send(http::verb::get, "/hello", {}, {{"X-Pad", std::string(3000, 'a')}});
    EXPECT_EQ(huge.status, 431);
    Client garbage(server.port());
    garbage.write_raw("NOT HTTP AT ALL\r\n\r\n");
    EXPECT_EQ(garbage.read().status, 400);
}

TEST(HttpServer, KeepAliveServesSeveralRequestsOnOneConnection) {
    HttpServer server(test_router(), small_limits());
    server.start();
    Client client(server.port());
    for (int i = 0; i < 5; ++i) {
        const Reply r = client.send(http::verb::get, "/jobs/" + std::to_string(i));
        EXPECT_EQ(r.status, 200);
        EXPECT_TRUE(r.keep_alive);
        EXPECT_EQ(r.body, "{\"id\":\"" + std::to_string(i) + "\",\"query\":\"\"}");
    }
}

TEST(HttpServer, ConcurrentClientsAreAllAnswered) {
    HttpServer server(test_router(), small_limits());
    server.start();
    std::atomic<int> ok{0};
    std::vector<std::thread> clients;
    for (int t = 0; t < 8; ++t)
        clients.emplace_back([&, t] {
            Client client(server.port());
            for (int i = 0; i < 25; ++i) {
                const std::string id = std::to_string(t * 100 + i);
                const Reply r = client.send(http::verb::get, "/jobs/" + id);
                if (r.status == 200 && r.body == "{\"id\":\"" + id + "\",\"query\":\"\"}") ++ok;
            }
        });
    for (auto& c : clients) c.join();
    EXPECT_EQ(ok.load(), 200);
}

TEST(HttpServer, StopClosesIdleConnectionsAndRefusesNewOnes) {
    auto server = std::make_unique<HttpServer>(test_router(), small_limits());
    server->start();
    const auto port = server->port();
    Client idle(port);
    EXPECT_EQ(idle.send(http::verb::get, "/hello").status, 200);
    server->stop();
    EXPECT_TRUE(idle.closed_by_server());
    EXPECT_THROW(Client{port}, boost::system::system_error);
    server->stop();  // idempotent
}

TEST(HttpServer, StopLetsARequestBeingHandledFinish) {
    std::promise<void> entered, release;
    auto released = release.get_future().share();
    HttpRouter router;
    router.add("GET", "/slow", [&](const HttpRequest&) {
        entered.set_value();
        released.wait();
        return HttpResponse::text(200, "done");
    });
    HttpServer server(std::move(router), small_limits());
    server.start();
    Client client(server.port());
    std::future<Reply> reply = std::async(std::launch::async, [&] { return client.send(http::verb::get, "/slow"); });
    entered.get_future().wait();
    std::thread stopper([&] { server.stop(); });
    release.set_value();
    stopper.join();
    const Reply r = reply.get();
    EXPECT_EQ(r.status, 200);
    EXPECT_EQ(r.body, "done");
    EXPECT_TRUE(client.closed_by_server());
}

TEST(HttpServer, BindFailuresNameTheAddress) {
    HttpServer first(test_router(), small_limits());
    first.start();
    HttpServerOptions same = small_limits();
    same.port = first.port();
    HttpServer second(test_router(), same);
    {
        const test::ThrownError e = test::error_of([&] { second.start(); });
        EXPECT_EQ(e.code, ErrorCode::Io);
        EXPECT_NE(e.message.find("127.0.0.1:" + std::to_string(first.port())), std::string::npos) << e.message;
    }
    HttpServerOptions bad = small_limits();
    bad.bind = "not-an-address";
    HttpServer third(test_router(), bad);
    EXPECT_THROW(third.start(), Error);
}

TEST(HealthRoutes, ReadyzListsFailingChecksAndMetricsRenders) {
    MetricsRegistry metrics;
    metrics.counter("demo_total", "Demo").inc(4);
    ReadinessChecks readiness;
    std::atomic<bool> storage_ok{false};
    readiness.add("storage", [&] { return storage_ok ? std::string() : std::string("no \"disk\""); });
    readiness.add("always", [] { return std::string(); });
    readiness.add("throws", [&]() -> std::string {
        if (storage_ok) return {};
        throw std::runtime_error("probe failed");
    });
    HttpRouter router;
    add_health_routes(router, readiness, metrics);
    HttpServer server(std::move(router), small_limits());
    server.start();

    const Reply health = get(server.port(), "/healthz");
    EXPECT_EQ(health.status, 200);
    EXPECT_EQ(health.body, "ok\n");
    const Reply unready = get(server.port(), "/readyz");
    EXPECT_EQ(unready.status, 503);
    EXPECT_EQ(unready.body,
              "{\"ready\":false,\"failing\":[{\"check\":\"storage\",\"reason\":\"no \\\"disk\\\"\"},"
              "{\"check\":\"throws\",\"reason\":\"probe failed\"}]}");
    storage_ok = true;
    const Reply ready = get(server.port(), "/readyz");
    EXPECT_EQ(ready.status, 200);
    EXPECT_EQ(ready.body, "{\"ready\":true,\"failing\":[]}");
    const Reply m = get(server.port(), "/metrics");
    EXPECT_EQ(m.status, 200);
    EXPECT_EQ(m.content_type, "text/plain; version=0.0.4; charset=utf-8");
    EXPECT_EQ(m.body, "# HELP demo_total Demo\n# TYPE demo_total counter\ndemo_total 4\n");
}

// ---- bodies streamed to a file (HttpBodyLimit::spool_directory)

std::size_t files_in(const std::string& dir) {
    return std::size_t(std::distance(std::filesystem::directory_iterator(dir), std::filesystem::directory_iterator()));
}

// Polls `done` for up to 10 s: the server notices a dropped connection asynchronously.
template <class F>
bool eventually(F done) {
    for (int i = 0; i < 1000; ++i) {
        if (done()) return true;
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return done();
}

struct SpoolFixture {
    test::TempDir spool;
    std::atomic<int> handled{0};
    std::string seen_file;  // the body_file the handler got

    HttpServerOptions options() const {
        HttpServerOptions o = small_limits();
        o.body_limits.push_back({"POST", "/upload", 300'000, spool.path()});
        return o;
    }
    HttpRouter router() {
        HttpRouter r = test_router();
        // Answers with the body read back from its file, and whether the in-memory body stayed empty.
        r.add("POST", "/upload", [this](const HttpRequest& req) {
            ++handled;
            seen_file = req.body_file;
            std::ifstream in(req.body_file, std::ios::binary);
            std::ostringstream content;
            content << in.rdbuf();
            return HttpResponse::text(req.body.empty() ? 201 : 500, content.str());
        });
        return r;
    }
};

TEST(HttpServer, ASpoolingRouteGetsItsBodyInAFileRemovedOnceAnswered) {
    SpoolFixture f;
    HttpServer server(f.router(), f.options());
    server.start();
    std::string large(250'000, 'x');
    for (std::size_t i = 0; i < large.size(); i += 7) large[i] = char('a' + i % 26);
    Client client(server.port());
    const Reply ok = client.send(http::verb::post, "/upload", large);
    EXPECT_EQ(ok.status, 201);
    EXPECT_EQ(ok.body, large);
    EXPECT_EQ(std::filesystem::path(f.seen_file).parent_path(), std::filesystem::path(f.spool.path()));
    EXPECT_EQ(files_in(f.spool.path()), 0u);
    // The same connection goes on (keep-alive), and other routes still hold their bodies in memory.
    EXPECT_EQ(client.send(http::verb::post, "/upload", "small").body, "small");
    EXPECT_EQ(Client(server.port()).send(http::verb::post, "/echo", "held").body, "held");
    EXPECT_EQ(files_in(f.spool.path()), 0u);
}

TEST(HttpServer, ASpooledBodyMayTakeLongerThanTheTimeoutWhileItProgresses) {
    SpoolFixture f;
    HttpServerOptions o = f.options();
    o.timeout = std::chrono::milliseconds(300);
    HttpServer server(f.router(), o);
    server.start();
    Client client(server.port());
    client.write_raw("POST /upload HTTP/1.1\r\nHost: x\r\nContent-Length: 10000\r\n\r\n");
    for (int i = 0; i < 10; ++i) {  // 1 s in all, a piece every 100 ms
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        client.write_raw(std::string(1000, char('0' + i)));
    }
    const Reply r = client.read();
    EXPECT_EQ(r.status, 201);
    EXPECT_EQ(r.body.size(), 10000u);
    EXPECT_EQ(r.body.substr(9000), std::string(1000, '9'));
}

TEST(HttpServer, ASpooledBodyAboveItsLimitIs413WhileReadingAndLeavesNoFile) {
    SpoolFixture f;
    HttpServer server(f.router(), f.options());
    server.start();
    // Chunked: no length announced, so the limit strikes while the body is read.
    Client client(server.port());
    client.write_raw("POST /upload HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n");
    const std::string chunk(100'000, 'z');
    std::ostringstream size;
    size << std::hex << chunk.size();
    for (int i = 0; i < 4; ++i) client.write_raw(size.str() + "\r\n" + chunk + "\r\n");
    const Reply too_large = client.read();
    EXPECT_EQ(too_large.status, 413);
    EXPECT_NE(too_large.body.find("300000 bytes"), std::string::npos) << too_large.body;
    EXPECT_EQ(f.handled, 0);
    EXPECT_TRUE(eventually([&] { return files_in(f.spool.path()) == 0; }));
}

TEST(HttpServer, AClientLeavingMidBodyLeavesNoSpoolFile) {
    SpoolFixture f;
    HttpServer server(f.router(), f.options());
    server.start();
    {
        Client client(server.port());
        client.write_raw("POST /upload HTTP/1.1\r\nHost: x\r\nContent-Length: 200000\r\n\r\n");
        client.write_raw(std::string(100'000, 'q'));
        // The body is being written to its file...
        ASSERT_TRUE(eventually([&] {
            for (const auto& e : std::filesystem::directory_iterator(f.spool.path()))
                if (e.file_size() > 0) return true;
            return false;
        }));
    }  // ...when the client goes.
    EXPECT_TRUE(eventually([&] { return files_in(f.spool.path()) == 0; }));
    EXPECT_EQ(f.handled, 0);
}

TEST(HttpServer, StoppingDuringASpooledBodyLeavesNoFile) {
    SpoolFixture f;
    HttpServer server(f.router(), f.options());
    server.start();
    Client client(server.port());
    client.write_raw("POST /upload HTTP/1.1\r\nHost: x\r\nContent-Length: 200000\r\n\r\n");
    client.write_raw(std::string(1000, 'q'));
    ASSERT_TRUE(eventually([&] { return files_in(f.spool.path()) == 1; }));
    server.stop();
    EXPECT_EQ(files_in(f.spool.path()), 0u);
    EXPECT_EQ(f.handled, 0);
}

TEST(HttpServer, ASpooledBodyTheFileSystemCannotHoldIs503AndLeavesNoFile) {
    // A file size limit makes the spool file's writes fail as a full disk would (EFBIG, SIGXFSZ ignored).
    struct FileSizeLimit {
        rlimit saved{};
        void (*handler)(int) = nullptr;
        explicit FileSizeLimit(rlim_t bytes) {
            getrlimit(RLIMIT_FSIZE, &saved);
            handler = std::signal(SIGXFSZ, SIG_IGN);
            rlimit limited = saved;
            limited.rlim_cur = bytes;
            setrlimit(RLIMIT_FSIZE, &limited);
        }
        ~FileSizeLimit() {
            setrlimit(RLIMIT_FSIZE, &saved);
            std::signal(SIGXFSZ, handler);
        }
    };
    SpoolFixture f;
    HttpServer server(f.router(), f.options());
    server.start();
    Reply r;
    {
        FileSizeLimit limit(50'000);
        r = Client(server.port()).send(http::verb::post, "/upload", std::string(200'000, 'f'));
    }
    EXPECT_EQ(r.status, 503);
    EXPECT_NE(r.body.find("does not fit"), std::string::npos) << r.body;
    EXPECT_EQ(f.handled, 0);
    EXPECT_TRUE(eventually([&] { return files_in(f.spool.path()) == 0; }));
}

TEST(HttpServer, ASpoolFolderThatCannotTakeTheBodyIsAnAnswerNotAHang) {
    SpoolFixture f;
    HttpServerOptions o = f.options();
    o.body_limits[0].spool_directory = f.spool.file("missing");
    HttpServer server(f.router(), o);
    server.start();
    const Reply r = Client(server.port()).send(http::verb::post, "/upload", "body");
    EXPECT_EQ(r.status, 500);
    EXPECT_NE(r.body.find("for a request body"), std::string::npos) << r.body;
    EXPECT_EQ(r.body.find(f.spool.path()), std::string::npos) << r.body;  // no server path in an answer
    EXPECT_EQ(f.handled, 0);
}

// ---- requests refused from their header: framing that a proxy in front could read otherwise (request
// smuggling), and Host. Each request is written as raw bytes, its body being a second request.

// A request whose body (or what follows its header) is this: answered, it would be a smuggled request.
constexpr std::string_view kSmuggled = "GET /hello HTTP/1.1\r\nHost: x\r\n\r\n";

// Servers of both read paths: the whole request at once (no route body limit) and the header first (a route
// with its own limit, spooled to a file).
struct RefusalFixture {
    test::TempDir spool;
    MetricsRegistry metrics;
    MetricFamily<Counter>& refused = metrics.counter_family("refused_total", "refused", {"reason"});
    std::atomic<int> routed{0};  // requests that reached any route

    HttpRouter router() {
        HttpRouter r;
        for (const char* path : {"/hello", "/echo", "/upload"})
            for (const char* method : {"GET", "POST"})
                r.add(method, path, [this](const HttpRequest& req) {
                    ++routed;
                    return HttpResponse::text(200, req.method + " " + req.path);
                });
        return r;
    }
    HttpServerOptions options(bool route_limits) {
        HttpServerOptions o = small_limits();
        // An old server keeps the connection open after answering both requests: the test ends on this
        // timeout then, not on the client's.
        o.timeout = std::chrono::milliseconds(2000);
        o.refused_requests = &refused;
        if (route_limits) o.body_limits.push_back({"POST", "/upload", 300'000, spool.path()});
        return o;
    }
    double count(const std::string& reason) { return refused.with({reason}).value(); }
};

// Sends `bytes` on a new connection and returns every response until the server closes it.
std::vector<http::response<http::string_body>> exchange(unsigned short port, const std::string& bytes) {
    Client client(port);
    client.write_raw(bytes);
    return responses_in(client.read_until_closed());
}

// `request` is refused with `status`, alone: one response, then the connection closed, no route run.
void expect_refused_alone(RefusalFixture& f, unsigned short port, const std::string& request, unsigned status,
                          const std::string& body_part) {
    SCOPED_TRACE(request);
    const int routed_before = f.routed;
    const auto got = exchange(port, request);
    ASSERT_EQ(got.size(), 1u) << "responses: " << got.size()
                              << (got.size() > 1 ? ", the second: " + got[1].body() : "");
    EXPECT_EQ(got[0].result_int(), status) << got[0].body();
    EXPECT_NE(got[0].body().find(body_part), std::string::npos) << got[0].body();
    EXPECT_EQ(got[0]["X-Content-Type-Options"], "nosniff");
    EXPECT_FALSE(got[0].keep_alive());
    EXPECT_EQ(f.routed, routed_before) << "a route ran";
}

TEST(HttpServerFraming, AnUnknownTransferCodingIs501AndItsBodyIsNeverARequest) {
    for (const bool route_limits : {false, true}) {
        SCOPED_TRACE(route_limits ? "header read first" : "whole request read");
        RefusalFixture f;
        HttpServer server(f.router(), f.options(route_limits));
        server.start();
        for (const std::string target : {"/echo", "/upload"})
            for (const std::string coding : {"identity", "gzip", "xchunked", "gzip, chunked", "Identity"})
                expect_refused_alone(f, server.port(),
                                     "POST " + target + " HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: " + coding +
                                         "\r\n\r\n" + std::string(kSmuggled),
                                     501, "not_implemented");
        // Split over two fields, the codings are one list.
        expect_refused_alone(
            f, server.port(),
            "POST /echo HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: gzip\r\nTransfer-Encoding: chunked\r\n\r\n" +
                std::string(kSmuggled),
            501, "'gzip'");
        EXPECT_EQ(f.count("unsupported_transfer_encoding"), 11);
    }
}

TEST(HttpServerFraming, ChunkedNotFinalOrTwiceIs400) {
    for (const bool route_limits : {false, true}) {
        SCOPED_TRACE(route_limits ? "header read first" : "whole request read");
        RefusalFixture f;
        HttpServer server(f.router(), f.options(route_limits));
        server.start();
        for (const std::string coding : {"chunked, identity", "chunked, chunked", "chunked,gzip"})
            expect_refused_alone(f, server.port(),
                                 "POST /upload HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: " + coding +
                                     "\r\n\r\n0\r\n\r\n" + std::string(kSmuggled),
                                 400, "final");
        expect_refused_alone(f, server.port(),
                             "POST /echo HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\nTransfer-Encoding: "
                             "identity\r\n\r\n0\r\n\r\n" +
                                 std::string(kSmuggled),
                             400, "bad_request");
        // HTTP/1.0 has no transfer codings: a proxy of that version would read the body by its end.
        expect_refused_alone(
            f, server.port(),
            "POST /echo HTTP/1.0\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n0\r\n\r\n" + std::string(kSmuggled),
            400, "HTTP/1.0");
        EXPECT_EQ(f.count("bad_transfer_encoding"), 4);
        EXPECT_EQ(f.count("malformed"), 1);  // Beast's parser refuses a second field after chunked
    }
}

TEST(HttpServerFraming, TransferEncodingWithContentLengthIs400InEitherOrder) {
    // Beast's parser refuses a Transfer-Encoding after a Content-Length and a Content-Length after chunked
    // itself (counted as malformed); a Content-Length after another coding is the server's own check.
    const std::string body = "0\r\n\r\n" + std::string(kSmuggled);
    for (const bool route_limits : {false, true}) {
        SCOPED_TRACE(route_limits ? "header read first" : "whole request read");
        RefusalFixture f;
        HttpServer server(f.router(), f.options(route_limits));
        server.start();
        for (const std::string coding : {"chunked", "identity"}) {
            expect_refused_alone(f, server.port(),
                                 "POST /upload HTTP/1.1\r\nHost: x\r\nContent-Length: 5\r\nTransfer-Encoding: " +
                                     coding + "\r\n\r\n" + body,
                                 400, "bad_request");
            expect_refused_alone(f, server.port(),
                                 "POST /upload HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: " + coding +
                                     "\r\nContent-Length: 5\r\n\r\n" + body,
                                 400, "bad_request");
        }
        EXPECT_EQ(f.count("malformed"), 3);
        EXPECT_EQ(f.count("transfer_encoding_and_content_length"), 1);
    }
}

TEST(HttpServerFraming, Http11WithoutOneValidHostIs400) {
    for (const bool route_limits : {false, true}) {
        SCOPED_TRACE(route_limits ? "header read first" : "whole request read");
        RefusalFixture f;
        HttpServer server(f.router(), f.options(route_limits));
        server.start();
        expect_refused_alone(f, server.port(), "GET /hello HTTP/1.1\r\n\r\n" + std::string(kSmuggled), 400, "Host");
        expect_refused_alone(f, server.port(),
                             "GET /hello HTTP/1.1\r\nHost: a\r\nHost: b\r\n\r\n" + std::string(kSmuggled), 400, "Host");
        expect_refused_alone(f, server.port(), "GET /hello HTTP/1.1\r\nHost: a/b@c\r\n\r\n", 400, "Host");
        EXPECT_EQ(f.count("missing_host"), 1);
        EXPECT_EQ(f.count("duplicate_host"), 1);
        EXPECT_EQ(f.count("invalid_host"), 1);
        // HTTP/1.0 needs no Host; an empty one and an IPv6 literal with a port are valid.
        for (const std::string request :
             {"GET /hello HTTP/1.0\r\n\r\n", "GET /hello HTTP/1.1\r\nHost:\r\nConnection: close\r\n\r\n",
              "GET /hello HTTP/1.1\r\nHost: [::1]:8080\r\nConnection: close\r\n\r\n"}) {
            SCOPED_TRACE(request);
            const auto got = exchange(server.port(), request);
            ASSERT_EQ(got.size(), 1u);
            EXPECT_EQ(got[0].result_int(), 200u) << got[0].body();
        }
    }
}

TEST(HttpServerFraming, PipelinedValidRequestsAreAllAnswered) {
    RefusalFixture f;
    HttpServer server(f.router(), f.options(true));
    server.start();
    const auto got = exchange(server.port(),
                              "POST /upload HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n"
                              "3\r\nabc\r\n0\r\n\r\n"
                              "POST /echo HTTP/1.1\r\nHost: x\r\nContent-Length: 2\r\n\r\nhi"
                              "GET /hello HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
    ASSERT_EQ(got.size(), 3u);
    EXPECT_EQ(got[0].body(), "POST /upload");
    EXPECT_EQ(got[1].body(), "POST /echo");
    EXPECT_EQ(got[2].body(), "GET /hello");
    EXPECT_EQ(f.routed, 3);
}

TEST(HttpServerFraming, EachRefusalIsLoggedOnceWithItsReasonAndClient) {
    const test::LogCapture log;
    RefusalFixture f;
    HttpServer server(f.router(), f.options(false));
    server.start();
    exchange(server.port(), "POST /echo HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: identity\r\n\r\n");
    exchange(server.port(), "GET /hello HTTP/1.1\r\n\r\n");
    exchange(server.port(), "NOT HTTP AT ALL\r\n\r\n");
    const auto lines = log.with("event=http_request_refused");
    ASSERT_EQ(lines.size(), 3u);
    EXPECT_TRUE(log.has({"event=http_request_refused", "reason=unsupported_transfer_encoding", "client=127.0.0.1",
                         "status=501", "identity"}));
    EXPECT_TRUE(log.has({"event=http_request_refused", "reason=missing_host", "client=127.0.0.1", "status=400"}));
    EXPECT_TRUE(log.has({"event=http_request_refused", "reason=malformed", "client=127.0.0.1", "status=400"}));
}

// A spooling route's request without a body is complete with its header: it is answered at once (it used to
// wait for body bytes that never came, and the client got no answer at all).
TEST(HttpServer, ASpoolingRouteAnswersARequestWithoutBody) {
    SpoolFixture f;
    HttpServerOptions o = f.options();
    o.timeout = std::chrono::milliseconds(2000);  // an old server gives up on the connection then
    HttpServer server(f.router(), o);
    server.start();
    Client client(server.port());
    client.write_raw("POST /upload HTTP/1.1\r\nHost: x\r\nContent-Length: 0\r\n\r\n");
    const Reply empty = client.read();
    EXPECT_EQ(empty.status, 201);
    EXPECT_EQ(empty.body, "");
    EXPECT_TRUE(empty.keep_alive);
    // Chunked with no chunk: an empty file. Both on the same connection, which goes on.
    client.write_raw("POST /upload HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n0\r\n\r\n");
    const Reply chunked = client.read();
    EXPECT_EQ(chunked.status, 201);
    EXPECT_EQ(chunked.body, "");
    client.write_raw("POST /upload HTTP/1.1\r\nHost: x\r\n\r\n");  // no length at all: no body either
    EXPECT_EQ(client.read().status, 201);
    EXPECT_EQ(f.handled, 3);
    EXPECT_EQ(files_in(f.spool.path()), 0u);
}

}  // namespace
