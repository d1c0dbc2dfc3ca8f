// Internal to dicom/: the byte encodings of Explicit VR Little Endian element, item and delimiter headers
// (PS3.5 7.1.2, 7.5), for the parts of an instance written as raw bytes after the header DCMTK wrote (Pixel
// Data, the Per-Frame Functional Groups of a TILED_SPARSE level). Each function appends to `out`. Pure,
// thread-safe.
#pragma once

#include <cstdint>
#include <string_view>
#include <vector>

namespace scalestain {

inline constexpr std::uint32_t kUndefinedLength = 0xFFFFFFFF;
// Elements of group FFFE: Item, Item Delimitation Item, Sequence Delimitation Item.
inline constexpr std::uint16_t kItem = 0xE000;
inline constexpr std::uint16_t kItemEnd = 0xE00D;
inline constexpr std::uint16_t kSequenceEnd = 0xE0DD;

void append_u16(std::vector<std::uint8_t>& out, std::uint16_t value);
void append_u32(std::vector<std::uint8_t>& out, std::uint32_t value);

// Tag, VR and 16-bit length of an element of a VR such as DS or SL. `vr` has two characters.
void append_element_header(std::vector<std::uint8_t>& out, std::uint16_t group, std::uint16_t element,
                           std::string_view vr, std::uint16_t length);
// Tag, VR, two reserved bytes and 32-bit length of an element of a VR such as OB or SQ (`length` may be
// kUndefinedLength).
void append_long_element_header(std::vector<std::uint8_t>& out, std::uint16_t group, std::uint16_t element,
                                std::string_view vr, std::uint32_t length);
// Item or delimiter `element` (kItem, kItemEnd, kSequenceEnd) of group FFFE with `length`.
void append_item_header(std::vector<std::uint8_t>& out, std::uint16_t element, std::uint32_t length);

}  // namespace scalestain
