#include "dicom/fragment_reader.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstring>
#include <utility>

#include "pipeline/error.hpp"

namespace scalestain {
namespace {

constexpr std::size_t kItemHeader = 8;  // (FFFE,E000) and a 32-bit length, little endian
// Pixel Data (7FE0,0010), VR OB, two reserved bytes, undefined length: the element that holds the items.
constexpr std::array<std::uint8_t, 12> kPixelDataHeader{0xE0, 0x7F, 0x10, 0x00, 'O', 'B', 0, 0, 0xFF, 0xFF, 0xFF, 0xFF};
constexpr std::array<std::uint8_t, 8> kSequenceDelimiter{0xFE, 0xFF, 0xDD, 0xE0, 0, 0, 0, 0};

bool is_item_header(const std::uint8_t* p, std::uint32_t length) {
    const std::uint32_t stored = std::uint32_t(p[4]) | std::uint32_t(p[5]) << 8 | std::uint32_t(p[6]) << 16 |
                                 std::uint32_t(p[7]) << 24;
    return p[0] == 0xFE && p[1] == 0xFF && p[2] == 0x00 && p[3] == 0xE0 && stored == length;
}

// Reads exactly `size` bytes at `offset`; false when the file ends first. Throws Error(Io) on a read error.
bool read_at(int fd, std::uint64_t offset, std::uint8_t* out, std::size_t size, const std::string& path) {
    while (size > 0) {
        const ssize_t n = ::pread(fd, out, size, off_t(offset));
        if (n < 0 && errno == EINTR) continue;
        if (n < 0) throw Error(ErrorCode::Io, "cannot read " + path + ": " + std::strerror(errno));
        if (n == 0) return false;
        out += n;
        offset += std::uint64_t(n);
        size -= std::size_t(n);
    }
    return true;
}

}  // namespace

std::optional<FragmentReader> FragmentReader::open(const std::string& path, const FragmentIndex& index) {
    if (index.items.empty()) return std::nullopt;
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return std::nullopt;
    struct stat st {};
    if (::fstat(fd, &st) != 0) {
        ::close(fd);
        return std::nullopt;
    }
    std::vector<std::uint32_t> lengths;
    lengths.reserve(index.items.size());
    std::uint64_t total = kSequenceDelimiter.size();
    for (DcmPixelItem* item : index.items) {
        lengths.push_back(item->getLength());
        total += kItemHeader + lengths.back();
    }
    const std::uint64_t size = std::uint64_t(st.st_size);
    std::optional<FragmentReader> reader;
    if (total + kPixelDataHeader.size() <= size) {
        std::vector<std::uint64_t> offsets;
        offsets.reserve(lengths.size());
        std::uint64_t at = size - total;
        for (std::uint32_t length : lengths) {
            offsets.push_back(at);
            at += kItemHeader + length;
        }
        // The element header before the first item, the first and last item headers and the delimiter:
        // a file laid out otherwise fails one of them (read() checks every other header it reads).
        std::array<std::uint8_t, 12> element{};
        std::array<std::uint8_t, 8> first{}, last{}, end{};
        const bool placed =
            read_at(fd, offsets.front() - element.size(), element.data(), element.size(), path) &&
            element == kPixelDataHeader && read_at(fd, offsets.front(), first.data(), first.size(), path) &&
            is_item_header(first.data(), lengths.front()) &&
            read_at(fd, offsets.back(), last.data(), last.size(), path) &&
            is_item_header(last.data(), lengths.back()) &&
            read_at(fd, size - end.size(), end.data(), end.size(), path) && end == kSequenceDelimiter;
        if (placed) reader.emplace(FragmentReader(fd, path, std::move(offsets), std::move(lengths)));
    }
    if (!reader) ::close(fd);
    return reader;
}

FragmentReader::FragmentReader(int fd, std::string path, std::vector<std::uint64_t> offsets,
                               std::vector<std::uint32_t> lengths)
    : fd_(fd), path_(std::move(path)), offsets_(std::move(offsets)), lengths_(std::move(lengths)) {}

FragmentReader::FragmentReader(FragmentReader&& other) noexcept
    : fd_(std::exchange(other.fd_, -1)),
      path_(std::move(other.path_)),
      offsets_(std::move(other.offsets_)),
      lengths_(std::move(other.lengths_)),
      scratch_(std::move(other.scratch_)) {}

FragmentReader& FragmentReader::operator=(FragmentReader&& other) noexcept {
    if (this != &other) {
        if (fd_ >= 0) ::close(fd_);
        fd_ = std::exchange(other.fd_, -1);
        path_ = std::move(other.path_);
        offsets_ = std::move(other.offsets_);
        lengths_ = std::move(other.lengths_);
        scratch_ = std::move(other.scratch_);
    }
    return *this;
}

FragmentReader::~FragmentReader() {
    if (fd_ >= 0) ::close(fd_);
}

void FragmentReader::read(const FragmentRange& range, std::vector<std::uint8_t>& out) {
    if (range.item_count == 0 || std::size_t(range.first_item) + range.item_count > offsets_.size())
        throw Error(ErrorCode::CorruptData, "fragments " + std::to_string(range.first_item) + " + " +
                                                std::to_string(range.item_count) + " are outside the " +
                                                std::to_string(offsets_.size()) + " items of " + path_);
    const std::size_t first = range.first_item;
    const std::size_t last = first + range.item_count - 1;
    // The items of a frame are contiguous: one read from the first header to the end of the last value.
    const std::uint64_t begin = offsets_[first];
    const std::uint64_t end = offsets_[last] + kItemHeader + lengths_[last];
    scratch_.resize(std::size_t(end - begin));
    if (!read_at(fd_, begin, scratch_.data(), scratch_.size(), path_))
        throw Error(ErrorCode::CorruptData, path_ + " ends inside fragment " + std::to_string(last));
    out.clear();
    for (std::size_t i = first; i <= last; ++i) {
        const std::uint8_t* header = scratch_.data() + (offsets_[i] - begin);
        if (!is_item_header(header, lengths_[i]))
            throw Error(ErrorCode::CorruptData, "fragment " + std::to_string(i) + " of " + path_ +
                                                    " is not where its item header should be");
        out.insert(out.end(), header + kItemHeader, header + kItemHeader + lengths_[i]);
    }
}

}  // namespace scalestain
