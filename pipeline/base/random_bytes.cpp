#include "pipeline/base/random_bytes.hpp"

#include <openssl/rand.h>

#include "pipeline/base/error.hpp"

namespace scalestain {

std::string random_bytes(std::size_t count) {
    std::string out(count, '\0');
    if (count && RAND_bytes(reinterpret_cast<unsigned char*>(out.data()), int(count)) != 1)
        throw Error(ErrorCode::Internal, "the random generator failed");
    return out;
}

}  // namespace scalestain
