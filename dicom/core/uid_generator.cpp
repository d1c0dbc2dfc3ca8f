#include "dicom/core/uid_generator.hpp"

#include <algorithm>

#include "pipeline/base/sha256.hpp"

namespace scalestain {

std::string derive_uid(std::initializer_list<std::string_view> parts) {
    std::string message;
    for (std::string_view part : parts) {
        message += std::to_string(part.size());
        message += ':';
        message += part;
    }
    Sha256Digest digest = sha256(message);
    // RFC 9562 version 8 (custom) in the top nibble of octet 6, variant 0b10 in the top bits of octet 8.
    digest[6] = std::uint8_t((digest[6] & 0x0f) | 0x80);
    digest[8] = std::uint8_t((digest[8] & 0x3f) | 0x80);

    unsigned __int128 value = 0;
    for (int i = 0; i < 16; ++i) value = (value << 8) | digest[i];
    std::string digits;
    do {
        digits.push_back(char('0' + int(value % 10)));
        value /= 10;
    } while (value != 0);
    std::reverse(digits.begin(), digits.end());
    return "2.25." + digits;
}

}  // namespace scalestain
