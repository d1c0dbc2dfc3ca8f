// The chunked multipart parser: the same parts whatever the pieces the body arrives in (every split
// point, inside the delimiter included), a boundary string inside data that no CRLF precedes is data, and
// malformed bodies are Error(InvalidArgument) (HTTP 400) saying what is wrong.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "pipeline/base/error.hpp"
#include "service/common/error_status.hpp"
#include "service/dicomweb/multipart.hpp"
#include "service/dicomweb/multipart_stream.hpp"
#include "error_code.hpp"

using namespace scalestain;

namespace {

struct Part {
    std::map<std::string, std::string> headers;
    std::string body;
    bool ended = false;
    bool operator==(const Part&) const = default;
};

struct Record final : MultipartSink {
    std::vector<Part> parts;
    void begin_part(std::map<std::string, std::string> headers) override {
        parts.push_back(Part{std::move(headers), {}, false});
    }
    void part_data(std::string_view bytes) override {
        ASSERT_FALSE(parts.empty());
        ASSERT_FALSE(parts.back().ended);
        parts.back().body.append(bytes);
    }
    void end_part() override { parts.back().ended = true; }
};

// Feeds `body` in pieces cut at `cuts` (ascending offsets).
std::vector<Part> parse_in_pieces(const std::string& body, const std::string& boundary,
                                  const std::vector<std::size_t>& cuts) {
    Record record;
    MultipartStreamParser parser(boundary, record);
    std::size_t from = 0;
    for (const std::size_t cut : cuts) {
        parser.feed(std::string_view(body).substr(from, cut - from));
        from = cut;
    }
    parser.feed(std::string_view(body).substr(from));
    parser.finish();
    return record.parts;
}

// A body whose data holds near-delimiters: the boundary without CRLF, CRLF and half the boundary, "--"
// runs, and a part without data.
const std::string kBoundary = "b0und4ry";
const std::string kFirst = "DICM--b0und4ry in data\r\n--b0und\r\n-\r\n--b0und4r";
const std::string kSecond;  // empty part
const std::string kThird = std::string("\0\r\n\r\n--\0", 8) + "--b0und4ry";

std::string sample_body() {
    std::string body = "preamble, ignored\r\n";
    append_part(body, kBoundary, "application/dicom", "", kFirst);
    append_part(body, kBoundary, "application/dicom", "/x", kSecond);
    append_part(body, kBoundary, "application/octet-stream", "", kThird);
    close_multipart(body, kBoundary);
    return body + "epilogue, ignored --b0und4ry\r\n";
}

std::vector<Part> expected_parts() {
    return {Part{{{"content-type", "application/dicom"}}, kFirst, true},
            Part{{{"content-type", "application/dicom"}, {"content-location", "/x"}}, kSecond, true},
            Part{{{"content-type", "application/octet-stream"}}, kThird, true}};
}

TEST(MultipartStream, WholeBodyGivesEveryPartWithItsHeaders) {
    EXPECT_EQ(parse_in_pieces(sample_body(), kBoundary, {}), expected_parts());
}

TEST(MultipartStream, EverySplitPointGivesTheSameParts) {
    const std::string body = sample_body();
    for (std::size_t cut = 0; cut <= body.size(); ++cut)
        ASSERT_EQ(parse_in_pieces(body, kBoundary, {cut}), expected_parts()) << "split at " << cut;
}

TEST(MultipartStream, EveryPairOfSplitPointsAroundEachDelimiterGivesTheSameParts) {
    // Two cuts inside or around each delimiter: the delimiter arriving in three pieces.
    const std::string body = sample_body();
    const std::string delimiter = "\r\n--" + kBoundary;
    for (std::size_t at = body.find(delimiter); at != std::string::npos; at = body.find(delimiter, at + 1))
        for (std::size_t a = at; a <= at + delimiter.size() + 2; ++a)
            for (std::size_t b = a; b <= at + delimiter.size() + 2 && b <= body.size(); ++b)
                ASSERT_EQ(parse_in_pieces(body, kBoundary, {a, b}), expected_parts()) << at << ": " << a << "," << b;
}

TEST(MultipartStream, OneByteAtATimeGivesTheSameParts) {
    const std::string body = sample_body();
    std::vector<std::size_t> cuts;
    for (std::size_t i = 1; i < body.size(); ++i) cuts.push_back(i);
    EXPECT_EQ(parse_in_pieces(body, kBoundary, cuts), expected_parts());
}

TEST(MultipartStream, ABodyOpeningWithItsDelimiterNeedsNoPreamble) {
    std::string body;
    append_part(body, "b", "application/dicom", "", "xyz");
    close_multipart(body, "b");
    const auto parts = parse_in_pieces(body, "b", {1});
    ASSERT_EQ(parts.size(), 1u);
    EXPECT_EQ(parts[0].body, "xyz");
}

TEST(MultipartStream, DataIsHandedOnAsItArrivesNotHeldUntilThePartEnds) {
    Record record;
    MultipartStreamParser parser("b", record);
    parser.feed("--b\r\nContent-Type: application/dicom\r\n\r\n");
    parser.feed(std::string(100'000, 'd'));
    ASSERT_EQ(record.parts.size(), 1u);
    // All but what could be the start of a delimiter ("\r\n--b" minus one byte).
    EXPECT_GE(record.parts[0].body.size(), 100'000u - 4);
    EXPECT_FALSE(record.parts[0].ended);
}

void expect_malformed(const std::string& body, const std::string& boundary, const std::string& reason) {
    for (const std::size_t cut : {std::size_t(0), body.size() / 2}) {
        {
            const test::ThrownError e = test::error_of([&] { parse_in_pieces(body, boundary, {cut}); });
            EXPECT_EQ(e.code, ErrorCode::InvalidArgument);
            EXPECT_EQ(http_status(e.code), 400);
            EXPECT_NE(e.message.find(reason), std::string::npos) << e.message;
        }
    }
}

TEST(MultipartStream, MalformedBodiesAre400WithTheirReason) {
    expect_malformed("no delimiter here", "b", "does not contain its boundary");
    expect_malformed("--b", "b", "ends after a boundary");
    expect_malformed("--b\r\nContent-Type: application/dicom\r\n", "b", "part headers do not end");
    expect_malformed("--b\r\nContent-Type: application/dicom\r\n\r\ndata without an end", "b",
                     "not closed by its boundary");
    // The boundary inside data without its CRLF closes nothing.
    expect_malformed("--b\r\n\r\ndata--b--\r\n", "b", "not closed by its boundary");
    expect_malformed("--b\r\nX-Pad: " + std::string(MultipartStreamParser::kMaxPartHeaderBytes, 'p') + "\r\n\r\n", "b",
                     "part headers exceed");
    expect_malformed("--b" + std::string(5000, ' '), "b", "boundary line does not end");
    Record record;
    EXPECT_THROW(MultipartStreamParser("", record), Error);
}

TEST(MultipartStream, ParseMultipartReadsHeldBodiesTheSameWay) {
    const auto parts = parse_multipart(sample_body(), kBoundary);
    const auto expected = expected_parts();
    ASSERT_EQ(parts.size(), expected.size());
    for (std::size_t i = 0; i < parts.size(); ++i) {
        EXPECT_EQ(parts[i].headers, expected[i].headers);
        EXPECT_EQ(parts[i].body, expected[i].body);
    }
}

}  // namespace
