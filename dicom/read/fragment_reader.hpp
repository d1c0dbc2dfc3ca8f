// Private to the dicom/ module: reads the fragments of encapsulated Pixel Data straight from the file, one
// pread per frame. DCMTK reads an item's value through a stream it opens for that item (a DcmFileCache
// serves one element only), so every tile of a level cost an open, two stats, seeks, reads and a close,
// more than the read itself.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "dicom/read/fragment_index.hpp"

namespace scalestain {

class FragmentReader {
public:
    // Locates the items of `index` in the file at `path`, placed as they are when Pixel Data is the data
    // set's last element (true of the files slide converters write): the items, then the sequence
    // delimiter at the end of the file. Item lengths come from the file's own item headers where DCMTK's
    // differ (it pads a loaded odd-length item by one byte, which would corrupt the frame). Nullopt when the
    // bytes there are not those items (another element follows, the file changed) or cannot be read, so
    // that the caller reads through DCMTK instead.
    static std::optional<FragmentReader> open(const std::string& path, const FragmentIndex& index);

    FragmentReader(FragmentReader&& other) noexcept;
    FragmentReader& operator=(FragmentReader&& other) noexcept;
    FragmentReader(const FragmentReader&) = delete;
    FragmentReader& operator=(const FragmentReader&) = delete;
    ~FragmentReader();

    // Replaces `out` with the values of the items of `range`, concatenated. Every item header read on the
    // way is checked against the index. Throws Error(CorruptData) when one differs or the file ends early,
    // Error(Io) when reading fails.
    void read(const FragmentRange& range, std::vector<std::uint8_t>& out);

private:
    FragmentReader(int fd, std::string path, std::vector<std::uint64_t> offsets, std::vector<std::uint32_t> lengths);

    int fd_ = -1;
    std::string path_;
    std::vector<std::uint64_t> offsets_;  // per item: file offset of its 8-byte header
    std::vector<std::uint32_t> lengths_;  // per item: value length, as the file's item header states it
};

}  // namespace scalestain
