// Encoders of 8-bit grayscale frames for the pixel data of derived instances, one per transfer syntax the
// writer offers. An encoder is not thread-safe (it may keep scratch buffers); use one per thread.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "pipeline/image.hpp"

namespace scalestain {

// Encoding one 256x256 importance tile, one core (2.1 GHz, machine shared: numbers within ~2x), with the
// writer's encoders; "real" is the mean over the four tiles of the H-DAB DAB map of tests/data/skimage_ihc.png
// (dense tissue, 30 % of pixels 0), "sparse" a tile that is 0 but for four bright disks (a sparse stain):
//
//   codec          real: Mpixel/s  bytes (of raw)     sparse: Mpixel/s  bytes (of raw)
//   uncompressed         ~25000   65536 (100 %)              ~28000   65536 (100 %)
//   rle                 540-1300  49553 (75.6 %)         5500-12000    2212 (3.4 %)
//   jpegls                12-18   29279 (44.7 %)            150-250     596 (0.9 %)
//   j2k                   5-6.6   30732 (46.9 %)              27-39    2108 (3.2 %)
//   j2k, all-zero tile   ~70000     104 (0.2 %)       (one codestream per tile size, made once)
//   htj2k                    82   31006 (47.3 %)                287    2418 (3.7 %)   (j2k 12 / 62 in that run)
//
// (tests/bench/bench_codec_rle.cpp repeats the RLE, native and JPEG 2000 rows.) RLE is by far the fastest,
// but the open WSI viewers do not decode it: Orthanc's WSI plugin answers its tiles with HTTP 500, and
// dicom-microscopy-viewer (Slim) draws RLE bytes as raw pixels, a black map with no error
// (tests/integration/test_orthanc_wsi_tiles.py and tests/browser/test_viewer_dicomweb.py show both). JPEG 2000
// lossless is the one lossless syntax every target decodes (Orthanc's WSI plugin, dicom-microscopy-viewer,
// DCMTK with an add-on codec, GDCM, pydicom), hence the default; it costs little on sparse maps, whose empty
// tiles are one cached codestream. RLE stays an option for archives that only store.
// HTJ2K (Htj2kLossless) codes 7x (dense) to 5x (sparse) faster than JPEG 2000 for about 6-20 % more bytes,
// but DCMTK 3.6.7 knows no HTJ2K transfer syntax (the writer names it itself, instance_file.hpp) and
// cannot send it over DIMSE, and no viewer was tried with it: for `scalestain convert` only.
enum class FrameCodec {
    Uncompressed,      // Explicit VR Little Endian, native pixel data
    Jpeg2000Lossless,  // JPEG 2000 Image Compression (Lossless Only)
    JpegLsLossless,    // JPEG-LS Lossless Image Compression
    JpegBaseline,      // JPEG Baseline (Process 1): lossy, at a chosen quality
    RleLossless,       // RLE Lossless (PS3.5 Annex G): PackBits, pipeline/codecs/codec_rle.hpp
    Htj2kLossless,     // High-Throughput JPEG 2000 Lossless (1.2.840.10008.1.2.4.201): OpenJPH, codec_htj2k.hpp
};

// The codec of derived frames when none is chosen (see above).
inline constexpr FrameCodec kDefaultFrameCodec = FrameCodec::Jpeg2000Lossless;
// The quality of JpegBaseline frames when none is chosen.
inline constexpr int kDefaultJpegQuality = 90;

// "uncompressed", "j2k", "jpegls", "jpeg", "rle", "htj2k": the names used by options and logs.
std::string_view to_string(FrameCodec codec) noexcept;
// The codec named `name` (as to_string, case-sensitive). Throws Error(InvalidArgument) listing the names.
FrameCodec frame_codec_from_string(std::string_view name);

// The transfer syntax UID that frames encoded with `codec` are stored in.
std::string_view transfer_syntax_uid(FrameCodec codec) noexcept;
bool is_encapsulated(FrameCodec codec) noexcept;
bool is_lossy(FrameCodec codec) noexcept;
// Lossy Image Compression Method (0028,2114) of a lossy codec ("ISO_10918_1"); empty for lossless ones.
std::string_view lossy_method(FrameCodec codec) noexcept;

class FrameEncoder {
public:
    virtual ~FrameEncoder() = default;
    // Encodes `tile` (any size up to 65535 x 65535, stride allowed) and replaces `out` with the bytes of
    // one frame: raw rows for Uncompressed, a complete codestream otherwise (for RLE the frame of PS3.5 G.5;
    // not padded to even length).
    // Throws Error(Internal) when the codec library fails.
    virtual void encode(ConstGrayView tile, std::vector<std::uint8_t>& out) = 0;
};

// An encoder for `codec`; `jpeg_quality` (1..100) is used by JpegBaseline only. `stored_bits` 16 stores each
// 8-bit sample in a 16-bit word (Bits Allocated and Stored 16, as a Parametric Map's integer pixels must
// be): little-endian words for Uncompressed, a codestream of precision 16 for Jpeg2000Lossless and
// Htj2kLossless; the other codecs store 8 bits only.
// Throws Error(InvalidArgument) for a quality out of range, a value outside the enum or stored_bits other
// than 8 or 16, Error(Unsupported) for 16 stored bits with a codec other than those two.
std::unique_ptr<FrameEncoder> make_frame_encoder(FrameCodec codec, int jpeg_quality = kDefaultJpegQuality,
                                                 int stored_bits = 8);
// Whether make_frame_encoder writes `codec` with 16 stored bits.
bool encodes_16_bits(FrameCodec codec) noexcept;

}  // namespace scalestain
