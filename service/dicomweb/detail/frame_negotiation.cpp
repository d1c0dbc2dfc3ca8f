#include "service/dicomweb/detail/frame_negotiation.hpp"

#include <algorithm>
#include <charconv>
#include <cctype>

#include "pipeline/base/error.hpp"
#include "service/dicomweb/detail/web_common.hpp"
#include "service/dicomweb/multipart.hpp"

namespace scalestain::dicomweb {

std::string frame_media_type(const std::string& ts) {
    if (ts == "1.2.840.10008.1.2.4.50" || ts == "1.2.840.10008.1.2.4.51" || ts == "1.2.840.10008.1.2.4.57" ||
        ts == "1.2.840.10008.1.2.4.70")
        return "image/jpeg";
    if (ts == "1.2.840.10008.1.2.4.80" || ts == "1.2.840.10008.1.2.4.81") return "image/jls";
    if (ts == "1.2.840.10008.1.2.4.90" || ts == "1.2.840.10008.1.2.4.91") return "image/jp2";
    if (ts == "1.2.840.10008.1.2.4.92" || ts == "1.2.840.10008.1.2.4.93") return "image/jpx";
    if (ts == "1.2.840.10008.1.2.5") return "image/dicom-rle";
    return "application/octet-stream";
}

bool browser_decodable(const std::string& ts) {
    return ts == "1.2.840.10008.1.2" || ts == kExplicitLittle || ts == kJpegBaseline || ts == kJ2kLossless ||
           ts == "1.2.840.10008.1.2.4.91" || ts == "1.2.840.10008.1.2.5";
}

std::optional<FrameChoice> choose_frames(const std::string& accept, const std::string& stored_ts, bool encapsulated,
                                         bool eight_bit) {
    const std::string stored_type = encapsulated ? frame_media_type(stored_ts) : "application/octet-stream";
    const FrameChoice stored{FrameCoding::Stored, stored_type, stored_ts};
    const FrameChoice native{encapsulated ? FrameCoding::Native : FrameCoding::Stored, "application/octet-stream",
                             kExplicitLittle};
    // A syntax named explicitly: the stored bytes, or one this server encodes.
    const auto named = [&](const std::string& ts) -> std::optional<FrameChoice> {
        if (ts == stored_ts) return stored;
        if (ts == kExplicitLittle) return native;
        if (ts == kJpegBaseline && eight_bit) return FrameChoice{FrameCoding::JpegBaseline, "image/jpeg", ts};
        if (ts == kJ2kLossless && eight_bit) return FrameChoice{FrameCoding::J2kLossless, "image/jp2", ts};
        return std::nullopt;
    };
    for (const MediaType& range : parse_accept(accept)) {
        if (range.q <= 0) continue;
        std::string type = range.type;
        const std::string ts = range.param("transfer-syntax");
        if (type == "multipart/related") {
            type = range.param("type");
            if (type.empty()) type = "*/*";
            std::transform(type.begin(), type.end(), type.begin(),
                           [](unsigned char c) { return char(std::tolower(c)); });
        }
        std::optional<FrameChoice> choice;
        if (type == "*/*" || type == "*") {
            choice = ts.empty() || ts == "*" ? (browser_decodable(stored_ts) ? stored : native) : named(ts);
        } else if (type == "application/octet-stream") {
            if (ts == "*") choice = browser_decodable(stored_ts) || !encapsulated ? stored : native;
            else if (ts.empty()) choice = native;
            else choice = named(ts);
            // Encapsulated bytes keep the stored media type's syntax but travel as octet-stream.
            if (choice) choice->media_type = "application/octet-stream";
        } else if (type == "image/*") {
            if (ts.empty() || ts == "*")
                choice = encapsulated && browser_decodable(stored_ts) ? stored : named(kJ2kLossless);
            else if (const auto c = named(ts); c && c->media_type != "application/octet-stream") choice = c;
        } else if (type == "image/jpeg" || type == "image/jp2") {
            // PS3.18 Table 8.7.3-5: the default syntax of each type, or one of that type.
            const std::string wanted = ts.empty() ? (type == "image/jpeg" ? kJpegBaseline : kJ2kLossless) : ts;
            if (const auto c = named(wanted == "*" ? stored_ts : wanted); c && c->media_type == type) choice = c;
        } else if (type == stored_type || (type == "image/jpx" && stored_type == "image/jp2")) {
            if (ts.empty() || ts == "*" || ts == stored_ts) choice = FrameChoice{FrameCoding::Stored, type, stored_ts};
        }
        if (choice) return choice;
    }
    return std::nullopt;
}

std::vector<int> frame_list(const std::string& text) {
    std::vector<int> frames;
    std::size_t start = 0;
    while (start <= text.size()) {
        const std::size_t comma = text.find(',', start);
        const std::string one = text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
        start = comma == std::string::npos ? text.size() + 1 : comma + 1;
        int n = 0;
        const auto [end, ec] = std::from_chars(one.data(), one.data() + one.size(), n);
        if (one.empty() || ec != std::errc{} || end != one.data() + one.size() || n < 1)
            throw Error(ErrorCode::InvalidArgument,
                        "frame list '" + text + "' must be positive numbers separated by ','");
        frames.push_back(n);
    }
    return frames;
}

}  // namespace scalestain::dicomweb
