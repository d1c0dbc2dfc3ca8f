#include "service/synth/detail/tiff_writer.hpp"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>

#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

enum TiffType : std::uint16_t { kShort = 3, kLong = 4, kRational = 5, kUndefined = 7, kLong8 = 16 };

int tiles_across(const TiffSpec& spec, const TiffLevelSize& level) {
    return (level.width + spec.tile_width - 1) / spec.tile_width;
}
int tiles_down(const TiffSpec& spec, const TiffLevelSize& level) {
    return (level.height + spec.tile_height - 1) / spec.tile_height;
}

// One IFD entry before layout: its values as little-endian bytes.
struct Entry {
    std::uint16_t tag;
    std::uint16_t type;
    std::uint64_t count;
    std::vector<std::uint8_t> bytes;
};

void le(std::vector<std::uint8_t>& out, std::uint64_t v, int bytes) {
    for (int i = 0; i < bytes; ++i) out.push_back(std::uint8_t(v >> (8 * i)));
}

Entry shorts(std::uint16_t tag, std::initializer_list<std::uint16_t> values) {
    Entry e{tag, kShort, values.size(), {}};
    for (std::uint16_t v : values) le(e.bytes, v, 2);
    return e;
}
Entry longs(std::uint16_t tag, std::uint32_t value) {
    Entry e{tag, kLong, 1, {}};
    le(e.bytes, value, 4);
    return e;
}
Entry offsets(std::uint16_t tag, const std::vector<std::uint64_t>& values, bool big) {
    Entry e{tag, big ? kLong8 : kLong, values.size(), {}};
    for (std::uint64_t v : values) le(e.bytes, v, big ? 8 : 4);
    return e;
}
Entry rational(std::uint16_t tag, double value) {
    // Resolutions in pixels per cm: integral at any spacing in whole nanometres, with a denominator of 1000.
    Entry e{tag, kRational, 1, {}};
    le(e.bytes, std::uint32_t(std::llround(value * 1000.0)), 4);
    le(e.bytes, 1000, 4);
    return e;
}

// The bytes of one IFD placed at `at`, its out-of-line values right after it, pointing to `next`.
std::vector<std::uint8_t> layout_ifd(std::vector<Entry> entries, std::uint64_t at, std::uint64_t next, bool big) {
    const int count_bytes = big ? 8 : 2, entry_bytes = big ? 20 : 12, offset_bytes = big ? 8 : 4;
    const std::size_t inline_bytes = std::size_t(offset_bytes);
    std::vector<std::uint8_t> ifd, data;
    const std::uint64_t data_at = at + std::uint64_t(count_bytes + entry_bytes * int(entries.size()) + offset_bytes);
    le(ifd, entries.size(), count_bytes);
    for (const Entry& e : entries) {
        le(ifd, e.tag, 2);
        le(ifd, e.type, 2);
        le(ifd, e.count, offset_bytes);
        if (e.bytes.size() <= inline_bytes) {
            ifd.insert(ifd.end(), e.bytes.begin(), e.bytes.end());
            ifd.insert(ifd.end(), inline_bytes - e.bytes.size(), 0);
        } else {
            if (data.size() % 2) data.push_back(0);  // values start on a word boundary
            le(ifd, data_at + data.size(), offset_bytes);
            data.insert(data.end(), e.bytes.begin(), e.bytes.end());
        }
    }
    le(ifd, next, offset_bytes);
    ifd.insert(ifd.end(), data.begin(), data.end());
    if (ifd.size() % 2) ifd.push_back(0);
    return ifd;
}

}  // namespace

bool tiff_needs_bigtiff(const TiffSpec& spec) {
    std::uint64_t bytes = 1 << 20;  // header, IFDs and JPEG markers
    for (const TiffLevelSize& level : spec.levels)
        bytes += std::uint64_t(tiles_across(spec, level)) * std::uint64_t(tiles_down(spec, level)) *
                 (std::uint64_t(spec.tile_width) * std::uint64_t(spec.tile_height) * 3 + 1024);
    return bytes >= (std::uint64_t(1) << 32);
}

TiffWriter::TiffWriter(TiffSpec spec) : spec_(std::move(spec)), part_path_(spec_.path + ".part") {
    if (spec_.levels.empty()) throw Error(ErrorCode::InvalidArgument, "TIFF: no levels");
    if (spec_.tile_width <= 0 || spec_.tile_height <= 0 || spec_.tile_width % 16 || spec_.tile_height % 16)
        throw Error(ErrorCode::InvalidArgument, "TIFF: tile size " + std::to_string(spec_.tile_width) + "x" +
                                                    std::to_string(spec_.tile_height) +
                                                    " is not a positive multiple of 16");
    for (const TiffLevelSize& level : spec_.levels) {
        if (level.width <= 0 || level.height <= 0) throw Error(ErrorCode::InvalidArgument, "TIFF: a level is empty");
        const std::size_t tiles = std::size_t(tiles_across(spec_, level)) * std::size_t(tiles_down(spec_, level));
        offsets_.emplace_back(tiles, 0);
        counts_.emplace_back(tiles, 0);
    }
    file_.reset(std::fopen(part_path_.c_str(), "wb"));
    if (!file_) throw Error(ErrorCode::Io, "cannot create " + part_path_ + ": " + std::strerror(errno));
    // Header with the first IFD offset left 0; finish() fills it in.
    std::vector<std::uint8_t> header{'I', 'I'};
    if (spec_.bigtiff) {
        le(header, 43, 2);
        le(header, 8, 2);
        le(header, 0, 2);
        le(header, 0, 8);
    } else {
        le(header, 42, 2);
        le(header, 0, 4);
    }
    write(header.data(), header.size());
}

TiffWriter::~TiffWriter() {
    if (finished_) return;
    file_.reset();
    std::error_code ec;
    std::filesystem::remove(part_path_, ec);
}

void TiffWriter::write(const void* data, std::size_t size) {
    if (size != 0 && std::fwrite(data, 1, size, file_.get()) != size) {
        const int err = errno;
        throw Error(err == ENOSPC || err == EDQUOT ? ErrorCode::ResourceExhausted : ErrorCode::Io,
                    "cannot write " + part_path_ + ": " + std::strerror(err));
    }
    end_ += size;
}

void TiffWriter::add_tile(int level, int column, int row, std::span<const std::uint8_t> jpeg) {
    if (level < 0 || std::size_t(level) >= spec_.levels.size())
        throw Error(ErrorCode::InvalidArgument, "TIFF: there is no level " + std::to_string(level));
    const TiffLevelSize& size = spec_.levels[std::size_t(level)];
    const int across = tiles_across(spec_, size);
    if (column < 0 || row < 0 || column >= across || row >= tiles_down(spec_, size))
        throw Error(ErrorCode::InvalidArgument, "TIFF: tile (" + std::to_string(column) + ", " + std::to_string(row) +
                                                    ") is outside level " + std::to_string(level));
    const std::size_t index = std::size_t(row) * std::size_t(across) + std::size_t(column);
    if (counts_[std::size_t(level)][index] != 0 || jpeg.empty())
        throw Error(ErrorCode::InvalidArgument, "TIFF: tile (" + std::to_string(column) + ", " + std::to_string(row) +
                                                    ") of level " + std::to_string(level) + " is empty or repeated");
    if (!spec_.bigtiff && end_ + jpeg.size() >= (std::uint64_t(1) << 32) - (std::uint64_t(1) << 24))
        throw Error(ErrorCode::Unsupported, "TIFF: " + spec_.path + " would pass 4 GiB; BigTIFF is needed");
    offsets_[std::size_t(level)][index] = end_;
    counts_[std::size_t(level)][index] = jpeg.size();
    write(jpeg.data(), jpeg.size());
    if (end_ % 2) write("", 1);  // IFDs and tiles on word boundaries
}

void TiffWriter::finish() {
    for (std::size_t level = 0; level < counts_.size(); ++level)
        for (std::uint64_t count : counts_[level])
            if (count == 0)
                throw Error(ErrorCode::InvalidArgument, "TIFF: level " + std::to_string(level) + " lacks tiles");
    const bool big = spec_.bigtiff;
    std::vector<std::vector<Entry>> ifds;
    for (std::size_t level = 0; level < spec_.levels.size(); ++level) {
        const TiffLevelSize& size = spec_.levels[level];
        std::vector<Entry> e;
        e.push_back(longs(254, level == 0 ? 0 : 1));  // NewSubfileType: reduced-resolution image
        e.push_back(longs(256, std::uint32_t(size.width)));
        e.push_back(longs(257, std::uint32_t(size.height)));
        e.push_back(shorts(258, {8, 8, 8}));
        e.push_back(shorts(259, {7}));  // JPEG
        e.push_back(shorts(262, {6}));  // YCbCr
        e.push_back(shorts(277, {3}));
        if (spec_.pixel_spacing_mm > 0) {
            const double per_cm = 10.0 / (spec_.pixel_spacing_mm * double(std::uint64_t(1) << level));
            e.push_back(rational(282, per_cm));
            e.push_back(rational(283, per_cm));
        }
        e.push_back(shorts(284, {1}));                                  // contiguous
        if (spec_.pixel_spacing_mm > 0) e.push_back(shorts(296, {3}));  // centimetre
        e.push_back(longs(322, std::uint32_t(spec_.tile_width)));
        e.push_back(longs(323, std::uint32_t(spec_.tile_height)));
        e.push_back(offsets(324, offsets_[level], big));
        e.push_back(offsets(325, counts_[level], big));
        e.push_back(shorts(530, {2, 2}));
        if (!spec_.icc_profile.empty()) e.push_back({34675, kUndefined, spec_.icc_profile.size(), spec_.icc_profile});
        ifds.push_back(std::move(e));
    }
    const std::uint64_t first = end_;
    std::uint64_t at = first;
    for (std::size_t i = 0; i < ifds.size(); ++i) {
        const std::size_t bytes = layout_ifd(ifds[i], at, 0, big).size();
        const std::uint64_t next = i + 1 < ifds.size() ? at + bytes : 0;
        const std::vector<std::uint8_t> ifd = layout_ifd(ifds[i], at, next, big);
        write(ifd.data(), ifd.size());
        at += bytes;
    }
    std::vector<std::uint8_t> pointer;
    le(pointer, first, big ? 8 : 4);
    if (std::fseek(file_.get(), big ? 8 : 4, SEEK_SET) != 0) throw Error(ErrorCode::Io, "cannot seek in " + part_path_);
    write(pointer.data(), pointer.size());
    if (std::fclose(file_.release()) != 0) throw Error(ErrorCode::Io, "cannot close " + part_path_);
    std::error_code ec;
    std::filesystem::rename(part_path_, spec_.path, ec);
    if (ec) throw Error(ErrorCode::Io, "cannot rename " + part_path_ + ": " + ec.message());
    finished_ = true;
}

}  // namespace scalestain
