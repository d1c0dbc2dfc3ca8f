// The instance parser (the index attributes of read_instance_header and the pyramid description of
// describe_instance) on arbitrary bytes written to a file, since both read files: scalestain::Error is
// their answer to bad input, anything else (a crash, std::bad_alloc, another exception) is a finding.
#include <unistd.h>

#include <cstdio>
#include <string>

#include "dicom/core/instance_header.hpp"
#include "dicom/read/detail/instance_description.hpp"
#include "fuzz_target.hpp"
#include "pipeline/base/error.hpp"

namespace {

const std::string& scratch_path() {
    // One file per process, in the RAM-backed /dev/shm when there is one: inputs are written at every run.
    static const std::string path = std::string(::access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp") +
                                    "/scalestain-fuzz-parser-" + std::to_string(::getpid()) + ".dcm";
    return path;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string& path = scratch_path();
    if (std::FILE* f = std::fopen(path.c_str(), "wb")) {
        std::fwrite(data, 1, size, f);
        std::fclose(f);
    } else {
        return 0;
    }
    try {
        (void)scalestain::read_instance_header(path);
    } catch (const scalestain::Error&) {}
    try {
        (void)scalestain::describe_instance(path);
    } catch (const scalestain::Error&) {}
    std::remove(path.c_str());
    return 0;
}
