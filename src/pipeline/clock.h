#pragma once
// Time for the pipeline: CLOCK_MONOTONIC nanoseconds, plus a small Clock interface so that the
// dataset player's real-time pacing can be tested with a fake clock instead of sleeping.
//
// Thread-safety: monotonicNs() is reentrant; SteadyClock is stateless and thread-safe.

#include <chrono>
#include <cstdint>
#include <thread>

#include "core/clock.h"

namespace lumaslam::pipeline {

// CLOCK_MONOTONIC, ns (core/clock.h). Never allocates, never blocks.
using lumaslam::monotonicNs;

class Clock {
 public:
  Clock() = default;
  Clock(const Clock&) = delete;
  Clock& operator=(const Clock&) = delete;
  Clock(Clock&&) = delete;
  Clock& operator=(Clock&&) = delete;
  virtual ~Clock() = default;

  [[nodiscard]] virtual std::int64_t nowNs() = 0;
  virtual void sleepUntilNs(std::int64_t t_ns) = 0;
};

class SteadyClock final : public Clock {
 public:
  [[nodiscard]] std::int64_t nowNs() override { return monotonicNs(); }
  void sleepUntilNs(std::int64_t t_ns) override {
    std::this_thread::sleep_until(
        std::chrono::steady_clock::time_point(std::chrono::nanoseconds(t_ns)));
  }
};

}  // namespace lumaslam::pipeline
