#pragma once
// A driver's 32-bit frame sequence turned into the pipeline's 64-bit one (DESIGN.md §3), shared
// by the V4L2 and libcamera sources:
//   - steady: the 32-bit delta to the previous frame (so a wrap is just a delta), a delta > 1 is
//     a gap of delta - 1 lost frames; a delta of 0 (a driver repeating itself) still advances;
//   - after a reopen (resync()): the driver restarts from any value, so the loss is estimated
//     from the time gap, in periods of the nominal rate or, without one, of the last observed
//     frame interval; the frame is flagged as a gap either way.
// Pure; thread-bound (the thread that sees the frames).

#include <cstdint>

namespace lumaslam::drivers {

class SequenceTracker {
 public:
  struct Step {
    std::uint64_t sequence = 0;  // the 64-bit sequence of this frame
    std::uint64_t lost = 0;      // frames missing before it
    bool gap = false;            // FlagDroppedBefore
  };

  // fps <= 0: unknown (the observed interval is used after a reopen).
  explicit SequenceTracker(double fps = 0.0) : fps_(fps) {}
  void setFps(double fps) { fps_ = fps; }

  Step next(std::uint32_t driver_sequence, std::int64_t t_ns);
  // The device was reopened: the next frame's driver sequence bears no relation to the last.
  void resync() { resync_ = true; }

 private:
  double fps_;
  bool have_last_ = false;
  bool resync_ = false;
  std::uint64_t out_ = 0;
  std::uint32_t last_driver_ = 0;
  std::int64_t last_t_ns_ = 0;
  std::int64_t interval_ns_ = 0;  // last interval between consecutive frames (delta 1)
};

}  // namespace lumaslam::drivers
