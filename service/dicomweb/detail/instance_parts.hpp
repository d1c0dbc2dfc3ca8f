// The body of a WADO-RS retrieve of instances (PS3.18 10.4.1): multipart/related, one application/dicom
// part per instance, made while it is sent (HttpResponse::stream). One instance is open at a time and its
// bytes go out in pieces of kPieceBytes, so an answer of any number of instances, of any size, holds one
// piece of the stored file in memory; a transcoded instance (dicom/read/instance_transcoder.hpp) one decoded
// frame and the kPushedAhead bytes its transcoder may be ahead of the client (detail/pushed_pieces.hpp).
#pragma once

#include <cstddef>
#include <functional>
#include <string>
#include <vector>

namespace scalestain::dicomweb {

inline constexpr std::size_t kPieceBytes = 1 << 20;

struct InstancePart {
    std::string path;       // the stored Part 10 file
    std::string stored_ts;  // its transfer syntax
    std::string send_ts;    // the syntax it is sent in: stored_ts sends the stored bytes
    std::string location;   // the part's Content-Location: the instance's URL
};

// The next piece of a body, "" after the last.
using Pieces = std::function<std::string()>;

// Whether an instance stored in `stored_ts` can be sent in `wanted_ts`: a transcode target (Explicit or
// Implicit VR Little Endian) from a syntax whose frames dicom/read decodes.
bool can_transcode(const std::string& stored_ts, const std::string& wanted_ts);

// The pieces of the file at `path`, kPieceBytes at a time. Throws Error(NotFound) or Error(Io) (errno_code)
// when the file cannot be opened or read, when the piece is asked for.
Pieces file_pieces(const std::string& path);

// The pieces of the instance at `path` transcoded to `ts`, made while they are sent. A failure (frames that
// do not decode) is thrown by the piece that reaches it, cutting the answer off.
Pieces transcoded_pieces(const std::string& path, const std::string& ts);

// The multipart body of `parts` with kBoundary, each part's bytes read (or transcoded) only when its turn
// comes; the closing delimiter last, then "".
Pieces instance_parts(std::vector<InstancePart> parts);

}  // namespace scalestain::dicomweb
