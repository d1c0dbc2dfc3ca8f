#include "pipeline/base/sha256.hpp"

#include <openssl/evp.h>

#include "pipeline/base/error.hpp"

namespace scalestain {

Sha256Digest sha256(std::string_view data) {
    Sha256Digest digest{};
    unsigned int length = 0;
    // EVP_Digest picks the processor's SHA extensions or AVX2 code where they exist: several GB/s, so the
    // digest of a received slide costs little beside its fsync.
    if (EVP_Digest(data.data(), data.size(), digest.data(), &length, EVP_sha256(), nullptr) != 1 ||
        length != digest.size()) {
        throw Error(ErrorCode::Internal, "SHA-256: libcrypto's EVP_Digest failed");
    }
    return digest;
}

std::string to_hex(const Sha256Digest& digest) {
    static constexpr char kDigits[] = "0123456789abcdef";
    std::string text;
    text.reserve(digest.size() * 2);
    for (std::uint8_t b : digest) {
        text.push_back(kDigits[b >> 4]);
        text.push_back(kDigits[b & 15]);
    }
    return text;
}

}  // namespace scalestain
