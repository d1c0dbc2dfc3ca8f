// The requests refused from their header alone (RFC 9112), before any route runs and before a byte of
// their body is read. The point is request smuggling: a body whose length this server would read
// otherwise than a proxy in front of it (a transfer coding it does not apply, two conflicting lengths)
// would run as a second request the proxy never saw. The server answers such a request and closes the
// connection, so nothing after its header is taken for a request. Private to service/http.
#pragma once

#include <boost/beast/http/message.hpp>
#include <optional>
#include <string>
#include <string_view>

namespace scalestain {

struct FramingRefusal {
    int status = 400;         // 400, or 501 for a transfer coding this server does not implement
    std::string_view code;    // the "error" of the JSON body: bad_request or not_implemented
    std::string_view reason;  // the label of scalestain_http_refused_requests_total{reason}
    std::string message;      // for the client and the log
};

// Why a request with this header is refused, nullopt when it is not:
//   transfer_encoding_and_content_length  both fields (400; RFC 9112 6.1 lets a server refuse it, and a
//                                          proxy may have used the other one)
//   bad_transfer_encoding                  chunked present but not the final coding, or applied twice, an
//                                          empty coding list, or Transfer-Encoding in HTTP/1.0 (400)
//   unsupported_transfer_encoding          any coding other than chunked (501: gzip, identity, ...)
//   missing_host, duplicate_host,          HTTP/1.1 without Host, more than one Host field, a Host value
//   invalid_host                           that is no uri-host[:port] (400; RFC 9112 3.2)
std::optional<FramingRefusal> framing_refusal(const boost::beast::http::request_header<>& header);

}  // namespace scalestain
