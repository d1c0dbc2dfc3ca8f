// Requests for route tests: an HttpRequest as the HTTP server hands it to the router, so a test can dispatch
// it through an HttpRouter without a socket.
#pragma once

#include <map>
#include <string>

#include "service/http/http_server.hpp"

namespace scalestain::test {

// `method` of `target` (path and query, split at the first '?') with `headers` (lower-case names) from
// `client` (empty: as a request whose peer is not set).
inline HttpRequest make_request(const std::string& method, const std::string& target,
                                std::map<std::string, std::string> headers = {}, const std::string& client = "") {
    HttpRequest r;
    r.method = method;
    r.target = target;
    const auto q = target.find('?');
    r.path = target.substr(0, q);
    if (q != std::string::npos) r.query = target.substr(q + 1);
    r.headers = std::move(headers);
    r.client = client;
    return r;
}

}  // namespace scalestain::test
