// Cryptographically secure random bytes (OpenSSL's RAND_bytes, seeded by the kernel): the secrets of
// HTTP bearer tokens.
#pragma once

#include <cstddef>
#include <string>

namespace scalestain {

// `count` random bytes. Throws Error(Internal) when the generator cannot deliver them.
std::string random_bytes(std::size_t count);

}  // namespace scalestain
