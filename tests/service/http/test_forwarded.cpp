// The forwarding rule (service/http/forwarded.hpp): forwarded headers count only from a trusted proxy, URLs
// come from http.public_url or the connection's own scheme and a valid Host, and the router applies the
// rule before its gate and routes.
#include "service/http/forwarded.hpp"

#include <gtest/gtest.h>

#include "http_request_support.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

HttpRequest request_from(const std::string& peer, std::map<std::string, std::string> headers) {
    return test::make_request("GET", "/", std::move(headers), peer);  // the peer as the server sets it
}

HttpRequest applied(const ForwardedPolicy& policy, HttpRequest r) {
    policy.apply(r);
    return r;
}

const std::map<std::string, std::string> kSpoofed = {{"host", "daemon.example:8080"},
                                                     {"x-forwarded-for", "203.0.113.66"},
                                                     {"x-forwarded-proto", "https"},
                                                     {"x-forwarded-host", "evil.example"}};

TEST(Forwarded, AnUntrustedPeerIsItsOwnClientAndItsHeadersAreIgnored) {
    for (const ForwardedPolicy& policy : {ForwardedPolicy(), ForwardedPolicy({"10.0.0.0/8"}, "")}) {
        const HttpRequest r = applied(policy, request_from("127.0.0.1", kSpoofed));
        EXPECT_EQ(r.client, "127.0.0.1");
        EXPECT_EQ(r.peer, "127.0.0.1");
        EXPECT_EQ(r.base_url, "http://daemon.example:8080");  // own scheme, the Host field
        EXPECT_EQ(r.base_path, "");
    }
    HttpRequest tls = request_from("127.0.0.1", kSpoofed);
    tls.scheme = "https";
    EXPECT_EQ(applied(ForwardedPolicy(), tls).base_url, "https://daemon.example:8080");
}

TEST(Forwarded, PublicUrlWinsOverEveryHeader) {
    const ForwardedPolicy policy({"127.0.0.1"}, "https://pacs.example.org/scalestain/");
    for (const std::string peer : {"127.0.0.1", "192.0.2.1"}) {
        const HttpRequest r = applied(policy, request_from(peer, kSpoofed));
        EXPECT_EQ(r.base_url, "https://pacs.example.org/scalestain");  // trailing slash dropped
        EXPECT_EQ(r.base_path, "/scalestain");
    }
    EXPECT_EQ(applied(ForwardedPolicy({}, "http://pacs:8042"), request_from("1.2.3.4", {})).base_path, "");
}

TEST(Forwarded, ATrustedProxysHeadersAreHonoured) {
    const ForwardedPolicy policy({"127.0.0.1", "10.0.0.0/8"}, "");
    const HttpRequest r = applied(policy, request_from("127.0.0.1", kSpoofed));
    EXPECT_EQ(r.client, "203.0.113.66");
    EXPECT_EQ(r.peer, "127.0.0.1");
    EXPECT_EQ(r.base_url, "https://evil.example");
    // Without X-Forwarded-*: the proxy is the client, the Host field and own scheme make the URL.
    const HttpRequest bare = applied(policy, request_from("10.1.2.3", {{"host", "h:1"}}));
    EXPECT_EQ(bare.client, "10.1.2.3");
    EXPECT_EQ(bare.base_url, "http://h:1");
    // A proto other than http/https and an invalid forwarded host are ignored.
    const HttpRequest odd = applied(
        policy,
        request_from("10.0.0.1", {{"host", "h"}, {"x-forwarded-proto", "javascript"}, {"x-forwarded-host", "a\"b"}}));
    EXPECT_EQ(odd.base_url, "http://h");
    // Several proxies: the leftmost proto and host, the scheme the client used with the first one.
    const HttpRequest chained =
        applied(policy, request_from("10.0.0.1", {{"host", "h"},
                                                  {"x-forwarded-proto", "HTTPS, http"},
                                                  {"x-forwarded-host", "pacs.example.org, inner:8080"}}));
    EXPECT_EQ(chained.base_url, "https://pacs.example.org");
}

TEST(Forwarded, TheClientIsTheRightmostAddressThatIsNoTrustedProxy) {
    const ForwardedPolicy policy({"10.0.0.0/8"}, "");
    const auto client_of = [&](const std::string& chain) {
        return applied(policy, request_from("10.0.0.1", {{"x-forwarded-for", chain}})).client;
    };
    // The client may put anything on the left; only what the trusted proxies appended counts.
    EXPECT_EQ(client_of("1.1.1.1, 198.51.100.2, 10.0.0.5"), "198.51.100.2");
    EXPECT_EQ(client_of("198.51.100.2,10.9.9.9 ,10.0.0.5"), "198.51.100.2");
    EXPECT_EQ(client_of("10.0.0.7, 10.0.0.5"), "10.0.0.7");  // all trusted: the farthest
    EXPECT_EQ(client_of("garbage, 10.0.0.5"), "10.0.0.5");   // no address: the last hop known
    EXPECT_EQ(client_of("198.51.100.2:5555"), "198.51.100.2");
    EXPECT_EQ(client_of("[2001:db8::1]:443"), "2001:db8::1");
    EXPECT_EQ(client_of("2001:DB8:0::1"), "2001:db8::1");
    EXPECT_EQ(client_of(""), "10.0.0.1");
    EXPECT_EQ(client_of("evil\r\nline"), "10.0.0.1");
}

TEST(Forwarded, CidrMatchingIPv4AndIPv6) {
    const auto in = [](const std::string& range, const std::string& address) {
        return contains(parse_address_range(range).value(), parse_address(address).value());
    };
    EXPECT_TRUE(in("10.0.0.0/8", "10.255.1.2"));
    EXPECT_FALSE(in("10.0.0.0/8", "11.0.0.0"));
    EXPECT_TRUE(in("192.0.2.7", "192.0.2.7"));
    EXPECT_FALSE(in("192.0.2.7", "192.0.2.8"));
    EXPECT_TRUE(in("192.0.2.0/25", "192.0.2.127"));
    EXPECT_FALSE(in("192.0.2.0/25", "192.0.2.128"));
    EXPECT_TRUE(in("10.1.2.3/8", "10.9.9.9"));  // host bits ignored
    EXPECT_TRUE(in("0.0.0.0/0", "203.0.113.1"));
    EXPECT_FALSE(in("0.0.0.0/0", "2001:db8::1"));  // an IPv4 range holds no IPv6 address
    EXPECT_TRUE(in("::1", "::1"));
    EXPECT_FALSE(in("::1", "127.0.0.1"));
    EXPECT_TRUE(in("2001:db8::/32", "2001:db8:ffff::1"));
    EXPECT_FALSE(in("2001:db8::/32", "2001:db9::1"));
    EXPECT_TRUE(in("fe80::/10", "febf::1"));
    EXPECT_FALSE(in("fe80::/10", "fec0::1"));
    EXPECT_TRUE(in("127.0.0.1", "::ffff:127.0.0.1"));  // a dual-stack socket's peer
    for (const char* bad : {"", "localhost", "10.0.0.0/33", "10.0.0.0/", "10.0.0.0/-1", "10.0.0.0/8x", "::/129",
                            "1.2.3", "10.0.0.0/8/8", " 10.0.0.1"})
        EXPECT_FALSE(parse_address_range(bad)) << bad;
    EXPECT_THROW(ForwardedPolicy({"10.0.0.0/8", "proxy.local"}, ""), Error);
    EXPECT_TRUE(ForwardedPolicy({"::1", "10.0.0.0/8"}, "").trusted("::1"));
    EXPECT_FALSE(ForwardedPolicy({"::1", "10.0.0.0/8"}, "").trusted("not an address"));
}

TEST(Forwarded, OnlyAValidHostAndPortMakesAUrl) {
    for (const char* good :
         {"a", "pacs.example.org", "pacs:8080", "127.0.0.1:1", "[::1]", "[2001:db8::1]:443", "x_y~z-1"})
        EXPECT_TRUE(valid_host_and_port(good)) << good;
    for (const char* bad : {"", ":80", "a:", "a:65536", "a:8o", "a b", "a/b", "a@b", "a\"b", "a\\b", "[::1", "[zz]",
                            "[::1]x", "a:1:2", "h\x01", "h\r\nX: y", "\x7f", "caf\xc3\xa9"})
        EXPECT_FALSE(valid_host_and_port(bad)) << bad;
    // Every byte that is not allowed, alone in a Host: no URL, whatever the scheme.
    for (int c = 0; c < 256; ++c) {
        const std::string host = std::string("h") + char(c) + "x";
        const HttpRequest r = applied(ForwardedPolicy(), request_from("127.0.0.1", {{"host", host}}));
        if (std::isalnum(c) || c == '-' || c == '.' || c == '_' || c == '~') EXPECT_EQ(r.base_url, "http://" + host);
        else if (c != ':') EXPECT_EQ(r.base_url, "") << "byte " << c;
    }
    EXPECT_TRUE(valid_public_url("https://pacs.example.org/scalestain"));
    EXPECT_TRUE(valid_public_url("http://[::1]:8080/"));
    for (const char* bad : {"pacs.example.org", "ftp://pacs", "https://", "https://a b/", "https://pacs/x?q=1",
                            "https://pacs/#f", "https://user@pacs/", "https://pacs/\"x"})
        EXPECT_FALSE(valid_public_url(bad)) << bad;
    EXPECT_THROW(ForwardedPolicy({}, "https://pacs/x?q"), Error);
}

TEST(Forwarded, TheRouterDecidesBeforeTheGateAndEveryRouteReadsTheSame) {
    HttpRouter router;
    router.set_forwarding(
        std::make_shared<const ForwardedPolicy>(std::vector<std::string>{"127.0.0.1"}, "https://pacs.example.org/s"));
    std::string gate_saw;
    router.set_gate([&](HttpRequest& r) -> std::optional<HttpResponse> {
        gate_saw = r.client;
        return std::nullopt;
    });
    router.add("GET", "/who", [](const HttpRequest& r) {
        return HttpResponse::text(200, r.client + " " + r.peer + " " + r.base_url + " " + r.base_path);
    });
    HttpRequest r = request_from("127.0.0.1", {{"x-forwarded-for", "198.51.100.9"}});
    r.path = r.target = "/who";
    EXPECT_EQ(router.dispatch(r).body, "198.51.100.9 127.0.0.1 https://pacs.example.org/s /s");
    EXPECT_EQ(gate_saw, "198.51.100.9");
    // Without set_forwarding: no proxy is trusted.
    HttpRouter plain;
    plain.add("GET", "/who", [](const HttpRequest& req) { return HttpResponse::text(200, req.client); });
    EXPECT_EQ(plain.dispatch(r).body, "127.0.0.1");
}

}  // namespace
}  // namespace scalestain
