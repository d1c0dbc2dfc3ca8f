// The CLI's HTTP client against the daemon's own server on loopback: the method, target, Host and bearer
// token arrive as sent, any status comes back as a response, and a URL it cannot use or a server that is
// not there are errors of their own codes.
#include <gtest/gtest.h>

#include <memory>
#include <mutex>

#include "error_code.hpp"
#include "pipeline/base/error.hpp"
#include "service/http/http_client.hpp"
#include "service/http/http_server.hpp"

using namespace scalestain;

namespace {

struct Seen {
    std::mutex mutex;
    HttpRequest request;
};

std::unique_ptr<HttpServer> start_server(Seen& seen) {
    HttpRouter router;
    router.add("POST", "/api/v1/jobs/{id}/retry", [&seen](const HttpRequest& r) {
        std::lock_guard lock(seen.mutex);
        seen.request = r;
        if (r.params.at("id") == "7") return HttpResponse::json(200, "{\"id\":7}");
        return HttpResponse::json(409, "{\"error\":\"conflict\",\"message\":\"job 8 has not failed\"}");
    });
    router.add("GET", "/api/v1/jobs", [&seen](const HttpRequest& r) {
        std::lock_guard lock(seen.mutex);
        seen.request = r;
        return HttpResponse::json(200, "{\"jobs\":[]}");
    });
    auto server = std::make_unique<HttpServer>(std::move(router), HttpServerOptions{});
    server->start();
    return server;
}

ErrorCode code_of(const HttpClientRequest& request) {
    SCOPED_TRACE(request.url);
    return test::code_of([&] { http_fetch(request); });
}

}  // namespace

TEST(HttpClient, SendsTheRequestAsAskedAndReturnsTheAnswer) {
    Seen seen;
    const auto server = start_server(seen);
    const std::string base = "http://127.0.0.1:" + std::to_string(server->port());
    HttpClientRequest request;
    request.method = "POST";
    request.url = base + "/api/v1/jobs/7/retry";
    request.bearer_token = "secret-token";
    const HttpClientResponse answer = http_fetch(request);
    EXPECT_EQ(answer.status, 200);
    EXPECT_EQ(answer.content_type, "application/json");
    EXPECT_EQ(answer.body, "{\"id\":7}");
    std::lock_guard lock(seen.mutex);
    EXPECT_EQ(seen.request.method, "POST");
    EXPECT_EQ(seen.request.target, "/api/v1/jobs/7/retry");
    EXPECT_EQ(seen.request.headers["authorization"], "Bearer secret-token");
    EXPECT_EQ(seen.request.headers["host"], "127.0.0.1:" + std::to_string(server->port()));
}

TEST(HttpClient, AnyStatusIsAResponseAndNoTokenSendsNoAuthorization) {
    Seen seen;
    const auto server = start_server(seen);
    HttpClientRequest request;
    request.method = "POST";
    request.url = "http://127.0.0.1:" + std::to_string(server->port()) + "/api/v1/jobs/8/retry";
    const HttpClientResponse answer = http_fetch(request);
    EXPECT_EQ(answer.status, 409);
    EXPECT_NE(answer.body.find("has not failed"), std::string::npos);
    std::lock_guard lock(seen.mutex);
    EXPECT_EQ(seen.request.headers.count("authorization"), 0u);
}

TEST(HttpClient, QueryAndDefaultPathArriveAsSent) {
    Seen seen;
    const auto server = start_server(seen);
    HttpClientRequest request;
    request.url = "http://127.0.0.1:" + std::to_string(server->port()) + "/api/v1/jobs?state=failed";
    EXPECT_EQ(http_fetch(request).status, 200);
    std::lock_guard lock(seen.mutex);
    EXPECT_EQ(seen.request.query, "state=failed");
}

TEST(HttpClient, AnUnusableUrlIsInvalidArgumentAndNoServerIsUnavailable) {
    for (const std::string url :
         {"ftp://127.0.0.1/x", "127.0.0.1:8080/api", "http:///api", "http://user@host/x", "http://[::1/x"}) {
        SCOPED_TRACE(url);
        HttpClientRequest request;
        request.url = url;
        EXPECT_EQ(code_of(request), ErrorCode::InvalidArgument);
    }
    // A port nobody listens on: the one a server had before it stopped.
    unsigned short port = 0;
    {
        Seen seen;
        port = start_server(seen)->port();
    }
    HttpClientRequest request;
    request.url = "http://127.0.0.1:" + std::to_string(port) + "/api/v1/jobs";
    EXPECT_EQ(code_of(request), ErrorCode::Unavailable);
}

TEST(HttpClient, HttpsWithACaFileThatCannotBeLoadedIsIo) {
    HttpClientRequest request;
    request.url = "https://127.0.0.1:1/api/v1/jobs";
    request.ca_file = "/nonexistent/ca.pem";
    EXPECT_EQ(code_of(request), ErrorCode::Io);
}
