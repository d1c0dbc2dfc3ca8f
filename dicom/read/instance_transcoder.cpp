#include "dicom/read/instance_transcoder.hpp"

#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <vector>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcostrmb.h>
#include <dcmtk/dcmdata/dcwcache.h>
#include <dcmtk/dcmdata/dcxfer.h>

#include "dicom/core/dcmtk_util.hpp"
#include "dicom/core/lossy_history.hpp"
#include "dicom/core/transfer_syntax.hpp"
#include "dicom/read/instance_frames.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

constexpr const char* kExplicitLittle = "1.2.840.10008.1.2.1";
constexpr const char* kImplicitLittle = "1.2.840.10008.1.2";
constexpr Uint32 kMaxReadLength = 4096;  // larger values stay in the source file until written
constexpr std::size_t kChunk = 64 * 1024;

// Counts what goes to the sink.
struct CountingSink {
    const TranscodeSink& sink;
    std::uint64_t written = 0;
    void operator()(const void* bytes, std::size_t length) {
        if (length == 0) return;
        sink(std::span<const std::uint8_t>(static_cast<const std::uint8_t*>(bytes), length));
        written += length;
    }
};

std::uint64_t copy_file(const std::string& path, const TranscodeSink& sink) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw Error(ErrorCode::Io, "cannot open " + path);
    CountingSink out{sink};
    std::vector<char> buffer(kChunk);
    while (in) {
        in.read(buffer.data(), std::streamsize(buffer.size()));
        out(buffer.data(), std::size_t(in.gcount()));
    }
    if (in.bad()) throw Error(ErrorCode::Io, "reading " + path + " failed");
    return out.written;
}

// The data set without its Pixel Data and whatever follows it, its attributes made to describe the native
// frames InstanceFrames decodes.
void describe_native_pixels(DcmDataset& ds, const InstanceFrames& frames, std::uint64_t file_bytes) {
    const std::string source_syntax = frames.transfer_syntax_uid();
    // Before anything changes: what the source says, completed from its syntax, of its lossy compression.
    const LossyHistory history = source_lossy_history(ds, source_syntax, file_bytes);
    for (unsigned long i = ds.card(); i-- > 0;) {
        const DcmTagKey tag = ds.getElement(i)->getTag();
        if (tag.getGroup() > 0x7FE0 || (tag.getGroup() == 0x7FE0 && tag.getElement() > 0x0000))
            delete ds.remove(i);  // Pixel Data, its offset tables, and what follows it
    }
    const PixelEncoding encoding = transfer_syntax_kind(source_syntax);
    if (frames.samples_per_pixel() == 3) {
        // JPEG and JPEG 2000 frames come out of their decoders as RGB; RLE and JPEG-LS ones as stored.
        if (encoding != PixelEncoding::Native && encoding != PixelEncoding::Rle && encoding != PixelEncoding::JpegLs)
            dcmtk::put(ds, DCM_PhotometricInterpretation, "RGB");
        dcmtk::put_u16(ds, DCM_PlanarConfiguration, 0);  // decoded_frame interleaves
    }
    if (history.lossy) {
        auto joined = [](const std::vector<std::string>& values) {
            std::string out;
            for (const std::string& v : values) out += (out.empty() ? "" : "\\") + v;
            return out;
        };
        dcmtk::put(ds, DCM_LossyImageCompression, "01");
        if (!history.methods.empty()) dcmtk::put(ds, DCM_LossyImageCompressionMethod, joined(history.methods));
        if (!history.ratios.empty()) dcmtk::put(ds, DCM_LossyImageCompressionRatio, joined(history.ratios));
    }
}

// Preamble, meta header and data set (no Pixel Data) of `file` in `target`.
void write_header(DcmFileFormat& file, E_TransferSyntax target, CountingSink& out, const std::string& path) {
    std::vector<Uint8> buffer(kChunk);
    DcmOutputBufferStream stream(buffer.data(), offile_off_t(buffer.size()));
    DcmWriteCache cache;
    file.transferInit();
    for (bool last = false; !last;) {
        const OFCondition cond = file.write(stream, target, EET_ExplicitLength, &cache, EGL_withoutGL,
                                            EPD_withoutPadding, 0, 0, 0, EWM_updateMeta);
        if (cond.good()) {
            last = true;
            stream.flush();
        } else if (cond != EC_StreamNotifyClient) {
            file.transferEnd();
            throw Error(ErrorCode::Unsupported, path + ": its attributes cannot be written in " +
                                                    DcmXfer(target).getXferID() + ": " + cond.text());
        }
        void* bytes = nullptr;
        offile_off_t length = 0;
        stream.flushBuffer(bytes, length);
        out(bytes, std::size_t(length));
    }
    file.transferEnd();
}

// The Pixel Data element header: tag, VR (explicit) and the value length, little endian.
std::vector<std::uint8_t> pixel_data_header(bool explicit_vr, bool words, Uint32 length) {
    std::vector<std::uint8_t> h = {0xE0, 0x7F, 0x10, 0x00};
    if (explicit_vr) h.insert(h.end(), {std::uint8_t('O'), std::uint8_t(words ? 'W' : 'B'), 0, 0});
    for (int i = 0; i < 4; ++i) h.push_back(std::uint8_t(length >> (8 * i)));
    return h;
}

}  // namespace

bool is_transcode_target(std::string_view target_syntax_uid) noexcept {
    return target_syntax_uid == kExplicitLittle || target_syntax_uid == kImplicitLittle;
}

std::uint64_t transcode_instance(const std::string& source_path, std::string_view target_syntax_uid,
                                 const TranscodeSink& sink) {
    dcmtk::init_once();
    InstanceFrames frames(source_path);
    if (frames.transfer_syntax_uid() == target_syntax_uid) return copy_file(source_path, sink);
    const std::string target(target_syntax_uid);
    const std::string what = source_path + " (" + frames.transfer_syntax_uid() + ") to " + target;
    if (!is_transcode_target(target))
        throw Error(ErrorCode::Unsupported,
                    "cannot transcode " + what + ": only to Explicit or Implicit VR Little Endian");

    const std::uint64_t frame_bytes = std::uint64_t(frames.rows()) * std::uint64_t(frames.columns()) *
                                      std::uint64_t(frames.samples_per_pixel()) *
                                      std::uint64_t((frames.bits_allocated() + 7) / 8);
    const std::uint64_t total = frame_bytes * std::uint64_t(frames.number_of_frames());
    const std::uint64_t padded = total + (total & 1);  // OB and OW values have an even length
    if (frame_bytes == 0) throw Error(ErrorCode::CorruptData, "cannot transcode " + what + ": no image geometry");
    if (padded >= std::numeric_limits<Uint32>::max())
        throw Error(ErrorCode::Unsupported, "cannot transcode " + what + ": its " + std::to_string(total) +
                                                " decoded bytes exceed what native Pixel Data holds (4 GiB)");

    DcmFileFormat file;
    dcmtk::check(file.loadFile(source_path.c_str(), EXS_Unknown, EGL_noChange, kMaxReadLength, ERM_autoDetect),
                 "reading " + source_path, ErrorCode::Io);
    std::error_code ec;
    const std::uint64_t file_bytes = std::filesystem::file_size(source_path, ec);
    describe_native_pixels(*file.getDataset(), frames, ec ? 0 : file_bytes);

    CountingSink out{sink};
    const E_TransferSyntax xfer = DcmXfer(target.c_str()).getXfer();
    write_header(file, xfer, out, source_path);
    const std::vector<std::uint8_t> header =
        pixel_data_header(target == kExplicitLittle, frames.bits_allocated() > 8, Uint32(padded));
    out(header.data(), header.size());
    for (int n = 1; n <= frames.number_of_frames(); ++n) {
        std::vector<std::uint8_t> frame;
        try {
            frame = frames.decoded_frame(n);
        } catch (const Error& e) {
            throw Error(e.code(), "cannot transcode " + what + ": frame " + std::to_string(n) + ": " + e.what());
        }
        if (frame.size() != frame_bytes)
            throw Error(ErrorCode::CorruptData, "cannot transcode " + what + ": frame " + std::to_string(n) +
                                                    " decodes to " + std::to_string(frame.size()) + " bytes, not " +
                                                    std::to_string(frame_bytes));
        out(frame.data(), frame.size());
    }
    if (padded != total) {
        const std::uint8_t zero = 0;
        out(&zero, 1);
    }
    return out.written;
}

std::uint64_t transcode_instance(const std::string& source_path, std::string_view target_syntax_uid,
                                 const std::string& out_path) {
    std::ofstream file(out_path, std::ios::binary | std::ios::trunc);
    if (!file) throw Error(ErrorCode::Io, "cannot create " + out_path);
    try {
        const std::uint64_t written =
            transcode_instance(source_path, target_syntax_uid, [&](std::span<const std::uint8_t> bytes) {
                file.write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
                if (!file) throw Error(ErrorCode::Io, "writing " + out_path + " failed");
            });
        file.close();
        if (!file) throw Error(ErrorCode::Io, "writing " + out_path + " failed");
        return written;
    } catch (...) {
        file.close();
        std::error_code ec;
        std::filesystem::remove(out_path, ec);
        throw;
    }
}

}  // namespace scalestain
