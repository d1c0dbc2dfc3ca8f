#include "dicom/read/instance_frames.hpp"

#include <cstring>
#include <mutex>
#include <optional>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfcache.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcpixel.h>
#include <dcmtk/dcmdata/dcpixseq.h>
#include <dcmtk/dcmdata/dcpxitem.h>
#include <dcmtk/dcmdata/dcxfer.h>

#include "dicom/core/dcmtk_util.hpp"
#include "dicom/core/transfer_syntax.hpp"
#include "dicom/read/detail/encapsulated_fragments.hpp"
#include "dicom/read/detail/frame_decode.hpp"
#include "dicom/read/fragment_index.hpp"
#include "dicom/read/fragment_reader.hpp"
#include "dicom/read/jpeg_colour_rule.hpp"
#include "pipeline/codecs/codec_j2k.hpp"
#include "pipeline/codecs/codec_jpeg.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

constexpr Uint32 kMaxReadLength = 256;  // fragments stay in the file

}  // namespace

struct InstanceFrames::State {
    std::mutex mutex;
    std::string path;
    DcmFileFormat file;
    DcmFileCache cache;
    DcmPixelData* pixel_data = nullptr;
    DcmPixelSequence* fragments = nullptr;
    PixelEncoding encoding = PixelEncoding::Unsupported;
    FragmentIndex index;
    std::optional<FragmentReader> reader;
    std::string transfer_syntax_uid;
    std::string photometric;
    int frames = 1, rows = 0, columns = 0, samples = 1, bits = 8, planar = 0;

    std::size_t native_bytes() const {
        return std::size_t(rows) * std::size_t(columns) * std::size_t(samples) * std::size_t((bits + 7) / 8);
    }

    void check_frame(int frame) const {
        if (frame < 1 || frame > frames)
            throw Error(ErrorCode::InvalidArgument,
                        "frame " + std::to_string(frame) + " is outside 1.." + std::to_string(frames));
    }

    std::vector<std::uint8_t> fragments_of(int frame) {
        std::vector<std::uint8_t> bytes;
        const FragmentRange range = index.frames.at(std::size_t(frame - 1));
        if (reader) {
            reader->read(range, bytes);
            return bytes;
        }
        for (Uint32 i = range.first_item; i < range.first_item + range.item_count; ++i) {
            DcmPixelItem* item = index.items.at(i);
            const Uint32 length = item->getLength();
            const std::size_t at = bytes.size();
            bytes.resize(at + length);
            if (length > 0)
                dcmtk::check(item->getPartialValue(bytes.data() + at, 0, length, &cache),
                             "fragment " + std::to_string(i), ErrorCode::Io);
        }
        return bytes;
    }

    std::vector<std::uint8_t> native_frame(int frame) {
        const std::size_t size = native_bytes();
        std::vector<std::uint8_t> bytes(size);
        const std::uint64_t offset = std::uint64_t(size) * std::uint64_t(frame - 1);
        if (offset + size > pixel_data->getLengthField())
            throw Error(ErrorCode::CorruptData, "Pixel Data ends before frame " + std::to_string(frame));
        dcmtk::check(pixel_data->getPartialValue(bytes.data(), Uint32(offset), Uint32(size), &cache),
                     "reading pixel data", ErrorCode::CorruptData);
        return bytes;
    }

    // Colour-by-plane samples to colour-by-pixel.
    std::vector<std::uint8_t> interleaved(std::vector<std::uint8_t> bytes) const {
        if (planar != 1 || samples != 3 || bits != 8) return bytes;
        const std::size_t n = std::size_t(rows) * std::size_t(columns);
        std::vector<std::uint8_t> out(bytes.size());
        for (std::size_t i = 0; i < n; ++i)
            for (std::size_t s = 0; s < 3; ++s) out[i * 3 + s] = bytes[s * n + i];
        return out;
    }

    template <typename Image>
    std::vector<std::uint8_t> image_bytes(const Image& image) const {
        if (image.width() != columns || image.height() != rows)
            throw Error(ErrorCode::CorruptData, "a frame of " + std::to_string(image.width()) + " x " +
                                                    std::to_string(image.height()) + " in an image of " +
                                                    std::to_string(columns) + " x " + std::to_string(rows));
        const auto* p = reinterpret_cast<const std::uint8_t*>(image.data());
        return std::vector<std::uint8_t>(p, p + image.size_bytes());
    }
};

InstanceFrames::InstanceFrames(const std::string& path) : state_(std::make_unique<State>()) {
    dcmtk::init_once();
    State& s = *state_;
    s.path = path;
    const OFCondition loaded = s.file.loadFile(path.c_str(), EXS_Unknown, EGL_noChange, kMaxReadLength, ERM_autoDetect);
    if (loaded.bad()) throw Error(ErrorCode::Io, path + ": " + loaded.text());
    DcmDataset& ds = *s.file.getDataset();
    s.transfer_syntax_uid = loaded_transfer_syntax(s.file);
    s.rows = int(dcmtk::get_int(ds, DCM_Rows).value_or(0));
    s.columns = int(dcmtk::get_int(ds, DCM_Columns).value_or(0));
    s.samples = int(dcmtk::get_int(ds, DCM_SamplesPerPixel).value_or(1));
    s.bits = int(dcmtk::get_int(ds, DCM_BitsAllocated).value_or(8));
    s.planar = int(dcmtk::get_int(ds, DCM_PlanarConfiguration).value_or(0));
    s.frames = int(dcmtk::get_int(ds, DCM_NumberOfFrames).value_or(1));
    s.photometric = dcmtk::get_string(ds, DCM_PhotometricInterpretation);
    if (s.frames < 1) s.frames = 1;
    DcmElement* element = nullptr;
    if (ds.findAndGetElement(DCM_PixelData, element).bad() || element == nullptr)
        throw Error(ErrorCode::CorruptData, path + ": no Pixel Data");
    s.pixel_data = static_cast<DcmPixelData*>(element);
    s.encoding = transfer_syntax_kind(s.transfer_syntax_uid);
    // DcmXfer knows no HTJ2K syntax (DCMTK 3.6.7): those are encapsulated too.
    if (DcmXfer(s.transfer_syntax_uid.c_str()).isEncapsulated() || s.encoding == PixelEncoding::Htj2k) {
        try {
            s.fragments = &encapsulated_fragments(*s.pixel_data, s.transfer_syntax_uid);
        } catch (const Error& e) {
            throw Error(e.code(), path + ": " + e.what());
        }
        // The codec's start markers only matter for JPEG and JPEG 2000; others need an offset table or one
        // fragment per frame.
        s.index = index_fragments(*s.fragments, ds, s.frames, s.encoding, s.cache);
        s.reader = FragmentReader::open(path, s.index);
    } else if (s.encoding != PixelEncoding::Native) {
        throw Error(ErrorCode::Unsupported, path + ": transfer syntax " + s.transfer_syntax_uid + " is not supported");
    }
}

InstanceFrames::~InstanceFrames() = default;

const std::string& InstanceFrames::transfer_syntax_uid() const noexcept { return state_->transfer_syntax_uid; }
int InstanceFrames::number_of_frames() const noexcept { return state_->frames; }
bool InstanceFrames::encapsulated() const noexcept { return state_->fragments != nullptr; }
int InstanceFrames::rows() const noexcept { return state_->rows; }
int InstanceFrames::columns() const noexcept { return state_->columns; }
int InstanceFrames::samples_per_pixel() const noexcept { return state_->samples; }
int InstanceFrames::bits_allocated() const noexcept { return state_->bits; }

std::vector<std::uint8_t> InstanceFrames::stored_frame(int frame) {
    State& s = *state_;
    std::lock_guard lock(s.mutex);
    s.check_frame(frame);
    return s.fragments ? s.fragments_of(frame) : s.native_frame(frame);
}

std::vector<std::uint8_t> InstanceFrames::decoded_frame(int frame) {
    State& s = *state_;
    std::lock_guard lock(s.mutex);
    s.check_frame(frame);
    switch (s.encoding) {
        case PixelEncoding::Native:
            return s.interleaved(s.native_frame(frame));
        case PixelEncoding::JpegBaseline: {
            const std::vector<std::uint8_t> bytes = s.fragments_of(frame);
            JpegDecoder jpeg;
            JpegDecodeOptions options;
            if (s.samples == 1) return s.image_bytes(jpeg.decode_gray(bytes, options));
            options.components = jpeg_components_of(bytes, s.photometric);
            return s.image_bytes(jpeg.decode_rgb(bytes, options));
        }
        case PixelEncoding::Jpeg2000:
        case PixelEncoding::Htj2k: {
            const bool ht = s.encoding == PixelEncoding::Htj2k;
            const std::vector<std::uint8_t> bytes = s.fragments_of(frame);
            if (s.samples == 1) return s.image_bytes(ht ? decode_htj2k_gray_frame(bytes) : decode_j2k_gray(bytes));
            RgbImage rgb(s.columns, s.rows);
            (ht ? decode_htj2k_frame : decode_j2k_frame)(bytes, s.photometric, rgb.view());
            return s.image_bytes(rgb);
        }
        case PixelEncoding::JpegLs:
        case PixelEncoding::Rle: {
            const std::size_t size = s.native_bytes();
            std::vector<std::uint8_t> bytes(size + (size & 1));
            Uint32 start = s.index.frames.at(std::size_t(frame - 1)).first_item;
            OFString colour_model;
            dcmtk::check(s.pixel_data->getUncompressedFrame(s.file.getDataset(), Uint32(frame - 1), start, bytes.data(),
                                                            Uint32(bytes.size()), colour_model, &s.cache),
                         "decoding frame " + std::to_string(frame));
            bytes.resize(size);
            return s.interleaved(std::move(bytes));
        }
        case PixelEncoding::Unsupported:
            break;
    }
    throw Error(ErrorCode::Unsupported, "transfer syntax " + s.transfer_syntax_uid + " cannot be decoded");
}

}  // namespace scalestain
