// An ICC colour profile for sRGB (IEC 61966-2-1), for the Optical Path of RGB whole-slide images, which
// must carry one. Built in code so that no profile file has to be installed.
#pragma once

#include <cstdint>
#include <vector>

namespace scalestain {

// The bytes of a minimal valid ICC version 2.1 display profile: RGB to the XYZ connection space with the
// sRGB primaries (Bradford-adapted to D50), the D50 white point and the sRGB tone curve sampled at 1024
// points; description "sRGB IEC61966-2.1". The same bytes on every call. Thread-safe; never throws except
// std::bad_alloc.
std::vector<std::uint8_t> srgb_icc_profile();

}  // namespace scalestain
