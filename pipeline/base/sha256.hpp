// SHA-256 (FIPS 180-4), from OpenSSL's libcrypto: the content digest of stored instances and the hash
// behind derived UIDs. Every function is thread-safe.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>

namespace scalestain {

using Sha256Digest = std::array<std::uint8_t, 32>;

// SHA-256 of `data`. Throws Error(Internal) only if libcrypto fails (it does not for SHA-256 in practice).
Sha256Digest sha256(std::string_view data);

// Lower-case hexadecimal text of a digest (64 characters).
std::string to_hex(const Sha256Digest& digest);

}  // namespace scalestain
