#include "dicom/core/explicit_vr_bytes.hpp"

namespace scalestain {
namespace {

void append_tag_and_vr(std::vector<std::uint8_t>& out, std::uint16_t group, std::uint16_t element,
                       std::string_view vr) {
    append_u16(out, group);
    append_u16(out, element);
    out.push_back(std::uint8_t(vr[0]));
    out.push_back(std::uint8_t(vr[1]));
}

}  // namespace

void append_u16(std::vector<std::uint8_t>& out, std::uint16_t value) {
    out.push_back(std::uint8_t(value));
    out.push_back(std::uint8_t(value >> 8));
}

void append_u32(std::vector<std::uint8_t>& out, std::uint32_t value) {
    append_u16(out, std::uint16_t(value));
    append_u16(out, std::uint16_t(value >> 16));
}

void append_element_header(std::vector<std::uint8_t>& out, std::uint16_t group, std::uint16_t element,
                           std::string_view vr, std::uint16_t length) {
    append_tag_and_vr(out, group, element, vr);
    append_u16(out, length);
}

void append_long_element_header(std::vector<std::uint8_t>& out, std::uint16_t group, std::uint16_t element,
                                std::string_view vr, std::uint32_t length) {
    append_tag_and_vr(out, group, element, vr);
    append_u16(out, 0);
    append_u32(out, length);
}

void append_item_header(std::vector<std::uint8_t>& out, std::uint16_t element, std::uint32_t length) {
    append_u16(out, 0xFFFE);
    append_u16(out, element);
    append_u32(out, length);
}

}  // namespace scalestain
