#include "service/dicomweb/multipart_stream.hpp"

#include <algorithm>
#include <cctype>

#include "pipeline/base/error.hpp"
#include "service/common/header_text.hpp"

namespace scalestain {
namespace {

// Transport padding after a boundary ("--b  \r\n") longer than this is no padding but a broken body.
constexpr std::size_t kMaxDelimiterLineBytes = 1024;

[[noreturn]] void malformed(const std::string& why) { throw Error(ErrorCode::InvalidArgument, why); }

}  // namespace

MultipartStreamParser::MultipartStreamParser(std::string_view boundary, MultipartSink& sink)
    : delimiter_("\r\n--" + std::string(boundary)), sink_(sink), pending_("\r\n") {
    // pending_ starts with the CRLF a body opening with its first delimiter lacks, so that one search
    // finds every delimiter.
    if (boundary.empty()) malformed("multipart body without a boundary parameter");
}

void MultipartStreamParser::feed(std::string_view chunk) {
    if (state_ == State::Done) return;
    pending_.append(chunk);
    parse();
}

void MultipartStreamParser::parse() {
    std::size_t at = 0;  // consumed so far; erased once at the end, not per part
    while (state_ != State::Done) {
        const std::string_view rest = std::string_view(pending_).substr(at);
        if (state_ == State::Preamble || state_ == State::Data) {
            const std::size_t hit = rest.find(delimiter_);
            if (hit == std::string_view::npos) {
                // All but a tail that may be the start of a delimiter split across chunks.
                const std::size_t safe = rest.size() >= delimiter_.size() ? rest.size() - (delimiter_.size() - 1) : 0;
                if (state_ == State::Data && safe) sink_.part_data(rest.substr(0, safe));
                at += safe;
                break;
            }
            if (state_ == State::Data) {
                if (hit) sink_.part_data(rest.substr(0, hit));
                sink_.end_part();
            }
            at += hit + delimiter_.size();
            state_ = State::DelimiterLine;
        } else if (state_ == State::DelimiterLine) {
            if (rest.size() < 2) break;
            if (rest.substr(0, 2) == "--") {
                state_ = State::Done;
                pending_.clear();
                return;
            }
            const std::size_t eol = rest.find("\r\n");
            if (eol == std::string_view::npos) {
                if (rest.size() > kMaxDelimiterLineBytes) malformed("multipart boundary line does not end");
                break;
            }
            at += eol + 2;
            headers_.clear();
            header_bytes_ = 0;
            state_ = State::Headers;
        } else {  // Headers
            const std::size_t eol = rest.find("\r\n");
            if (header_bytes_ + (eol == std::string_view::npos ? rest.size() : eol + 2) > kMaxPartHeaderBytes)
                malformed("multipart part headers exceed " + std::to_string(kMaxPartHeaderBytes) + " bytes");
            if (eol == std::string_view::npos) break;
            const std::string_view line = rest.substr(0, eol);
            at += eol + 2;
            header_bytes_ += eol + 2;
            if (line.empty()) {
                sink_.begin_part(std::move(headers_));
                headers_.clear();
                state_ = State::Data;  // a delimiter right away (its CRLF included) ends an empty part
                continue;
            }
            const std::size_t colon = line.find(':');
            if (colon == std::string_view::npos) continue;
            headers_[ascii_lower(trim_header_space(line.substr(0, colon)))] =
                std::string(trim_header_space(line.substr(colon + 1)));
        }
    }
    pending_.erase(0, at);
}

void MultipartStreamParser::finish() {
    switch (state_) {
        case State::Done:
            return;
        case State::Preamble:
            malformed("multipart body does not contain its boundary");
        case State::DelimiterLine:
            malformed("multipart body ends after a boundary");
        case State::Headers:
            malformed("multipart part headers do not end");
        case State::Data:
            malformed("multipart body is not closed by its boundary");
    }
}

}  // namespace scalestain
