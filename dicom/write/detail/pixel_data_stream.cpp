#include "dicom/write/detail/pixel_data_stream.hpp"

#include "dicom/core/explicit_vr_bytes.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {

PixelDataStream::PixelDataStream(std::string path, bool encapsulated, int frames, std::size_t frame_bytes,
                                 int bits_allocated)
    : path_(std::move(path)), encapsulated_(encapsulated), frames_(frames), frame_bytes_(frame_bytes) {
    if (frames < 1) throw Error(ErrorCode::InvalidArgument, "an instance needs at least one frame");
    const std::uint64_t native_length = std::uint64_t(frames) * frame_bytes;
    if (!encapsulated && native_length + 1 >= kUndefinedLength)
        throw Error(ErrorCode::InvalidArgument, "native pixel data of " + std::to_string(native_length) +
                                                    " bytes exceeds a 32-bit length: " + path_);
    file_ = open_file(path_, "r+b");  // not "ab": close() goes back to fill in the offset table
    const long long header_end = seek_to_end(file_.get(), path_);

    std::vector<std::uint8_t> header;
    if (encapsulated_) {
        append_long_element_header(header, 0x7FE0, 0x0010, "OB", kUndefinedLength);
        append_item_header(header, kItem, std::uint32_t(4 * frames));
        offset_table_position_ = header_end + (long long)(header.size());
        offsets_.assign(std::size_t(frames), 0);
        header.resize(header.size() + 4 * offsets_.size());  // placeholder, filled in by close()
    } else {
        append_long_element_header(header, 0x7FE0, 0x0010, bits_allocated > 8 ? "OW" : "OB",
                                   std::uint32_t(native_length + (native_length & 1)));
    }
    write_bytes(file_.get(), header.data(), header.size(), path_);
}

PixelDataStream::~PixelDataStream() = default;

void PixelDataStream::write_frame(std::span<const std::uint8_t> frame) {
    if (!file_) throw Error(ErrorCode::InvalidArgument, "frame written after close: " + path_);
    if (written_ == frames_)
        throw Error(ErrorCode::InvalidArgument, "more than " + std::to_string(frames_) + " frames for " + path_);
    if (!encapsulated_) {
        if (frame.size() != frame_bytes_)
            throw Error(ErrorCode::InvalidArgument, "native frame of " + std::to_string(frame.size()) +
                                                        " bytes, expected " + std::to_string(frame_bytes_));
        write_bytes(file_.get(), frame.data(), frame.size(), path_);
        ++written_;
        return;
    }
    if (item_offset_ > 0xFFFFFFFFull)
        throw Error(ErrorCode::Internal, "encapsulated pixel data exceeds 32-bit offsets: " + path_);
    offsets_[std::size_t(written_)] = std::uint32_t(item_offset_);
    const std::size_t padded = frame.size() + (frame.size() & 1);
    std::vector<std::uint8_t> header;
    append_item_header(header, kItem, std::uint32_t(padded));
    write_bytes(file_.get(), header.data(), header.size(), path_);
    write_bytes(file_.get(), frame.data(), frame.size(), path_);
    if (padded != frame.size()) write_bytes(file_.get(), "\0", 1, path_);
    item_offset_ += header.size() + padded;
    ++written_;
}

void PixelDataStream::close() {
    if (!file_) return;
    if (written_ != frames_)
        throw Error(ErrorCode::InvalidArgument,
                    path_ + " received " + std::to_string(written_) + " of " + std::to_string(frames_) + " frames");
    if (encapsulated_) {
        std::vector<std::uint8_t> trailer;
        append_item_header(trailer, kSequenceEnd, 0);
        write_bytes(file_.get(), trailer.data(), trailer.size(), path_);
        std::vector<std::uint8_t> table;
        for (std::uint32_t offset : offsets_) append_u32(table, offset);
        seek_to(file_.get(), offset_table_position_, path_);
        write_bytes(file_.get(), table.data(), table.size(), path_);
    } else if ((std::uint64_t(frames_) * frame_bytes_) & 1) {
        write_bytes(file_.get(), "\0", 1, path_);
    }
    close_file(file_, path_);
}

}  // namespace scalestain
