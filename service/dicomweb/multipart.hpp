// The pieces of HTTP that DICOMweb (PS3.18) adds: media types with parameters, Accept header ranges,
// multipart/related bodies, query strings. Pure functions, thread-safe.
#pragma once

#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace scalestain {

// "multipart/related; type=\"application/dicom\"; boundary=x" -> type "multipart/related" (lower-cased),
// parameters {"type": "application/dicom", "boundary": "x"} (names lower-cased, quotes removed).
struct MediaType {
    std::string type;
    std::map<std::string, std::string> params;
    double q = 1.0;  // the "q" parameter of an Accept range
    std::string param(const std::string& name) const;
};

MediaType parse_media_type(std::string_view text);

// The ranges of an Accept header, highest q first (stable among equals); "*/*" when `accept` is empty.
std::vector<MediaType> parse_accept(std::string_view accept);

struct MultipartPart {
    std::map<std::string, std::string> headers;  // names lower-cased
    std::string body;
};

// The parts of a multipart body with `boundary`. Throws Error(InvalidArgument) when the body does not
// start with the boundary or is not closed by it.
std::vector<MultipartPart> parse_multipart(std::string_view body, std::string_view boundary);

// A multipart/related body part: "--boundary\r\nContent-Type: ...\r\n[Content-Location: ...\r\n]\r\n<body>\r\n".
// append_part_head writes what precedes <body>, for a body sent in pieces (then "\r\n" after its last).
void append_part_head(std::string& out, std::string_view boundary, std::string_view content_type,
                      std::string_view content_location);
void append_part(std::string& out, std::string_view boundary, std::string_view content_type,
                 std::string_view content_location, std::string_view body);
// The closing delimiter "--boundary--\r\n".
void close_multipart(std::string& out, std::string_view boundary);

}  // namespace scalestain
