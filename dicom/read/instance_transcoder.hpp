// A stored instance rewritten in another transfer syntax, for a peer that does not accept the one it is
// stored in (C-GET and C-MOVE sub-operations, forwarding, WADO-RS application/dicom). The pixel data is
// decoded frame by frame through InstanceFrames::decoded_frame (so every syntax dicom/read decodes can be
// transcoded) and written as native Pixel Data; only one decoded frame is held in memory at a time, the
// rest of the data set is copied element by element (large values read from the source file as they are
// written). A GB-sized level costs one frame of memory and its uncompressed size on disk or on the wire.
//
// What changes besides the Pixel Data: the transfer syntax in the meta header; Photometric Interpretation
// RGB for colour frames decoded from JPEG or JPEG 2000 (their decoders return RGB), Planar Configuration 0;
// the offset tables of encapsulated Pixel Data are dropped, as is anything after Pixel Data (Data Set
// Trailing Padding, Digital Signatures: a signature over the old encoding would no longer verify).
// A lossy source keeps what it went through (PS3.3 C.7.6.1.1.5, dicom/core/lossy_history.hpp): Lossy
// Image Compression "01" with its methods and ratios, the ones the transfer syntax implies added when the
// source did not record them. SOP Instance UID and everything else stay: a transfer syntax change is no new
// instance.
#pragma once

#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <string_view>

namespace scalestain {

// Receives the bytes of the Part 10 file being written, in order, in pieces of at most a frame (or 64 KiB
// of header). An exception it throws stops the transcoding and is passed on.
using TranscodeSink = std::function<void(std::span<const std::uint8_t> bytes)>;

// Whether transcode_instance writes `target_syntax_uid` from a source in any other syntax: Explicit and
// Implicit VR Little Endian. Thread-safe, never throws.
bool is_transcode_target(std::string_view target_syntax_uid) noexcept;

// Writes the instance at `source_path` in `target_syntax_uid` to `sink` as a Part 10 file (preamble, meta
// header, data set). A source already in that syntax is passed on byte for byte. Returns the number of bytes
// written. Throws Error(Unsupported) naming both syntaxes when the target is no transcode target, or the
// source's pixel data cannot be decoded (a syntax or sample layout dicom/read does not decode) or would
// exceed the 4 GiB a native Pixel Data element holds; Error(Io) when the source cannot be read;
// Error(CorruptData) when its frames do not decode. Thread-safe (each call opens its own file).
std::uint64_t transcode_instance(const std::string& source_path, std::string_view target_syntax_uid,
                                 const TranscodeSink& sink);

// transcode_instance into a new file at `out_path` (replaced if present; removed again when transcoding
// fails). Throws as above, and Error(Io) when `out_path` cannot be written.
std::uint64_t transcode_instance(const std::string& source_path, std::string_view target_syntax_uid,
                                 const std::string& out_path);

}  // namespace scalestain
