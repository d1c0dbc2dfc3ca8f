// The HTTP routes of the daemon: the request and response as handlers see them, and the route table that
// picks a handler by method and path (404 and 405 answers, the JSON error body of a handler's exception), after
// the forwarding step and the access gate. Knows nothing of sockets: service/http/http_server.hpp serves it.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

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

}  // namespace scalestain
