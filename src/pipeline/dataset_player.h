#pragma once
// Plays a recorded io::Dataset through the FrameSource interface, so replay exercises exactly
// the code path of a live camera (DESIGN.md §6).
//
// Pacing: as fast as possible by default (pair with OverflowPolicy::WaitForSpace for lossless,
// reproducible evaluation). With `realtime`, frame i is released at
//   start + (t_i - t_first)
// on the given clock, like a camera: the player never waits for the pipeline, so a lagging
// consumer causes ring drops (counted) instead of slowing playback. If the player itself falls
// behind (slow decode) by more than `late_skip_periods` frame periods it skips frames rather
// than replaying the past; skipped frames appear as sequence gaps (sequence = dataset index).
//
// Metadata: exposure from the dataset when known (else FlagExposureUnknown), gain unknown
// (FlagGainUnknown), no trigger.
//
// Thread-safety: thread-bound (the source thread), like the io::Dataset it reads.

#include <cstddef>
#include <cstdint>

#include "io/dataset.h"
#include "pipeline/clock.h"
#include "pipeline/frame_source.h"

namespace lumaslam::pipeline {

struct PlayerConfig {
  bool realtime = false;
  double late_skip_periods = 2.0;  // realtime only; <= 0 never skips
  std::size_t first = 0;           // first frame index to play
  std::size_t count = 0;           // frames to play, 0 = to the end
  Clock* clock = nullptr;          // pacing clock (tests pass a fake); nullptr = steady clock
};

class DatasetPlayer final : public FrameSource {
 public:
  // Lends the dataset (must outlive the player).
  DatasetPlayer(io::Dataset& dataset, PlayerConfig config);

  [[nodiscard]] const char* name() const override { return "dataset"; }
  [[nodiscard]] int width() const override { return dataset_.width(); }
  [[nodiscard]] int height() const override { return dataset_.height(); }

  Result<void> start() override;
  Result<SourceStatus> next(FrameSlot& slot) override;
  void stop() override {}

  [[nodiscard]] std::uint64_t lateSkipped() const { return late_skipped_; }
  [[nodiscard]] std::uint64_t played() const { return played_; }

 private:
  io::Dataset& dataset_;
  PlayerConfig config_;
  SteadyClock steady_;
  Clock* clock_;
  std::size_t index_ = 0;
  std::size_t end_ = 0;
  std::int64_t t0_clock_ns_ = 0;
  std::int64_t t0_data_ns_ = 0;
  std::int64_t late_skip_ns_ = 0;
  std::uint64_t late_skipped_ = 0;
  std::uint64_t played_ = 0;
};

}  // namespace lumaslam::pipeline
