// The daemon's HTTP endpoint (health, metrics, job API) on Boost.Beast: its own io_context on a few
// threads, one session per connection on its own strand, keep-alive, limits on header and body size,
// a timeout on every read and write, and a graceful stop. With options.tls the port speaks HTTPS only
// (OpenSSL through Asio; service/http/detail/tls_context.hpp maps the BCP 195 profiles), over the same
// request loop, routes and limits as plain HTTP. Handlers run on the HTTP threads, so they must
// be quick: they read state or queue work, never convert pixels.
#pragma once

#include <chrono>
#include <cstddef>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/base/tls_settings.hpp"
#include "service/common/metrics.hpp"

namespace scalestain {

struct HttpRequest {
    std::string method;                          // "GET", "POST", ...
    std::string target;                          // as sent: "/jobs/42?verbose=1"
    std::string path;                            // target without the query: "/jobs/42"
    std::string query;                           // after '?', undecoded; empty when none
    std::map<std::string, std::string> params;   // from the route pattern: {"id": "42"} for "/jobs/{id}"
    std::map<std::string, std::string> headers;  // names lower-cased
    std::string body;
    // With a spooling HttpBodyLimit: the file holding the body (body stays empty), removed once the
    // handler has returned. Empty otherwise, and for a request that announces no body (Content-Length: 0).
    std::string body_file;
    // The client's IP address. The server sets the connection's peer; the router's forwarding step
    // (service/http/forwarded.hpp) keeps that in `peer` and replaces it with the forwarded client when the
    // peer is a trusted proxy. Routes read this one.
    std::string client;
    std::string peer;
    std::string scheme = "http";  // what the connection speaks: "http" or "https"
    // The URL of the daemon's root as the client reached it, no trailing slash, for absolute links
    // ("https://pacs.example.org/scalestain", "http://127.0.0.1:8080"); empty when unknown (links stay
    // relative). base_path is its path ("/scalestain", usually ""), for links relative to the origin.
    // Both set by the router's forwarding step.
    std::string base_url;
    std::string base_path;
    // The subject of the client certificate verified at the TLS handshake, in RFC 4514 form
    // ("CN=alice,O=Example Hospital"); empty over plain HTTP or when the client sent none.
    std::string client_certificate;
    // The name of the token or client certificate the request was authorised by (empty: none asked).
    std::string principal;
};

struct HttpResponse {
    int status = 200;
    std::string content_type = "text/plain; charset=utf-8";
    std::string body;
    std::map<std::string, std::string> headers;  // extra headers, e.g. {"Allow", "GET"}
    // A body made while it is sent, for answers too large to hold (DICOMweb frames): each call returns
    // the next piece, an empty one at the end. Set, it replaces `body`; the server sends the pieces one by
    // one (chunked transfer coding, no Content-Length), so memory holds one piece, not the answer. Called
    // on the connection's HTTP thread, one call at a time, never for HEAD; it is destroyed once the answer
    // is sent or the connection ends, releasing what it captured. A piece that throws cuts the answer off
    // (the connection is closed: the client sees a truncated body, never a wrong one).
    std::function<std::string()> stream;

    static HttpResponse text(int status, std::string body);
    static HttpResponse json(int status, std::string body);
};

using HttpHandler = std::function<HttpResponse(const HttpRequest&)>;
// Runs before every route: nullopt lets the request through (possibly annotated, e.g. its principal), a
// response refuses it (service/http/access_policy is the daemon's).
using HttpGate = std::function<std::optional<HttpResponse>(HttpRequest&)>;

class ForwardedPolicy;  // service/http/forwarded.hpp

// (method, path pattern) -> handler. A pattern is a path whose segments are literal or "{name}" (one
// whole segment, captured into HttpRequest::params). Add routes before the server starts; dispatch is
// then thread-safe (read-only).
class HttpRouter {
public:
    // Throws Error(InvalidArgument) for a pattern not starting with '/' or a duplicate (method, pattern).
    void add(std::string method, std::string pattern, HttpHandler handler);
    // The gate every request passes before routing, unknown paths included. None: every request routed.
    void set_gate(HttpGate gate);
    // Who the client is and the base URL (HttpRequest::client, base_url), decided before the gate for every
    // request. None: ForwardedPolicy{} (no trusted proxy, no public URL).
    void set_forwarding(std::shared_ptr<const ForwardedPolicy> policy);

    // The response of the first route matching the request: 404 when no pattern matches the path, 405
    // with an Allow header when patterns match but not the method. HEAD is served by GET routes. A handler
    // throwing scalestain::Error gets http_status(code) and the body {"error": "<code>", "message": "..."};
    // any other exception 500 with code "internal". Never throws.
    HttpResponse dispatch(HttpRequest request) const;

private:
    struct Route {
        std::string method;
        std::vector<std::string> segments;
        HttpHandler handler;
    };
    std::vector<Route> routes_;
    HttpGate gate_;
    std::shared_ptr<const ForwardedPolicy> forwarding_;
};

// `body` followed by every piece of `stream` (then spent): the whole answer, for callers that want it held.
std::string whole_body(HttpResponse& response);

// The JSON error body {"error": code, "message": message}.
std::string http_error_body(std::string_view code, std::string_view message);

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
