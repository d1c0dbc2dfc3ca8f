#include "dicom/read/fragment_index.hpp"

#include <algorithm>
#include <cstdint>
#include <string>

#include <dcmtk/dcmdata/dcdeftag.h>

#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

std::uint32_t le32(const std::uint8_t* p) {
    return std::uint32_t(p[0]) | std::uint32_t(p[1]) << 8 | std::uint32_t(p[2]) << 16 | std::uint32_t(p[3]) << 24;
}

// Maps byte offsets (relative to the first fragment item after the Basic Offset Table) to item numbers;
// returns false when an offset does not fall on an item boundary.
bool ranges_from_offsets(const std::vector<std::uint64_t>& offsets, const std::vector<Uint32>& lengths,
                         std::vector<FragmentRange>& out) {
    std::vector<std::uint64_t> starts;  // byte position of each fragment item
    std::uint64_t position = 0;
    for (Uint32 length : lengths) {
        starts.push_back(position);
        position += 8 + std::uint64_t(length);
    }
    out.clear();
    for (std::size_t f = 0; f < offsets.size(); ++f) {
        const auto it = std::lower_bound(starts.begin(), starts.end(), offsets[f]);
        if (it == starts.end() || *it != offsets[f]) return false;
        const Uint32 first = Uint32(it - starts.begin()) + 1;
        if (!out.empty()) {
            if (first <= out.back().first_item) return false;
            out.back().item_count = first - out.back().first_item;
        }
        out.push_back({first, 0});
    }
    if (!out.empty()) {
        const Uint32 end = Uint32(lengths.size()) + 1;
        if (end <= out.back().first_item) return false;
        out.back().item_count = end - out.back().first_item;
    }
    return true;
}

}  // namespace

FragmentIndex index_fragments(DcmPixelSequence& fragments, DcmItem& ds, int number_of_frames, PixelEncoding encoding,
                              DcmFileCache& cache) {
    FragmentIndex index;
    for (DcmObject* item = fragments.nextInContainer(nullptr); item; item = fragments.nextInContainer(item))
        index.items.push_back(static_cast<DcmPixelItem*>(item));
    const Uint32 items = Uint32(index.items.size());
    if (items < 2) throw Error(ErrorCode::CorruptData, "encapsulated pixel data has no fragments");
    std::vector<Uint32> lengths;
    for (Uint32 i = 1; i < items; ++i) lengths.push_back(index.items[i]->getLength());
    std::vector<FragmentRange>& frames = index.frames;
    if (number_of_frames == 1) {
        frames = {{1, items - 1}};
        return index;
    }
    const Uint64* extended = nullptr;
    unsigned long extended_count = 0;
    if (ds.findAndGetUint64Array(DCM_ExtendedOffsetTable, extended, &extended_count).good() && extended &&
        extended_count == static_cast<unsigned long>(number_of_frames)) {
        if (ranges_from_offsets(std::vector<std::uint64_t>(extended, extended + extended_count), lengths, frames))
            return index;
    }
    DcmPixelItem* table = index.items[0];
    if (table->getLength() == 4u * Uint32(number_of_frames)) {
        Uint8* bytes = nullptr;
        if (table->getUint8Array(bytes).good() && bytes) {
            std::vector<std::uint64_t> offsets;
            for (int f = 0; f < number_of_frames; ++f) offsets.push_back(le32(bytes + 4 * f));
            if (ranges_from_offsets(offsets, lengths, frames)) return index;
        }
    }
    if (lengths.size() == std::size_t(number_of_frames)) {
        frames.clear();
        for (Uint32 i = 1; i < items; ++i) frames.push_back({i, 1});
        return index;
    }
    const std::uint8_t second = encoding == PixelEncoding::Jpeg2000 || encoding == PixelEncoding::Htj2k ? 0x4F : 0xD8;
    frames.clear();
    for (Uint32 i = 1; i < items; ++i) {
        DcmPixelItem* item = index.items[i];
        std::uint8_t head[2] = {0, 0};
        if (item->getLength() >= 2 && item->getPartialValue(head, 0, 2, &cache).good() && head[0] == 0xFF &&
            head[1] == second) {
            frames.push_back({i, 1});
        } else if (!frames.empty()) {
            ++frames.back().item_count;
        }
    }
    if (frames.size() != std::size_t(number_of_frames)) {
        throw Error(ErrorCode::CorruptData, std::to_string(lengths.size()) + " fragments hold " +
                                                std::to_string(frames.size()) +
                                                " frame starts but the file "
                                                "declares " +
                                                std::to_string(number_of_frames) + " frames");
    }
    return index;
}

}  // namespace scalestain
