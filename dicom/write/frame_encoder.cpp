#include "dicom/write/frame_encoder.hpp"

#include <cstring>
#include <span>
#include <mutex>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdatset.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcpixel.h>
#include <dcmtk/dcmdata/dcpixseq.h>
#include <dcmtk/dcmdata/dcpxitem.h>
#include <dcmtk/dcmdata/dcuid.h>
#include <dcmtk/dcmjpls/djencode.h>
#include <dcmtk/dcmjpls/djrparam.h>

#include "dicom/core/dcmtk_util.hpp"
#include "dicom/write/detail/wsi_dataset_common.hpp"
#include "dicom/core/transfer_syntax.hpp"
#include "pipeline/codecs/codec_htj2k.hpp"
#include "pipeline/codecs/codec_j2k.hpp"
#include "pipeline/codecs/codec_jpeg.hpp"
#include "pipeline/codecs/codec_rle.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

void copy_rows(ConstGrayView tile, std::vector<std::uint8_t>& out) {
    out.resize(tile.pixel_count());
    for (int y = 0; y < tile.height(); ++y)
        std::memcpy(out.data() + std::size_t(y) * std::size_t(tile.width()), tile.row(y), std::size_t(tile.width()));
}

class UncompressedEncoder final : public FrameEncoder {
public:
    void encode(ConstGrayView tile, std::vector<std::uint8_t>& out) override { copy_rows(tile, out); }
};

// 8-bit samples as 16-bit little-endian words.
class Uncompressed16Encoder final : public FrameEncoder {
public:
    void encode(ConstGrayView tile, std::vector<std::uint8_t>& out) override {
        out.assign(tile.pixel_count() * 2, 0);
        std::uint8_t* word = out.data();
        for (int y = 0; y < tile.height(); ++y)
            for (const std::uint8_t v : std::span(tile.row(y), std::size_t(tile.width()))) {
                word[0] = v;
                word += 2;
            }
    }
};

class JpegBaselineEncoder final : public FrameEncoder {
public:
    explicit JpegBaselineEncoder(int quality) : quality_(quality) {}
    void encode(ConstGrayView tile, std::vector<std::uint8_t>& out) override {
        JpegEncodeOptions options;
        options.quality = quality_;
        out = encoder_.encode(tile, options);
    }

private:
    JpegEncoder encoder_;
    int quality_;
};

// Whether at least a quarter of the tile's pixels hold stain.
bool dense(ConstGrayView tile) {
    std::size_t stained = 0;
    for (int y = 0; y < tile.height(); ++y) {
        const std::uint8_t* row = tile.row(y);
        for (int x = 0; x < tile.width(); ++x) stained += row[x] != 0;
    }
    return stained * 4 >= tile.pixel_count();
}

// Dense map tiles (stained tissue) are coded with BYPASS, a quarter faster for 1 % more bytes; sparse ones
// (a few stained cells, the common case of the stains Scale Stain is for) without, which keeps them small.
// The choice depends on the tile's pixels only, so the output stays the same at any thread count.
class Jpeg2000LosslessEncoder final : public FrameEncoder {
public:
    explicit Jpeg2000LosslessEncoder(int precision) : precision_(precision) {}
    void encode(ConstGrayView tile, std::vector<std::uint8_t>& out) override {
        J2kEncodeOptions options;
        options.lossless = true;
        options.bypass = dense(tile);
        options.precision = precision_;
        out = encode_j2k(tile, options);
    }

private:
    int precision_;
};

// HTJ2K needs no per-tile choice: its block coder is one pass per bit-plane group, as fast on sparse tiles as
// on dense ones.
class Htj2kLosslessEncoder final : public FrameEncoder {
public:
    explicit Htj2kLosslessEncoder(int precision) : precision_(precision) {}
    void encode(ConstGrayView tile, std::vector<std::uint8_t>& out) override {
        Htj2kEncodeOptions options;
        options.precision = precision_;
        out = encode_htj2k(tile, options);
    }

private:
    int precision_;
};

class RleEncoder final : public FrameEncoder {
public:
    void encode(ConstGrayView tile, std::vector<std::uint8_t>& out) override { encode_rle(tile, out); }
};

// DCMTK's JPEG-LS encoder works on datasets: each frame goes through a one-frame dataset whose pixel data
// is recompressed, and the codestream is taken from its fragments.
class JpegLsEncoder final : public FrameEncoder {
public:
    JpegLsEncoder() {
        static std::once_flag registered;
        std::call_once(registered, [] { DJLSEncoderRegistration::registerCodecs(); });
    }

    void encode(ConstGrayView tile, std::vector<std::uint8_t>& out) override {
        using dcmtk::check_internal;
        copy_rows(tile, raw_);
        DcmDataset frame;
        put_image_pixel(frame, 1, "MONOCHROME2", tile.width(), tile.height());
        check_internal(frame.putAndInsertUint8Array(DCM_PixelData, raw_.data(), raw_.size()), "JPEG-LS frame pixels");

        const DJLSRepresentationParameter lossless(0, OFTrue);
        check_internal(frame.chooseRepresentation(EXS_JPEGLSLossless, &lossless), "JPEG-LS encoding");
        DcmElement* element = nullptr;
        check_internal(frame.findAndGetElement(DCM_PixelData, element), "JPEG-LS pixel data");
        DcmPixelSequence* fragments = nullptr;
        check_internal(static_cast<DcmPixelData*>(element)->getEncapsulatedRepresentation(EXS_JPEGLSLossless, &lossless,
                                                                                          fragments),
                       "JPEG-LS fragments");
        if (fragments == nullptr) throw Error(ErrorCode::Internal, "JPEG-LS encoding produced no fragments");
        out.clear();
        // Item 0 is the offset table; the codestream may be split over the following ones.
        for (unsigned long i = 1; i < fragments->card(); ++i) {
            DcmPixelItem* item = nullptr;
            check_internal(fragments->getItem(item, i), "JPEG-LS fragment");
            Uint8* bytes = nullptr;
            check_internal(item->getUint8Array(bytes), "JPEG-LS fragment bytes");
            out.insert(out.end(), bytes, bytes + item->getLength());
        }
        // DCMTK pads an odd-length codestream to even length with a byte it leaves uninitialised, which
        // would make identical tiles differ: the codestream ends at its EOI marker, and the pixel data
        // writer pads with a zero.
        if (out.size() >= 3 && out[out.size() - 3] == 0xFF && out[out.size() - 2] == 0xD9) out.pop_back();
    }

private:
    std::vector<std::uint8_t> raw_;
};

}  // namespace

std::string_view to_string(FrameCodec codec) noexcept {
    switch (codec) {
        case FrameCodec::Uncompressed:
            return "uncompressed";
        case FrameCodec::Jpeg2000Lossless:
            return "j2k";
        case FrameCodec::JpegLsLossless:
            return "jpegls";
        case FrameCodec::JpegBaseline:
            return "jpeg";
        case FrameCodec::RleLossless:
            return "rle";
        case FrameCodec::Htj2kLossless:
            return "htj2k";
    }
    return "uncompressed";
}

FrameCodec frame_codec_from_string(std::string_view name) {
    for (FrameCodec c : {FrameCodec::Uncompressed, FrameCodec::Jpeg2000Lossless, FrameCodec::JpegLsLossless,
                         FrameCodec::JpegBaseline, FrameCodec::RleLossless, FrameCodec::Htj2kLossless})
        if (to_string(c) == name) return c;
    throw Error(ErrorCode::InvalidArgument,
                "unknown frame codec '" + std::string(name) + "' (known: uncompressed, j2k, jpegls, jpeg, rle, htj2k)");
}

std::string_view transfer_syntax_uid(FrameCodec codec) noexcept {
    switch (codec) {
        case FrameCodec::Uncompressed:
            return UID_LittleEndianExplicitTransferSyntax;
        case FrameCodec::Jpeg2000Lossless:
            return UID_JPEG2000LosslessOnlyTransferSyntax;
        case FrameCodec::JpegLsLossless:
            return UID_JPEGLSLosslessTransferSyntax;
        case FrameCodec::JpegBaseline:
            return UID_JPEGProcess1TransferSyntax;
        case FrameCodec::RleLossless:
            return UID_RLELosslessTransferSyntax;
        case FrameCodec::Htj2kLossless:
            return kHtj2kLosslessUid;
    }
    return UID_LittleEndianExplicitTransferSyntax;
}

bool is_encapsulated(FrameCodec codec) noexcept { return codec != FrameCodec::Uncompressed; }
bool is_lossy(FrameCodec codec) noexcept { return codec == FrameCodec::JpegBaseline; }

std::string_view lossy_method(FrameCodec codec) noexcept {
    return codec == FrameCodec::JpegBaseline ? "ISO_10918_1" : "";
}

bool encodes_16_bits(FrameCodec codec) noexcept {
    return codec == FrameCodec::Uncompressed || codec == FrameCodec::Jpeg2000Lossless ||
           codec == FrameCodec::Htj2kLossless;
}

std::unique_ptr<FrameEncoder> make_frame_encoder(FrameCodec codec, int jpeg_quality, int stored_bits) {
    if (stored_bits != 8 && stored_bits != 16)
        throw Error(ErrorCode::InvalidArgument, "frames store 8 or 16 bits, not " + std::to_string(stored_bits));
    if (stored_bits == 16) {
        if (codec == FrameCodec::Uncompressed) return std::make_unique<Uncompressed16Encoder>();
        if (codec == FrameCodec::Jpeg2000Lossless) return std::make_unique<Jpeg2000LosslessEncoder>(16);
        if (codec == FrameCodec::Htj2kLossless) return std::make_unique<Htj2kLosslessEncoder>(16);
        throw Error(ErrorCode::Unsupported, "the " + std::string(to_string(codec)) +
                                                " codec stores 8 bits only (16: uncompressed, j2k, htj2k)");
    }
    switch (codec) {
        case FrameCodec::Uncompressed:
            return std::make_unique<UncompressedEncoder>();
        case FrameCodec::JpegLsLossless:
            return std::make_unique<JpegLsEncoder>();
        case FrameCodec::JpegBaseline:
            if (jpeg_quality < 1 || jpeg_quality > 100)
                throw Error(ErrorCode::InvalidArgument,
                            "JPEG quality " + std::to_string(jpeg_quality) + " is not in 1..100");
            return std::make_unique<JpegBaselineEncoder>(jpeg_quality);
        case FrameCodec::Jpeg2000Lossless:
            return std::make_unique<Jpeg2000LosslessEncoder>(8);
        case FrameCodec::RleLossless:
            return std::make_unique<RleEncoder>();
        case FrameCodec::Htj2kLossless:
            return std::make_unique<Htj2kLosslessEncoder>(8);
    }
    throw Error(ErrorCode::InvalidArgument, "unknown frame codec " + std::to_string(int(codec)));
}

}  // namespace scalestain
