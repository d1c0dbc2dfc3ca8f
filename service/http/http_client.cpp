#include "service/http/http_client.hpp"

#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/ssl.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/ssl.hpp>
#include <boost/beast/version.hpp>
#include <openssl/ssl.h>

#include "pipeline/base/error.hpp"

namespace scalestain {

namespace beast = boost::beast;
namespace http = boost::beast::http;
namespace net = boost::asio;
using tcp = net::ip::tcp;

namespace {

constexpr std::uint64_t kMaxAnswerBytes = 64ull << 20;

struct Url {
    bool tls = false;
    std::string host;  // without brackets for an IPv6 literal
    std::string port;
    std::string target;      // the path and query, "/" at least
    std::string host_field;  // as the Host header names it
};

Url parse_url(const std::string& url) {
    Url u;
    std::string rest;
    if (url.rfind("http://", 0) == 0) {
        rest = url.substr(7);
    } else if (url.rfind("https://", 0) == 0) {
        u.tls = true;
        rest = url.substr(8);
    } else {
        throw Error(ErrorCode::InvalidArgument, "URL '" + url + "' is not http://HOST[:PORT]/... nor https://...");
    }
    const auto slash = rest.find('/');
    const std::string authority = rest.substr(0, slash);
    u.target = slash == std::string::npos ? "/" : rest.substr(slash);
    u.host_field = authority;
    std::string port;
    if (!authority.empty() && authority.front() == '[') {  // [IPv6]:port
        const auto close = authority.find(']');
        if (close == std::string::npos) throw Error(ErrorCode::InvalidArgument, "URL '" + url + "' has no closing ']'");
        u.host = authority.substr(1, close - 1);
        if (close + 1 < authority.size() && authority[close + 1] == ':') port = authority.substr(close + 2);
    } else {
        const auto colon = authority.rfind(':');
        u.host = authority.substr(0, colon);
        if (colon != std::string::npos) port = authority.substr(colon + 1);
    }
    if (u.host.empty() || authority.find('@') != std::string::npos)
        throw Error(ErrorCode::InvalidArgument, "URL '" + url + "' names no host (HOST[:PORT], no user)");
    u.port = port.empty() ? (u.tls ? "443" : "80") : port;
    return u;
}

template <class Stream>
HttpClientResponse exchange(Stream& stream, const Url& url, const HttpClientRequest& request) {
    http::request<http::empty_body> req{http::string_to_verb(request.method), url.target, 11};
    if (req.method() == http::verb::unknown)
        throw Error(ErrorCode::InvalidArgument, "unknown HTTP method '" + request.method + "'");
    req.set(http::field::host, url.host_field);
    req.set(http::field::user_agent, "scalestain/" SCALESTAIN_VERSION);
    if (!request.bearer_token.empty()) req.set(http::field::authorization, "Bearer " + request.bearer_token);
    req.set(http::field::connection, "close");
    if (req.method() == http::verb::post || req.method() == http::verb::put) req.content_length(0);
    http::write(stream, req);
    beast::flat_buffer buffer;
    http::response_parser<http::string_body> parser;
    parser.body_limit(kMaxAnswerBytes);
    http::read(stream, buffer, parser);
    const auto& res = parser.get();
    return HttpClientResponse{static_cast<int>(res.result_int()), std::string(res[http::field::content_type]),
                              res.body()};
}

}  // namespace

HttpClientResponse http_fetch(const HttpClientRequest& request) {
    const Url url = parse_url(request.url);
    net::io_context ioc;
    try {
        tcp::resolver resolver(ioc);
        const auto endpoints = resolver.resolve(url.host, url.port);
        if (!url.tls) {
            beast::tcp_stream stream(ioc);
            stream.expires_after(request.timeout);
            stream.connect(endpoints);
            return exchange(stream, url, request);
        }
        net::ssl::context tls(net::ssl::context::tls_client);
        tls.set_options(net::ssl::context::no_sslv2 | net::ssl::context::no_sslv3 | net::ssl::context::no_tlsv1 |
                        net::ssl::context::no_tlsv1_1);
        tls.set_verify_mode(net::ssl::verify_peer);
        try {
            if (request.ca_file.empty()) tls.set_default_verify_paths();
            else tls.load_verify_file(request.ca_file);
        } catch (const boost::system::system_error& e) {
            throw Error(ErrorCode::Io, "cannot load the CA certificates " + request.ca_file + ": " + e.what());
        }
        tls.set_verify_callback(net::ssl::host_name_verification(url.host));
        beast::ssl_stream<beast::tcp_stream> stream(ioc, tls);
        // SNI, so that a server or proxy with several names presents the right certificate.
        if (!SSL_set_tlsext_host_name(stream.native_handle(), url.host.c_str()))
            throw Error(ErrorCode::Internal, "cannot set the TLS server name " + url.host);
        beast::get_lowest_layer(stream).expires_after(request.timeout);
        beast::get_lowest_layer(stream).connect(endpoints);
        stream.handshake(net::ssl::stream_base::client);
        return exchange(stream, url, request);
    } catch (const boost::system::system_error& e) {
        throw Error(ErrorCode::Unavailable, "cannot reach " + request.url + ": " + e.what());
    }
}

}  // namespace scalestain
