#include "dicom/net/detail/transcode.hpp"

#include <cstring>
#include <span>
#include <vector>

#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcpixel.h>
#include <dcmtk/dcmdata/dcpixseq.h>
#include <dcmtk/dcmdata/dcpxitem.h>
#include <dcmtk/dcmdata/dcxfer.h>

#include "dicom/core/dcmtk_util.hpp"
#include "dicom/core/transfer_syntax.hpp"
#include "pipeline/codecs/codec_j2k.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

static_assert(sizeof(Rgb8) == 3, "RGB pixels are packed");

// The encapsulated frames of `pixels`: one fragment per frame, or the fragments of each frame found through
// the Basic Offset Table, or all fragments for a single frame.
std::vector<std::vector<std::uint8_t>> encapsulated_frames(DcmPixelSequence& sequence, long frames,
                                                           const std::string& path) {
    const unsigned long items = sequence.card();
    if (items < 2) throw Error(ErrorCode::CorruptData, path + ": encapsulated Pixel Data holds no fragment");
    std::vector<std::span<const std::uint8_t>> fragments;
    std::vector<Uint32> starts;  // of each fragment item, relative to the first one (as the offset table)
    Uint32 position = 0;
    for (unsigned long i = 1; i < items; ++i) {
        DcmPixelItem* item = nullptr;
        Uint8* bytes = nullptr;
        if (sequence.getItem(item, i).bad() || item->getUint8Array(bytes).bad())
            throw Error(ErrorCode::CorruptData, path + ": unreadable Pixel Data fragment " + std::to_string(i));
        fragments.emplace_back(bytes, item->getLength());
        starts.push_back(position);
        position += 8 + item->getLength();
    }
    std::vector<Uint32> offsets;
    DcmPixelItem* table = nullptr;
    Uint8* table_bytes = nullptr;
    if (sequence.getItem(table, 0).good() && table->getLength() >= 4 && table->getUint8Array(table_bytes).good()) {
        for (Uint32 i = 0; i + 4 <= table->getLength(); i += 4) {
            Uint32 offset = 0;
            std::memcpy(&offset, table_bytes + i, 4);  // little endian, as the host
            offsets.push_back(offset);
        }
    }
    std::vector<std::vector<std::uint8_t>> out;
    auto append = [&](std::size_t first, std::size_t end) {
        std::vector<std::uint8_t> frame;
        for (std::size_t f = first; f < end; ++f) frame.insert(frame.end(), fragments[f].begin(), fragments[f].end());
        out.push_back(std::move(frame));
    };
    if (std::size_t(frames) == fragments.size()) {
        for (std::size_t f = 0; f < fragments.size(); ++f) append(f, f + 1);
    } else if (frames == 1) {
        append(0, fragments.size());
    } else if (offsets.size() == std::size_t(frames)) {
        std::size_t f = 0;
        for (std::size_t k = 0; k < offsets.size(); ++k) {
            const Uint32 next = k + 1 < offsets.size() ? offsets[k + 1] : position;
            const std::size_t first = f;
            while (f < fragments.size() && starts[f] < next) ++f;
            if (first == f || starts[first] != offsets[k])
                throw Error(ErrorCode::CorruptData, path + ": Basic Offset Table does not match the fragments");
            append(first, f);
        }
    } else {
        throw Error(ErrorCode::Unsupported, path + ": " + std::to_string(fragments.size()) + " fragments for " +
                                                std::to_string(frames) + " frames and no usable Basic Offset Table");
    }
    return out;
}

// Replaces the JPEG 2000 Pixel Data of `ds` by the decoded frames.
void decode_j2k_pixel_data(DcmDataset& ds, const std::string& path) {
    const long rows = dcmtk::get_int(ds, DCM_Rows).value_or(0);
    const long columns = dcmtk::get_int(ds, DCM_Columns).value_or(0);
    const long samples = dcmtk::get_int(ds, DCM_SamplesPerPixel).value_or(1);
    const long bits = dcmtk::get_int(ds, DCM_BitsStored).value_or(0);
    const long frames = dcmtk::get_int(ds, DCM_NumberOfFrames).value_or(1);
    if ((samples != 1 && samples != 3) || bits != 8 || dcmtk::get_int(ds, DCM_BitsAllocated).value_or(0) != 8)
        throw Error(ErrorCode::Unsupported, path + ": JPEG 2000 Pixel Data of " + std::to_string(samples) +
                                                " samples of " + std::to_string(bits) +
                                                " bits cannot be decoded here (8-bit gray or RGB only)");
    if (rows < 1 || columns < 1 || frames < 1) throw Error(ErrorCode::CorruptData, path + ": no image geometry");
    DcmElement* element = nullptr;
    if (ds.findAndGetElement(DCM_PixelData, element).bad() || element == nullptr)
        throw Error(ErrorCode::CorruptData, path + ": no Pixel Data");
    DcmPixelSequence* sequence = nullptr;
    const DcmXfer xfer(ds.getOriginalXfer());
    if (static_cast<DcmPixelData*>(element)->getEncapsulatedRepresentation(xfer.getXfer(), nullptr, sequence).bad() ||
        sequence == nullptr)
        throw Error(ErrorCode::CorruptData, path + ": JPEG 2000 Pixel Data is not encapsulated");

    const std::size_t frame_bytes = std::size_t(rows) * std::size_t(columns) * std::size_t(samples);
    std::vector<Uint8> native;
    native.reserve(frame_bytes * std::size_t(frames));
    for (const std::vector<std::uint8_t>& frame : encapsulated_frames(*sequence, frames, path)) {
        const std::size_t before = native.size();
        if (samples == 1) {
            const GrayImage image = decode_j2k_gray(frame);
            if (image.width() == columns && image.height() == rows)
                native.insert(native.end(), image.data(), image.data() + image.size_bytes());
        } else {
            const RgbImage image = decode_j2k_rgb(frame);
            const auto* bytes = reinterpret_cast<const std::uint8_t*>(image.data());
            if (image.width() == columns && image.height() == rows)
                native.insert(native.end(), bytes, bytes + image.size_bytes());
        }
        if (native.size() - before != frame_bytes)
            throw Error(ErrorCode::CorruptData,
                        path + ": a JPEG 2000 frame is not " + std::to_string(columns) + "x" + std::to_string(rows));
    }
    if (native.size() % 2) native.push_back(0);  // OB values have an even length
    ds.findAndDeleteElement(DCM_PixelData);
    dcmtk::check_internal(ds.putAndInsertUint8Array(DCM_PixelData, native.data(), native.size()), "Pixel Data");
    if (samples == 3) {
        dcmtk::put(ds, DCM_PhotometricInterpretation, "RGB");
        dcmtk::put_u16(ds, DCM_PlanarConfiguration, 0);
    } else if (dcmtk::get_string(ds, DCM_PhotometricInterpretation) != "MONOCHROME1") {
        dcmtk::put(ds, DCM_PhotometricInterpretation, "MONOCHROME2");
    }
}

}  // namespace

std::unique_ptr<DcmFileFormat> load_uncompressed(const std::string& path, std::string_view target) {
    dcmtk::init_once();
    auto file = std::make_unique<DcmFileFormat>();
    dcmtk::check(file->loadFile(path.c_str()), "reading " + path);
    DcmDataset& ds = *file->getDataset();
    const E_TransferSyntax to = DcmXfer(std::string(target).c_str()).getXfer();
    const DcmXfer from(ds.getOriginalXfer());
    if (transfer_syntax_kind(from.getXferID()) == PixelEncoding::Jpeg2000) decode_j2k_pixel_data(ds, path);
    if (ds.chooseRepresentation(to, nullptr).bad() || !ds.canWriteXfer(to))
        throw Error(ErrorCode::Unsupported, path + ": its Pixel Data in " + from.getXferName() + " (" +
                                                from.getXferID() + ") cannot be decoded to " + std::string(target));
    return file;
}

}  // namespace scalestain
