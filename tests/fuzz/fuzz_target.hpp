// The libFuzzer entry point every target in tests/fuzz defines. Built with -DSCALESTAIN_FUZZ=ON (clang,
// -fsanitize=fuzzer) it is driven by libFuzzer; in the normal build replay_main.cpp calls it once per
// file of a corpus, so that past findings stay fixed in every test run.
#pragma once

#include <cstddef>
#include <cstdint>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);
