#include "service/http/forwarded.hpp"

#include <arpa/inet.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cstring>

#include "pipeline/base/error.hpp"
#include "service/common/header_text.hpp"

namespace scalestain {

namespace {

bool digits_only(std::string_view s) {
    if (s.empty()) return false;
    for (const char c : s)
        if (std::isdigit(static_cast<unsigned char>(c)) == 0) return false;
    return true;
}

bool in_any(const std::vector<AddressRange>& ranges, const AddressRange& address) {
    return std::any_of(ranges.begin(), ranges.end(), [&](const AddressRange& r) { return contains(r, address); });
}

const std::string* header_of(const HttpRequest& request, const char* name) {
    const auto it = request.headers.find(name);
    return it == request.headers.end() ? nullptr : &it->second;
}

// An X-Forwarded-For element: an address, "[v6]", "[v6]:port" or "v4:port" (some proxies add the port).
std::optional<AddressRange> forwarded_address(std::string_view element) {
    if (element.starts_with('[')) {
        const auto close = element.find(']');
        if (close == std::string_view::npos) return std::nullopt;
        const std::string_view rest = element.substr(close + 1);
        if (!rest.empty() && !(rest.front() == ':' && digits_only(rest.substr(1)))) return std::nullopt;
        return parse_address(element.substr(1, close - 1));
    }
    if (const auto colon = element.find(':');
        colon != std::string_view::npos && element.find(':', colon + 1) == std::string_view::npos) {
        if (!digits_only(element.substr(colon + 1))) return std::nullopt;
        element = element.substr(0, colon);
    }
    return parse_address(element);
}

// The text of an address as the server writes peers ("192.0.2.7", "2001:db8::1"): IPv4-mapped ones as IPv4.
std::string address_text(const AddressRange& a) {
    char buf[INET6_ADDRSTRLEN] = {};
    static constexpr std::array<std::uint8_t, 12> kMapped{0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0xFF, 0xFF};
    if (std::equal(kMapped.begin(), kMapped.end(), a.bytes.begin()))
        ::inet_ntop(AF_INET, a.bytes.data() + 12, buf, sizeof buf);
    else ::inet_ntop(AF_INET6, a.bytes.data(), buf, sizeof buf);
    return buf;
}

}  // namespace

std::optional<AddressRange> parse_address(std::string_view text) {
    const std::string s(text);
    AddressRange out;
    in_addr v4{};
    if (::inet_pton(AF_INET, s.c_str(), &v4) == 1) {
        out.bytes[10] = out.bytes[11] = 0xFF;
        std::memcpy(out.bytes.data() + 12, &v4, 4);
        return out;
    }
    in6_addr v6{};
    if (::inet_pton(AF_INET6, s.c_str(), &v6) == 1) {
        std::memcpy(out.bytes.data(), &v6, 16);
        return out;
    }
    return std::nullopt;
}

std::optional<AddressRange> parse_address_range(std::string_view text) {
    const auto slash = text.find('/');
    std::optional<AddressRange> out = parse_address(text.substr(0, slash));
    if (!out || slash == std::string_view::npos) return out;
    const std::string_view bits = text.substr(slash + 1);
    int n = -1;
    if (!digits_only(bits) || bits.size() > 3 ||
        std::from_chars(bits.data(), bits.data() + bits.size(), n).ec != std::errc())
        return std::nullopt;
    const bool v4 = text.substr(0, slash).find(':') == std::string_view::npos;
    if (n > (v4 ? 32 : 128)) return std::nullopt;
    out->prefix_bits = v4 ? 96 + n : n;
    return out;
}

bool contains(const AddressRange& range, const AddressRange& address) {
    for (int bit = 0; bit < range.prefix_bits; ++bit) {
        const int byte = bit / 8, mask = 0x80 >> (bit % 8);
        if ((range.bytes[std::size_t(byte)] & mask) != (address.bytes[std::size_t(byte)] & mask)) return false;
    }
    return true;
}

bool valid_host_and_port(std::string_view text) {
    std::string_view host = text, port;
    if (text.starts_with('[')) {
        const auto close = text.find(']');
        if (close == std::string_view::npos) return false;
        const std::string inside(text.substr(1, close - 1));
        in6_addr v6{};
        if (::inet_pton(AF_INET6, inside.c_str(), &v6) != 1) return false;
        host = {};
        const std::string_view rest = text.substr(close + 1);
        if (!rest.empty()) {
            if (rest.front() != ':') return false;
            port = rest.substr(1);
            if (port.empty()) return false;
        }
    } else {
        const auto colon = text.find(':');
        if (colon != std::string_view::npos) {
            host = text.substr(0, colon);
            port = text.substr(colon + 1);
            if (port.empty()) return false;
        }
        if (host.empty()) return false;
        for (const char c : host)
            if (std::isalnum(static_cast<unsigned char>(c)) == 0 && c != '-' && c != '.' && c != '_' && c != '~')
                return false;
    }
    if (port.empty()) return true;
    int n = 0;
    return digits_only(port) && port.size() <= 5 &&
           std::from_chars(port.data(), port.data() + port.size(), n).ec == std::errc() && n <= 65535;
}

bool valid_public_url(std::string_view text) {
    std::string_view rest;
    if (text.starts_with("https://")) rest = text.substr(8);
    else if (text.starts_with("http://")) rest = text.substr(7);
    else return false;
    const auto slash = rest.find('/');
    if (!valid_host_and_port(rest.substr(0, slash))) return false;
    if (slash == std::string_view::npos) return true;
    // A path of unreserved, sub-delims, ':', '@', '/' and percent-encoding (RFC 3986 3.3); no '?' or '#'.
    for (const char c : rest.substr(slash))
        if (std::isalnum(static_cast<unsigned char>(c)) == 0 &&
            std::string_view("-._~!$&'()*+,;=:@/%").find(c) == std::string_view::npos)
            return false;
    return true;
}

ForwardedPolicy::ForwardedPolicy(const std::vector<std::string>& trusted_proxies, std::string public_url) {
    for (const std::string& entry : trusted_proxies) {
        const auto range = parse_address_range(entry);
        if (!range)
            throw Error(ErrorCode::InvalidArgument,
                        "trusted proxy '" + entry + "' is no IP address or CIDR range (192.0.2.7, 10.0.0.0/8, ::1)");
        trusted_.push_back(*range);
    }
    if (!public_url.empty() && !valid_public_url(public_url))
        throw Error(ErrorCode::InvalidArgument,
                    "public URL '" + public_url + "' is no http:// or https:// URL of a host[:port] and a path");
    while (public_url.ends_with('/')) public_url.pop_back();
    public_url_ = std::move(public_url);
    if (!public_url_.empty()) {
        const auto authority = public_url_.find("://") + 3;
        const auto slash = public_url_.find('/', authority);
        if (slash != std::string::npos) public_path_ = public_url_.substr(slash);
    }
}

bool ForwardedPolicy::trusted(std::string_view address) const {
    const auto a = parse_address(address);
    return a && in_any(trusted_, *a);
}

void ForwardedPolicy::apply(HttpRequest& request) const {
    request.peer = request.client;
    const bool from_proxy = !trusted_.empty() && trusted(request.peer);
    std::string scheme = request.scheme;
    const std::string* host_field = header_of(request, "host");
    std::string host = host_field ? *host_field : std::string();
    if (from_proxy) {
        if (const std::string* chain = header_of(request, "x-forwarded-for")) {
            const std::vector<std::string_view> hops = header_list_elements(*chain);
            for (auto hop = hops.rbegin(); hop != hops.rend(); ++hop) {
                const auto address = forwarded_address(*hop);
                if (!address) break;  // garbage: the client stays the last hop known
                request.client = address_text(*address);
                if (!in_any(trusted_, *address)) break;
            }
        }
        // The leftmost element: the scheme the client used with the first proxy.
        if (const std::string* proto = header_of(request, "x-forwarded-proto")) {
            const std::string first = ascii_lower(header_list_elements(*proto).front());
            if (first == "http" || first == "https") scheme = first;
        }
        if (const std::string* forwarded_host = header_of(request, "x-forwarded-host")) {
            const std::string_view first = header_list_elements(*forwarded_host).front();
            if (valid_host_and_port(first)) host = std::string(first);
        }
    }
    request.base_path = public_path_;
    if (!public_url_.empty()) request.base_url = public_url_;
    else if (valid_host_and_port(host)) request.base_url = scheme + "://" + host;
    else request.base_url.clear();
}

}  // namespace scalestain
