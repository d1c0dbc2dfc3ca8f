#include "dicom/read/frame_source.hpp"

#include <algorithm>
#include <optional>
#include <unordered_map>
#include <vector>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfcache.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcpixel.h>
#include <dcmtk/dcmdata/dcpixseq.h>
#include <dcmtk/dcmdata/dcpxitem.h>
#include <dcmtk/dcmdata/dcxfer.h>

#include "dicom/core/dcmtk_util.hpp"
#include "dicom/read/fragment_index.hpp"
#include "dicom/read/fragment_reader.hpp"
#include "dicom/read/detail/encapsulated_fragments.hpp"
#include "dicom/read/detail/frame_decode.hpp"
#include "dicom/read/jpeg_colour_rule.hpp"
#include "dicom/core/transfer_syntax.hpp"
#include "pipeline/codecs/codec_jpeg.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

// Larger values stay in the file until read: every pixel fragment (glass tiles compress below 4 KB, and
// holding those would grow with the level) and the odd large attribute, such as an ICC profile.
constexpr Uint32 kMaxReadLength = 256;

struct OpenInstance {
    DcmFileFormat file;
    DcmFileCache cache;  // keeps the file handle open between frame reads
    DcmPixelData* pixel_data = nullptr;
    DcmPixelSequence* fragments = nullptr;  // encapsulated transfer syntaxes only
    PixelEncoding encoding = PixelEncoding::Unsupported;
    FragmentIndex index;                   // encapsulated transfer syntaxes only
    std::optional<FragmentReader> reader;  // reads index's fragments with one pread, when it can place them
    std::string error;                     // why the file cannot be read, if it cannot
};

std::unique_ptr<OpenInstance> open_instance(const WsiInstance& desc) {
    dcmtk::init_once();
    auto inst = std::make_unique<OpenInstance>();
    try {
        dcmtk::check(inst->file.loadFile(desc.path.c_str(), EXS_Unknown, EGL_noChange, kMaxReadLength, ERM_autoDetect),
                     "file cannot be read again");
        DcmDataset& ds = *inst->file.getDataset();
        DcmElement* element = nullptr;
        if (ds.findAndGetElement(DCM_PixelData, element).bad() || element == nullptr)
            throw Error(ErrorCode::CorruptData, "no Pixel Data");
        inst->pixel_data = static_cast<DcmPixelData*>(element);
        inst->encoding = transfer_syntax_kind(desc.transfer_syntax_uid);
        if (inst->encoding != PixelEncoding::Native) {
            inst->fragments = &encapsulated_fragments(*inst->pixel_data, desc.transfer_syntax_uid);
            inst->index = index_fragments(*inst->fragments, ds, desc.number_of_frames, inst->encoding, inst->cache);
            inst->reader = FragmentReader::open(desc.path, inst->index);
        }
    } catch (const Error& e) {
        inst->error = e.what();
    }
    return inst;
}

}  // namespace

struct FrameSource::State {
    ProblemHandler on_problem;
    std::unordered_map<std::string, std::unique_ptr<OpenInstance>> open;
    JpegDecoder jpeg;
    std::vector<std::uint8_t> bytes;  // one frame's encoded (or native) bytes, reused
    RgbImage tile;                    // one decoded tile, reused by read_region

    OpenInstance& instance(const WsiInstance& desc) {
        auto& slot = open[desc.path];
        if (!slot) slot = open_instance(desc);
        return *slot;
    }

    // Copies the encoded bytes of `frame` (0-based) into `bytes`.
    void load_fragments(OpenInstance& inst, int frame) {
        const FragmentRange range = inst.index.frames.at(std::size_t(frame));
        if (inst.reader) {
            inst.reader->read(range, bytes);
            return;
        }
        bytes.clear();
        for (Uint32 i = range.first_item; i < range.first_item + range.item_count; ++i) {
            DcmPixelItem* item = inst.index.items.at(i);
            const Uint32 length = item->getLength();
            const std::size_t at = bytes.size();
            bytes.resize(at + length);
            if (length > 0)
                dcmtk::check(item->getPartialValue(bytes.data() + at, 0, length, &inst.cache),
                             "fragment " + std::to_string(i), ErrorCode::Io);
        }
    }

    void decode(const WsiLevel& level, const WsiInstance& desc, OpenInstance& inst, int frame, RgbView out) {
        if (!inst.error.empty()) throw Error(ErrorCode::CorruptData, inst.error);
        if (frame < 0 || frame >= desc.number_of_frames)
            throw Error(ErrorCode::CorruptData,
                        "beyond the file's " + std::to_string(desc.number_of_frames) + " frames");
        const std::string& photometric = desc.photometric_interpretation;
        switch (inst.encoding) {
            case PixelEncoding::Native: {
                const std::size_t size = native_frame_bytes(photometric, level.grid.tile_columns, level.grid.tile_rows);
                bytes.resize(size);
                dcmtk::check(inst.pixel_data->getPartialValue(bytes.data(), Uint32(size * std::size_t(frame)),
                                                              Uint32(size), &inst.cache),
                             "reading pixel data", ErrorCode::CorruptData);
                native_to_rgb(bytes, photometric, desc.planar_configuration, out);
                return;
            }
            case PixelEncoding::JpegBaseline: {
                load_fragments(inst, frame);
                JpegDecodeOptions options;
                options.components = jpeg_components_of(bytes, photometric);
                const JpegHeader header = jpeg.read_header(bytes);
                if (header.width == out.width() && header.height == out.height()) {
                    jpeg.decode_into(bytes, out, options);
                } else {
                    // A frame of another size than the level's tiles: keep what overlaps.
                    const RgbImage decoded = jpeg.decode_rgb(bytes, options);
                    fill_pixels(out, kBackground);
                    copy_overlap(decoded.view(), out);
                }
                return;
            }
            case PixelEncoding::Jpeg2000:
                load_fragments(inst, frame);
                fill_pixels(out, kBackground);  // in case the codestream is smaller than a tile
                decode_j2k_frame(bytes, photometric, out);
                return;
            case PixelEncoding::Htj2k:
                load_fragments(inst, frame);
                fill_pixels(out, kBackground);  // in case the codestream is smaller than a tile
                decode_htj2k_frame(bytes, photometric, out);
                return;
            case PixelEncoding::JpegLs:
            case PixelEncoding::Rle: {
                // Rare in slides: DCMTK's own decoders, frame by frame.
                const std::size_t size = std::size_t(level.grid.tile_columns) * std::size_t(level.grid.tile_rows) * 3;
                bytes.resize(size + (size & 1));
                Uint32 start = inst.index.frames.at(std::size_t(frame)).first_item;
                OFString colour_model;
                dcmtk::check(
                    inst.pixel_data->getUncompressedFrame(inst.file.getDataset(), Uint32(frame), start, bytes.data(),
                                                          Uint32(bytes.size()), colour_model, &inst.cache),
                    "decoding");
                // DCMTK's decoders return samples in the dataset's Planar Configuration.
                bytes.resize(size);
                native_to_rgb(bytes, colour_model.c_str(), desc.planar_configuration, out);
                return;
            }
            case PixelEncoding::Unsupported:
                break;
        }
        throw Error(ErrorCode::Unsupported, "transfer syntax " + desc.transfer_syntax_uid + " is not supported");
    }
};

FrameSource::FrameSource(ProblemHandler on_problem) : state_(std::make_unique<State>()) {
    state_->on_problem = std::move(on_problem);
}
FrameSource::~FrameSource() = default;
FrameSource::FrameSource(FrameSource&&) noexcept = default;
FrameSource& FrameSource::operator=(FrameSource&&) noexcept = default;

TileStatus FrameSource::read_tile(const WsiLevel& level, int col, int row, RgbView out) {
    if (col < 0 || row < 0 || col >= level.grid.tiles_across() || row >= level.grid.tiles_down()) {
        throw Error(ErrorCode::InvalidArgument, "tile (" + std::to_string(col) + ", " + std::to_string(row) +
                                                    ") is outside the " + std::to_string(level.grid.tiles_across()) +
                                                    " x " + std::to_string(level.grid.tiles_down()) + " tile grid");
    }
    if (out.width() != level.grid.tile_columns || out.height() != level.grid.tile_rows) {
        throw Error(ErrorCode::InvalidArgument, "tile buffer is " + std::to_string(out.width()) + " x " +
                                                    std::to_string(out.height()) + ", the level's tiles are " +
                                                    std::to_string(level.grid.tile_columns) + " x " +
                                                    std::to_string(level.grid.tile_rows));
    }
    const FrameRef ref = level.tile(col, row);
    if (!ref.present() || std::size_t(ref.instance) >= level.instances.size()) {
        fill_pixels(out, kBackground);
        return TileStatus::Absent;
    }
    const WsiInstance& desc = level.instances[std::size_t(ref.instance)];
    try {
        state_->decode(level, desc, state_->instance(desc), ref.frame, out);
        return TileStatus::Decoded;
    } catch (const std::exception& e) {
        fill_pixels(out, kBackground);
        if (state_->on_problem)
            state_->on_problem("frame " + std::to_string(ref.frame + 1) + " of " + desc.path + ": " + e.what());
        return TileStatus::Broken;
    }
}

int FrameSource::read_region(const WsiLevel& level, int x, int y, RgbView out) {
    if (x < 0 || y < 0) {
        throw Error(ErrorCode::InvalidArgument,
                    "region origin (" + std::to_string(x) + ", " + std::to_string(y) + ") is negative");
    }
    const int x_end = std::min(x + out.width(), level.grid.total_columns);
    const int y_end = std::min(y + out.height(), level.grid.total_rows);
    if (out.empty() || level.grid.tile_columns <= 0 || level.grid.tile_rows <= 0 || x >= x_end || y >= y_end) {
        fill_pixels(out, kBackground);
        return 0;
    }
    // Beyond the total pixel matrix: background.
    if (x_end - x < out.width())
        fill_pixels(out.sub(x_end - x, 0, out.width() - (x_end - x), out.height()), kBackground);
    if (y_end - y < out.height())
        fill_pixels(out.sub(0, y_end - y, x_end - x, out.height() - (y_end - y)), kBackground);
    int broken = 0;
    for (int row = y / level.grid.tile_rows; row * level.grid.tile_rows < y_end; ++row) {
        for (int col = x / level.grid.tile_columns; col * level.grid.tile_columns < x_end; ++col) {
            const int tx = col * level.grid.tile_columns;
            const int ty = row * level.grid.tile_rows;
            const int left = std::max(x, tx);
            const int top = std::max(y, ty);
            const int right = std::min(x_end, tx + level.grid.tile_columns);
            const int bottom = std::min(y_end, ty + level.grid.tile_rows);
            // A tile wholly inside the region is decoded in place (read_tile fills absent and broken tiles
            // with background); one cut by the region's edge goes through the scratch tile.
            const bool whole = left == tx && top == ty && tx + level.grid.tile_columns <= x + out.width() &&
                               ty + level.grid.tile_rows <= y + out.height();
            if (whole) {
                const TileStatus status =
                    read_tile(level, col, row, out.sub(tx - x, ty - y, level.grid.tile_columns, level.grid.tile_rows));
                if (status == TileStatus::Broken) ++broken;
                continue;
            }
            if (state_->tile.width() != level.grid.tile_columns || state_->tile.height() != level.grid.tile_rows)
                state_->tile = RgbImage(level.grid.tile_columns, level.grid.tile_rows);
            const TileStatus status = read_tile(level, col, row, state_->tile.view());
            if (status == TileStatus::Broken) ++broken;
            copy_pixels<Rgb8>(state_->tile.view().sub(left - tx, top - ty, right - left, bottom - top),
                              out.sub(left - x, top - y, right - left, bottom - top));
        }
    }
    return broken;
}

int FrameSource::read_tile_row(const WsiLevel& level, int row, RgbView out) {
    if (row < 0 || row >= level.grid.tiles_down())
        throw Error(ErrorCode::InvalidArgument, "tile row " + std::to_string(row) + " is outside the level's " +
                                                    std::to_string(level.grid.tiles_down()) + " rows");
    const int height = std::min(level.grid.tile_rows, level.grid.total_rows - row * level.grid.tile_rows);
    if (out.width() != level.grid.total_columns || out.height() != height) {
        throw Error(ErrorCode::InvalidArgument, "strip buffer is " + std::to_string(out.width()) + " x " +
                                                    std::to_string(out.height()) + ", tile row " + std::to_string(row) +
                                                    " is " + std::to_string(level.grid.total_columns) + " x " +
                                                    std::to_string(height));
    }
    return read_region(level, 0, row * level.grid.tile_rows, out);
}

void FrameSource::close_all() noexcept { state_->open.clear(); }

}  // namespace scalestain
