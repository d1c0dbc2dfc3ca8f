#include "service/store/data_set_bytes.hpp"

#include <algorithm>
#include <cerrno>
#include <fstream>
#include <vector>

#include "pipeline/base/storage_files.hpp"

namespace scalestain {
namespace {

constexpr std::size_t kPreambleAndPrefix = 132;  // 128 bytes, then "DICM"
// More than any real File Meta Information group; a longer one leaves the whole file compared.
constexpr std::size_t kHeadBytes = 64 * 1024;
constexpr std::size_t kChunkBytes = 1 << 20;

std::uint32_t u16_at(std::string_view s, std::size_t at) {
    return std::uint32_t(static_cast<unsigned char>(s[at])) | std::uint32_t(static_cast<unsigned char>(s[at + 1])) << 8;
}
std::uint32_t u32_at(std::string_view s, std::size_t at) { return u16_at(s, at) | u16_at(s, at + 2) << 16; }

// PS3.5 7.1.2: these VRs have two reserved bytes and a 32-bit length.
bool long_length_vr(std::string_view vr) {
    for (const char* v : {"OB", "OD", "OF", "OL", "OV", "OW", "SQ", "SV", "UC", "UN", "UR", "UT", "UV"})
        if (vr == v) return true;
    return false;
}

std::ifstream open_at(const std::string& path, std::uint64_t offset) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw_errno("cannot open", path, errno);
    in.seekg(std::streamoff(offset));
    return in;
}

std::uint64_t offset_of_file(const std::string& path) {
    std::ifstream in = open_at(path, 0);
    std::string head(kHeadBytes, '\0');
    in.read(head.data(), std::streamsize(head.size()));
    head.resize(std::size_t(in.gcount()));
    return data_set_offset(head);
}

}  // namespace

std::uint64_t data_set_offset(std::string_view head) {
    if (head.size() < kPreambleAndPrefix || head.substr(128, 4) != "DICM") return 0;
    std::size_t at = kPreambleAndPrefix;
    // The Group Length says where the group ends (PS3.10 7.1: Type 1).
    if (head.size() >= at + 12 && u16_at(head, at) == 0x0002 && u16_at(head, at + 2) == 0x0000 &&
        head.substr(at + 4, 2) == "UL" && u16_at(head, at + 6) == 4)
        return at + 12 + std::uint64_t(u32_at(head, at + 8));
    // Without it: the elements of group 0002, one after the other.
    while (head.size() >= at + 8 && u16_at(head, at) == 0x0002) {
        const std::string_view vr = head.substr(at + 4, 2);
        if (long_length_vr(vr)) {
            if (head.size() < at + 12) return 0;
            at += 12 + std::size_t(u32_at(head, at + 8));
        } else {
            at += 8 + std::size_t(u16_at(head, at + 6));
        }
    }
    return at <= head.size() ? at : 0;
}

bool same_data_set(const std::string& a, const std::string& b) {
    std::ifstream in_a = open_at(a, offset_of_file(a));
    std::ifstream in_b = open_at(b, offset_of_file(b));
    std::vector<char> chunk_a(kChunkBytes), chunk_b(kChunkBytes);
    for (;;) {
        in_a.read(chunk_a.data(), std::streamsize(chunk_a.size()));
        in_b.read(chunk_b.data(), std::streamsize(chunk_b.size()));
        const std::streamsize got_a = in_a.gcount(), got_b = in_b.gcount();
        if (in_a.bad()) throw_errno("cannot read", a, errno);
        if (in_b.bad()) throw_errno("cannot read", b, errno);
        if (got_a != got_b || !std::equal(chunk_a.begin(), chunk_a.begin() + got_a, chunk_b.begin())) return false;
        if (got_a < std::streamsize(kChunkBytes)) return true;
    }
}

}  // namespace scalestain
