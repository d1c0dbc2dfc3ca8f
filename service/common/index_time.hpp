// How the index stores times: integer milliseconds since the Unix epoch (UTC). Pure, thread-safe.
#pragma once

#include <chrono>
#include <cstdint>

namespace scalestain {

using WallClock = std::chrono::system_clock;
using WallTime = WallClock::time_point;

inline std::int64_t to_index_time(WallTime t) noexcept {
    return std::chrono::duration_cast<std::chrono::milliseconds>(t.time_since_epoch()).count();
}

inline WallTime from_index_time(std::int64_t ms) noexcept {
    return WallTime(std::chrono::duration_cast<WallClock::duration>(std::chrono::milliseconds(ms)));
}

}  // namespace scalestain
