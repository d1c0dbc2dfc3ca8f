// The frames of one stored instance, one at a time, for retrieval (DICOMweb WADO-RS frames): as stored
// (the encapsulated fragments of the frame, or its native bytes) or decoded to native samples. Opens the
// file's header only; each frame read costs the bytes of that frame.
//
// Thread safety: the methods serialise on an internal mutex, so one InstanceFrames may be shared.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace scalestain {

class InstanceFrames {
public:
    // Opens the DICOM file at `path` (header and fragment offsets only). Throws Error(Io) when it cannot
    // be read, Error(CorruptData) when it has no Pixel Data or its fragments do not make its frames.
    explicit InstanceFrames(const std::string& path);
    ~InstanceFrames();
    InstanceFrames(const InstanceFrames&) = delete;
    InstanceFrames& operator=(const InstanceFrames&) = delete;

    const std::string& transfer_syntax_uid() const noexcept;
    int number_of_frames() const noexcept;
    bool encapsulated() const noexcept;
    int rows() const noexcept;
    int columns() const noexcept;
    int samples_per_pixel() const noexcept;
    int bits_allocated() const noexcept;

    // The bytes of frame `frame` (1-based) as stored: the concatenated fragments of an encapsulated
    // frame, the frame's slice of native Pixel Data. Throws Error(InvalidArgument) for a frame outside
    // 1..number_of_frames(), Error(CorruptData) / Error(Io) when it cannot be read.
    std::vector<std::uint8_t> stored_frame(int frame);

    // Frame `frame` decoded to native little-endian samples, interleaved (colour-by-pixel), rows x columns
    // x samples_per_pixel x bits_allocated/8 bytes: a native frame as stored, an 8-bit JPEG frame as RGB
    // (colour) or gray, JPEG 2000, JPEG-LS and RLE frames by their decoders. Throws as stored_frame, and
    // Error(Unsupported) for pixel data this reader cannot decode.
    std::vector<std::uint8_t> decoded_frame(int frame);

private:
    struct State;
    std::unique_ptr<State> state_;
};

}  // namespace scalestain
