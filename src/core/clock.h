#pragma once
// CLOCK_MONOTONIC time in nanoseconds, the one clock every module measures durations with.
// Reentrant; never allocates, never blocks.

#include <chrono>
#include <cstdint>

namespace lumaslam {

// std::chrono::steady_clock is CLOCK_MONOTONIC on Linux.
inline std::int64_t monotonicNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

}  // namespace lumaslam
