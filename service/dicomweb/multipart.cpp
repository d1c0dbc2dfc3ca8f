#include "service/dicomweb/multipart.hpp"

#include <algorithm>
#include <cctype>
#include <cstdlib>

#include "pipeline/base/error.hpp"
#include "service/common/header_text.hpp"
#include "service/dicomweb/multipart_stream.hpp"

namespace scalestain {
namespace {

// Splits at `sep` outside double quotes.
std::vector<std::string_view> split_unquoted(std::string_view s, char sep) {
    std::vector<std::string_view> out;
    bool quoted = false;
    std::size_t start = 0;
    for (std::size_t i = 0; i < s.size(); ++i) {
        if (s[i] == '"') quoted = !quoted;
        else if (s[i] == sep && !quoted) {
            out.push_back(s.substr(start, i - start));
            start = i + 1;
        }
    }
    out.push_back(s.substr(start));
    return out;
}

}  // namespace

std::string MediaType::param(const std::string& name) const {
    const auto it = params.find(name);
    return it == params.end() ? std::string() : it->second;
}

MediaType parse_media_type(std::string_view text) {
    MediaType m;
    const auto pieces = split_unquoted(text, ';');
    m.type = ascii_lower(trim_header_space(pieces.front()));
    for (std::size_t i = 1; i < pieces.size(); ++i) {
        const std::string_view piece = trim_header_space(pieces[i]);
        const std::size_t eq = piece.find('=');
        if (eq == std::string_view::npos) continue;
        const std::string name = ascii_lower(trim_header_space(piece.substr(0, eq)));
        std::string_view value = trim_header_space(piece.substr(eq + 1));
        if (value.size() >= 2 && value.front() == '"' && value.back() == '"') value = value.substr(1, value.size() - 2);
        if (name == "q") m.q = std::atof(std::string(value).c_str());
        else m.params[name] = std::string(value);
    }
    return m;
}

std::vector<MediaType> parse_accept(std::string_view accept) {
    std::vector<MediaType> out;
    for (const std::string_view range : split_unquoted(accept, ','))
        if (!trim_header_space(range).empty()) out.push_back(parse_media_type(range));
    if (out.empty()) out.push_back(parse_media_type("*/*"));
    std::stable_sort(out.begin(), out.end(), [](const MediaType& a, const MediaType& b) { return a.q > b.q; });
    return out;
}

std::vector<MultipartPart> parse_multipart(std::string_view body, std::string_view boundary) {
    // The streamed parser over one chunk: one reading of multipart bodies, whether held or streamed.
    struct Collect final : MultipartSink {
        std::vector<MultipartPart> parts;
        void begin_part(std::map<std::string, std::string> headers) override {
            parts.push_back(MultipartPart{std::move(headers), {}});
        }
        void part_data(std::string_view bytes) override { parts.back().body.append(bytes); }
        void end_part() override {}
    } collect;
    MultipartStreamParser parser(boundary, collect);
    parser.feed(body);
    parser.finish();
    return std::move(collect.parts);
}

void append_part_head(std::string& out, std::string_view boundary, std::string_view content_type,
                      std::string_view content_location) {
    out += "--";
    out += boundary;
    out += "\r\nContent-Type: ";
    out += content_type;
    if (!content_location.empty()) {
        out += "\r\nContent-Location: ";
        out += content_location;
    }
    out += "\r\n\r\n";
}

void append_part(std::string& out, std::string_view boundary, std::string_view content_type,
                 std::string_view content_location, std::string_view body) {
    append_part_head(out, boundary, content_type, content_location);
    out += body;
    out += "\r\n";
}

void close_multipart(std::string& out, std::string_view boundary) {
    out += "--";
    out += boundary;
    out += "--\r\n";
}

}  // namespace scalestain
