// Who a request comes from and under which URL the client reached the daemon, decided once per request
// before any route runs (HttpRouter::set_forwarding), so that DICOMweb's URLs, the job API's viewer_url,
// the audit and the per-client limits all read the same HttpRequest::client and base_url.
//
// The rule: forwarded headers are believed only from a trusted proxy (http.trusted_proxies).
//   - client: the peer's address; when the peer is a trusted proxy, the rightmost X-Forwarded-For entry
//     that is not a trusted proxy (an entry that is no IP address stops the walk: the client is then the
//     last trusted hop);
//   - base_url: http.public_url when set (preferred behind any proxy); else scheme://host, the scheme the
//     connection speaks (or a trusted proxy's X-Forwarded-Proto, http or https) and the Host field (or a
//     trusted proxy's X-Forwarded-Host), only when that is a syntactically valid host[:port]; else empty
//     (URLs relative to the server's root).
// RFC 7239 Forwarded is not read. Thread-safe (read-only after construction).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "service/http/http_server.hpp"

namespace scalestain {

// One address or a CIDR block of them, IPv4 or IPv6 (IPv4 held as IPv4-mapped IPv6, ::ffff:a.b.c.d).
struct AddressRange {
    std::array<std::uint8_t, 16> bytes{};
    int prefix_bits = 128;
};

// "192.0.2.7", "10.0.0.0/8", "::1", "2001:db8::/32"; nullopt for anything else (host bits set are allowed
// and ignored: "10.1.2.3/8" is 10.0.0.0/8).
std::optional<AddressRange> parse_address_range(std::string_view text);
// The address `text` (IPv4, IPv6, IPv4-mapped IPv6) as a one-address range; nullopt when it is none.
std::optional<AddressRange> parse_address(std::string_view text);
bool contains(const AddressRange& range, const AddressRange& address);

// uri-host [":" port] with a reg-name of letters, digits, '-', '.', '_', '~', an IPv4 address or a bracketed
// IPv6 address, and a port of digits up to 65535: what may stand between "scheme://" and a path of a URL
// this server builds.
bool valid_host_and_port(std::string_view text);

// "http://" or "https://", a valid host[:port], an optional path of URL characters; no query, fragment or
// user info. Trailing slashes are allowed (and dropped where used).
bool valid_public_url(std::string_view text);

class ForwardedPolicy {
public:
    // No trusted proxy, no public URL: every request's client is its peer.
    ForwardedPolicy() = default;
    // Throws Error(InvalidArgument) naming a trusted_proxies entry that is no address or range, or a
    // public_url that valid_public_url refuses.
    ForwardedPolicy(const std::vector<std::string>& trusted_proxies, std::string public_url);

    bool trusted(std::string_view address) const;

    // Sets request.peer (the address the server put in request.client), request.client, request.base_url
    // and request.base_path by the rule above.
    void apply(HttpRequest& request) const;

private:
    std::vector<AddressRange> trusted_;
    std::string public_url_;  // without trailing slashes
    std::string public_path_;
};

}  // namespace scalestain
