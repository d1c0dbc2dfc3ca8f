#include "service/http/detail/request_framing.hpp"

#include <cctype>
#include <vector>

#include "service/common/header_text.hpp"

namespace scalestain {

namespace http = boost::beast::http;

namespace {

FramingRefusal bad_request(std::string_view reason, std::string message) {
    return FramingRefusal{400, "bad_request", reason, std::move(message)};
}

// The codings of every Transfer-Encoding field in order, lower-cased; empty list elements dropped (RFC
// 9110 5.6.1 has recipients ignore them).
std::vector<std::string> transfer_codings(const http::request_header<>& header) {
    std::vector<std::string> codings;
    for (const auto& field : header) {
        if (field.name() != http::field::transfer_encoding) continue;
        for (const std::string_view element :
             header_list_elements(std::string_view(field.value().data(), field.value().size())))
            if (!element.empty()) codings.push_back(ascii_lower(element));
    }
    return codings;
}

// uri-host [ ":" port ] (RFC 3986): reg-name or IPv4 characters, an IP literal's brackets and colons,
// percent-encoding. What matters is that no space, slash, '@' or control byte gets through.
bool valid_host(std::string_view value) {
    for (const char ch : value) {
        const auto c = static_cast<unsigned char>(ch);
        if (std::isalnum(c) == 0 && std::string_view("-._~!$&'()*+,;=:[]%").find(ch) == std::string_view::npos)
            return false;
    }
    return true;
}

}  // namespace

std::optional<FramingRefusal> framing_refusal(const http::request_header<>& header) {
    if (header.count(http::field::transfer_encoding) != 0) {
        if (header.count(http::field::content_length) != 0)
            return bad_request("transfer_encoding_and_content_length",
                               "a request may not carry both Transfer-Encoding and Content-Length");
        if (header.version() < 11)
            return bad_request("bad_transfer_encoding", "Transfer-Encoding is not defined in HTTP/1.0");
        const std::vector<std::string> codings = transfer_codings(header);
        if (codings.empty()) return bad_request("bad_transfer_encoding", "Transfer-Encoding names no coding");
        for (std::size_t i = 0; i < codings.size(); ++i)
            if (codings[i] == "chunked" && i + 1 != codings.size())
                return bad_request("bad_transfer_encoding",
                                   "chunked must be the final transfer coding, and applied once");
        for (const std::string& coding : codings)
            if (coding != "chunked")
                return FramingRefusal{501, "not_implemented", "unsupported_transfer_encoding",
                                      "transfer coding '" + coding + "' is not implemented: only chunked is"};
    }
    const std::size_t hosts = header.count(http::field::host);
    if (hosts > 1) return bad_request("duplicate_host", "a request carries one Host field, this one has several");
    if (hosts == 0 && header.version() >= 11)
        return bad_request("missing_host", "an HTTP/1.1 request must carry a Host field");
    if (hosts == 1) {
        const auto host = header[http::field::host];
        if (!valid_host(std::string_view(host.data(), host.size())))
            return bad_request("invalid_host", "the Host field is no host[:port]");
    }
    return std::nullopt;
}

}  // namespace scalestain
