#include "dicom/read/fragment_reader.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>
#include <optional>
#include <utility>
#include <vector>

#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

constexpr std::size_t kItemHeader = 8;  // (FFFE,E000) and a 32-bit length, little endian
// Pixel Data (7FE0,0010), VR OB, two reserved bytes, undefined length: the element that holds the items.
constexpr std::array<std::uint8_t, 12> kPixelDataHeader{0xE0, 0x7F, 0x10, 0x00, 'O', 'B', 0, 0, 0xFF, 0xFF, 0xFF, 0xFF};
constexpr std::array<std::uint8_t, 8> kSequenceDelimiter{0xFE, 0xFF, 0xDD, 0xE0, 0, 0, 0, 0};

std::uint32_t stored_length(const std::uint8_t* p) {
    return std::uint32_t(p[4]) | std::uint32_t(p[5]) << 8 | std::uint32_t(p[6]) << 16 | std::uint32_t(p[7]) << 24;
}

bool is_item_tag(const std::uint8_t* p) { return p[0] == 0xFE && p[1] == 0xFF && p[2] == 0x00 && p[3] == 0xE0; }

bool is_item_header(const std::uint8_t* p, std::uint32_t length) {
    return is_item_tag(p) && stored_length(p) == length;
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

class FileDescriptor {
public:
    explicit FileDescriptor(int fd) : fd_(fd) {}
    ~FileDescriptor() {
        if (fd_ >= 0) ::close(fd_);
    }
    FileDescriptor(const FileDescriptor&) = delete;
    FileDescriptor& operator=(const FileDescriptor&) = delete;
    int get() const { return fd_; }
    int release() { return std::exchange(fd_, -1); }

private:
    int fd_;
};

struct Placement {
    std::vector<std::uint64_t> offsets;
    std::vector<std::uint32_t> lengths;
};

// Bytes from the first item header to the end of the sequence delimiter, for items of these lengths.
std::uint64_t items_span(const std::vector<std::uint32_t>& lengths) {
    std::uint64_t total = kSequenceDelimiter.size();
    for (std::uint32_t length : lengths) total += kItemHeader + length;
    return total;
}

// The items where `lengths` put them, back from the end of the file, if the bytes there agree: the element
// header before the first item, the first and last item headers and the delimiter at the end (read()
// checks every other header it reads).
std::optional<Placement> place_from_end(int fd, std::uint64_t size, const std::vector<std::uint32_t>& lengths,
                                        const std::string& path) {
    const std::uint64_t total = items_span(lengths);
    if (total + kPixelDataHeader.size() > size) return std::nullopt;
    Placement p{{}, lengths};
    p.offsets.reserve(lengths.size());
    for (std::uint64_t at = size - total; std::uint32_t length : lengths) {
        p.offsets.push_back(at);
        at += kItemHeader + length;
    }
    std::array<std::uint8_t, 12> element{};
    std::array<std::uint8_t, 8> first{}, last{}, end{};
    const bool placed =
        read_at(fd, p.offsets.front() - element.size(), element.data(), element.size(), path) &&
        element == kPixelDataHeader && read_at(fd, p.offsets.front(), first.data(), first.size(), path) &&
        is_item_header(first.data(), lengths.front()) &&
        read_at(fd, p.offsets.back(), last.data(), last.size(), path) && is_item_header(last.data(), lengths.back()) &&
        read_at(fd, size - end.size(), end.data(), end.size(), path) && end == kSequenceDelimiter;
    if (!placed) return std::nullopt;
    return p;
}

// When DCMTK padded some odd-length items (each by one byte), the element header lies up to one byte per
// item after where its lengths put it. Finds it there, then walks the file's own item headers, each of
// which must state DCMTK's length or one less, up to the delimiter at the end of the file.
std::optional<Placement> walk_from_element(int fd, std::uint64_t size, const std::vector<std::uint32_t>& dcmtk_lengths,
                                           const std::string& path) {
    const std::uint64_t total = items_span(dcmtk_lengths);
    if (total + kPixelDataHeader.size() > size) return std::nullopt;
    const std::uint64_t earliest = size - total - kPixelDataHeader.size();
    std::vector<std::uint8_t> window(std::size_t(
        std::min<std::uint64_t>(size - earliest, kPixelDataHeader.size() + dcmtk_lengths.size() + kItemHeader)));
    if (!read_at(fd, earliest, window.data(), window.size(), path)) return std::nullopt;
    for (std::size_t shift = 0; shift + kPixelDataHeader.size() <= window.size(); ++shift) {
        if (!std::equal(kPixelDataHeader.begin(), kPixelDataHeader.end(), window.begin() + std::ptrdiff_t(shift)))
            continue;
        Placement p;
        std::uint64_t at = earliest + shift + kPixelDataHeader.size();
        bool ok = true;
        for (std::uint32_t expected : dcmtk_lengths) {
            std::array<std::uint8_t, 8> header{};
            if (!read_at(fd, at, header.data(), header.size(), path) || !is_item_tag(header.data())) {
                ok = false;
                break;
            }
            const std::uint32_t length = stored_length(header.data());
            if (length != expected && length + 1 != expected) {
                ok = false;
                break;
            }
            p.offsets.push_back(at);
            p.lengths.push_back(length);
            at += kItemHeader + length;
        }
        std::array<std::uint8_t, 8> end{};
        if (ok && at + end.size() == size && read_at(fd, at, end.data(), end.size(), path) && end == kSequenceDelimiter)
            return p;
    }
    return std::nullopt;
}

}  // namespace

std::optional<FragmentReader> FragmentReader::open(const std::string& path, const FragmentIndex& index) {
    if (index.items.empty()) return std::nullopt;
    FileDescriptor fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
    if (fd.get() < 0) return std::nullopt;
    try {
        struct stat st {};
        if (::fstat(fd.get(), &st) != 0) return std::nullopt;
        const std::uint64_t size = std::uint64_t(st.st_size);
        std::vector<std::uint32_t> lengths;
        lengths.reserve(index.items.size());
        for (DcmPixelItem* item : index.items) lengths.push_back(item->getLength());
        std::optional<Placement> placed = place_from_end(fd.get(), size, lengths, path);
        if (!placed) placed = walk_from_element(fd.get(), size, lengths, path);
        if (!placed) return std::nullopt;
        return FragmentReader(fd.release(), path, std::move(placed->offsets), std::move(placed->lengths));
    } catch (const std::exception&) {
        return std::nullopt;  // a failed probe is no reason to lose the instance: DCMTK reads it instead
    }
}

FragmentReader::FragmentReader(int fd, std::string path, std::vector<std::uint64_t> offsets,
                               std::vector<std::uint32_t> lengths)
    : fd_(fd), path_(std::move(path)), offsets_(std::move(offsets)), lengths_(std::move(lengths)) {}

FragmentReader::FragmentReader(FragmentReader&& other) noexcept
    : fd_(std::exchange(other.fd_, -1)),
      path_(std::move(other.path_)),
      offsets_(std::move(other.offsets_)),
      lengths_(std::move(other.lengths_)) {}

FragmentReader& FragmentReader::operator=(FragmentReader&& other) noexcept {
    if (this != &other) {
        if (fd_ >= 0) ::close(fd_);
        fd_ = std::exchange(other.fd_, -1);
        path_ = std::move(other.path_);
        offsets_ = std::move(other.offsets_);
        lengths_ = std::move(other.lengths_);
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
    // The items of a frame are contiguous: one read from the first header to the end of the last value,
    // straight into `out`, whose values are then moved down over the headers.
    const std::uint64_t begin = offsets_[first];
    const std::uint64_t end = offsets_[last] + kItemHeader + lengths_[last];
    out.resize(std::size_t(end - begin));
    if (!read_at(fd_, begin, out.data(), out.size(), path_))
        throw Error(ErrorCode::CorruptData, path_ + " ends inside fragment " + std::to_string(last));
    std::size_t written = 0;
    for (std::size_t i = first; i <= last; ++i) {
        const std::size_t at = std::size_t(offsets_[i] - begin);
        if (!is_item_header(out.data() + at, lengths_[i]))
            throw Error(ErrorCode::CorruptData,
                        "fragment " + std::to_string(i) + " of " + path_ + " is not where its item header should be");
        std::memmove(out.data() + written, out.data() + at + kItemHeader, lengths_[i]);
        written += lengths_[i];
    }
    out.resize(written);
}

}  // namespace scalestain
