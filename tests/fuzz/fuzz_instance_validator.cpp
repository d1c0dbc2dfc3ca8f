// The intake validator on arbitrary bytes (a Part 10 file or a bare data set): it must return a problem
// or nothing, never crash, hang or allocate without bound. Its answer must also agree with itself: a
// refusal always names an attribute.
#include <cstdlib>

#include "dicom/read/instance_validator.hpp"
#include "fuzz_target.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const auto problem = scalestain::validate_instance_bytes(data, size);
    if (problem && problem->attribute.empty()) std::abort();  // every refusal names what it refuses
    return 0;
}
