// The frame decoders a stored slide's tiles go through, on arbitrary bytes: the first byte chooses the
// decoder (JPEG, JPEG 2000 or, with bit 3, HTJ2K as a WSI frame, RLE, native samples), the rest is the frame.
// scalestain::Error is their answer to bad input; anything else is a finding.
#include <span>

#include "dicom/read/detail/frame_decode.hpp"
#include "fuzz_target.hpp"
#include "pipeline/codecs/codec_jpeg.hpp"
#include "pipeline/codecs/codec_rle.hpp"
#include "pipeline/base/error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace scalestain;
    if (size < 1) return 0;
    const std::span<const std::uint8_t> frame(data + 1, size - 1);
    constexpr int kTile = 64;  // frames are decoded into tiles of their level's size
    try {
        switch (data[0] % 4) {
            case 0:
                (void)decode_jpeg_rgb(frame);
                break;
            case 1: {
                RgbImage tile(kTile, kTile);
                if (data[0] & 8) decode_htj2k_frame(frame, data[0] & 4 ? "YBR_FULL" : "RGB", tile.view());
                else decode_j2k_frame(frame, data[0] & 4 ? "YBR_FULL" : "RGB", tile.view());
                break;
            }
            case 2:
                (void)decode_rle_rgb(frame, kTile, kTile);
                break;
            default: {
                RgbImage tile(kTile, kTile);
                native_to_rgb(frame, data[0] & 4 ? "YBR_FULL_422" : "RGB", (data[0] >> 3) & 1, tile.view());
                break;
            }
        }
    } catch (const Error&) {}
    return 0;
}
