// The daemon's HTTP endpoint (health, metrics, job API) on Boost.Beast: its own io_context on a few
// threads, one session per connection on its own strand (service/http/detail/session.hpp), keep-alive,
// limits on header and body size, a timeout on every read and write, and a graceful stop. With options.tls
// the port speaks HTTPS only (OpenSSL through Asio; service/http/detail/tls_context.hpp maps the BCP 195
// profiles), over the same request loop, routes and limits as plain HTTP. The routes are an HttpRouter
// (service/http/router.hpp). Handlers run on the HTTP threads, so they must be quick: they read state or
// queue work, never convert pixels.
#pragma once

#include <chrono>
#include <cstddef>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "pipeline/base/tls_settings.hpp"
#include "service/common/metrics.hpp"
#include "service/http/router.hpp"  // HttpRouter and the request and response its handlers see

namespace scalestain {

// A larger (or smaller) body limit for the requests of one method whose path starts with `path_prefix`
// (DICOMweb STOW-RS takes whole slides).
struct HttpBodyLimit {
    std::string method;
    std::string path_prefix;
    std::size_t max_bytes = 0;
    // Not empty: such bodies are streamed to a file in this folder (HttpRequest::body_file) instead of
    // memory, so that a request holds a bounded buffer whatever max_bytes is.
    std::string spool_directory;
};

struct HttpServerOptions {
    std::string bind = "127.0.0.1";  // IPv4 or IPv6 address to listen on
    unsigned short port = 0;         // 0: an ephemeral port (see HttpServer::port)
    int threads = 2;
    std::size_t max_header_bytes = 16 * 1024;   // larger request headers get 431
    std::size_t max_body_bytes = 1024 * 1024;   // larger bodies get 413
    std::vector<HttpBodyLimit> body_limits;     // the first that matches replaces max_body_bytes
    std::chrono::milliseconds timeout{30'000};  // each read of a request (each piece of a spooled body), each write
    // HTTPS only when enabled(). A connection's first bytes must be a TLS ClientHello; plain HTTP gets a
    // 400 in clear saying so and is closed.
    TlsSettings tls;
    // From the connection's accept to the end of its TLS handshake; a client slower than this is closed.
    std::chrono::milliseconds handshake_timeout{10'000};
    // scalestain_http_tls_failures_total{reason}: connections refused before any request, reason
    // "plain_http", "handshake_timeout", "client_certificate" or "handshake_failed". May be null; it
    // must outlive the server.
    MetricFamily<Counter>* tls_failures = nullptr;
    // scalestain_http_refused_requests_total{reason}: requests refused from their header before any route
    // runs (service/http/detail/request_framing.hpp lists the reasons; "malformed" for HTTP that does not
    // parse). Each is answered (400, or 501 for an unknown transfer coding), logged, and its connection
    // closed. May be null; it must outlive the server.
    MetricFamily<Counter>* refused_requests = nullptr;
};

class HttpServer {
public:
    HttpServer(HttpRouter router, HttpServerOptions options);
    ~HttpServer();  // stop()
    HttpServer(const HttpServer&) = delete;
    HttpServer& operator=(const HttpServer&) = delete;

    // Loads the TLS certificate and key (when options.tls is enabled), binds, listens and starts the
    // threads. Throws Error(Io) naming a TLS file that cannot be loaded, Error(InvalidArgument) for a key
    // not matching its certificate or a bind address that is no IP address, Error(Io) naming the address
    // when it cannot be bound. Call once.
    void start();
    // The port listened on (the ephemeral one when options.port was 0); 0 before start().
    unsigned short port() const noexcept;
    // "https" with options.tls enabled, else "http".
    std::string_view scheme() const noexcept;
    // Stops accepting, lets requests being handled finish their response (bounded by the timeout), closes
    // idle keep-alive connections and joins the threads. Idempotent; thread-safe, but not from a handler.
    void stop();

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace scalestain
