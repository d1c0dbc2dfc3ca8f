// A small blocking HTTP/1.1 client, for the CLI's requests to a running scalestaind (`scalestain job
// retry`): one request per connection, over plain HTTP or HTTPS with the server's certificate verified
// (system CAs or a given CA file) and its name checked. Not for the daemon's own traffic.
#pragma once

#include <chrono>
#include <string>

namespace scalestain {

struct HttpClientRequest {
    std::string method = "GET";
    // http://HOST[:PORT]/PATH or https://...; the port defaults to 80 or 443.
    std::string url;
    // Sent as "Authorization: Bearer TOKEN" when not empty.
    std::string bearer_token;
    // HTTPS: the CA certificates (PEM) to verify the server with; empty: the system's.
    std::string ca_file;
    std::chrono::milliseconds timeout{30'000};  // for the whole exchange
};

struct HttpClientResponse {
    int status = 0;
    std::string content_type;
    std::string body;
};

// Sends the request and reads the whole answer (at most 64 MiB). Throws Error(InvalidArgument) for a URL that
// is not http(s)://HOST[:PORT]/..., Error(Unavailable) naming the URL when the server cannot be reached or
// the exchange fails or times out, Error(Io) naming the CA file when it cannot be loaded. Any HTTP status is
// a response, not an error.
HttpClientResponse http_fetch(const HttpClientRequest& request);

}  // namespace scalestain
