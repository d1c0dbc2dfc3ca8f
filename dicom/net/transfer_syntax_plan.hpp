// Which transfer syntaxes the C-STORE SCU proposes for a stored file, and which one it sends the file in once
// the peer has answered. Pure functions on UIDs (no DCMTK), shared by the store SCU and its tests, and by the
// daemon's configuration (destinations.NAME.transfer_syntaxes).
//
// A file always goes out either as stored (bit-preserving) or decoded to Explicit or Implicit VR Little
// Endian: nothing is ever re-compressed. Each syntax is proposed in its own presentation context, so the
// peer accepts or rejects each one, and the first accepted one in proposal order is used.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace scalestain {

inline constexpr std::string_view kExplicitVrLittleEndianUid = "1.2.840.10008.1.2.1";
inline constexpr std::string_view kImplicitVrLittleEndianUid = "1.2.840.10008.1.2";

// The UIDs of the names of destinations.NAME.transfer_syntaxes, in order, duplicates dropped. A name is a
// UID (digits and dots) or one of: "uncompressed" / "explicit" (Explicit VR Little Endian), "implicit"
// (Implicit VR Little Endian), "rle", "jpeg" (baseline and extended), "jpegls" (lossless and near-lossless),
// "j2k" (lossless and lossy). Case-insensitive. Throws Error(InvalidArgument) naming an unknown name.
std::vector<std::string> transfer_syntaxes_from_names(const std::vector<std::string>& names);

// Whether a file stored in `stored` can be decoded to uncompressed pixel data before sending: every syntax
// the slide reader decodes (uncompressed itself, RLE, JPEG baseline/extended, JPEG-LS and JPEG 2000; not
// JPEG lossless, which the node never accepts). Pure.
bool decodable_to_uncompressed(std::string_view stored) noexcept;

// The transfer syntaxes to propose for a file stored in `stored`, most wanted first, each to go in its own
// presentation context. Without a preference: the stored syntax, then Explicit and Implicit VR Little Endian
// (those two only when the file can be decoded to them). With one (UIDs, from the destination's
// configuration): the syntaxes of the preference the file can be sent in, in the preference's order; empty
// when none can (the file cannot go to that destination). Pure.
std::vector<std::string> syntaxes_to_propose(std::string_view stored, const std::vector<std::string>& preference = {});

// How a file stored in `stored` goes out, given the syntaxes proposed for it (most wanted first) and
// whether the peer accepted each (accepted(syntax)): the first accepted proposed syntax, and whether the
// file must be decoded to it first. nullopt when the peer accepted none. Pure.
struct SendSyntax {
    std::string syntax;
    bool transcode = false;  // decoded to `syntax` (uncompressed) rather than sent as stored
    bool operator==(const SendSyntax&) const = default;
};
template <class Accepted>
std::optional<SendSyntax> choose_send_syntax(std::string_view stored, const std::vector<std::string>& proposed,
                                             Accepted&& accepted) {
    for (const std::string& syntax : proposed)
        if (accepted(syntax)) return SendSyntax{syntax, syntax != stored};
    return std::nullopt;
}

}  // namespace scalestain
