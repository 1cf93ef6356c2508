#pragma once
// The interface every frame producer implements: camera drivers (V4L2, libcamera, with GPIO
// trigger times) and the dataset player. The Runner calls it from the "source" thread only.
//
// next() fills an already-allocated slot: raw pixels (slot.raw, width() x height()) and the
// metadata of DESIGN.md §3 (sequence, t_sensor_ns, exposure, gain, trigger, flags). The source
// owns the sequence numbering so that frames it lost itself (a driver overrun) show as gaps.
// It must not allocate per frame. It may wait for the next frame (a camera blocks in
// VIDIOC_DQBUF for at most about a frame period; the player may sleep for real-time pacing) but
// must return within a bounded time so that shutdown is prompt: return NoFrame on a timeout.
//
// Thread-safety: thread-bound. start() is called by the Runner's owner before the source thread
// exists (so its error can be returned directly); next() and stop() then run on the source
// thread only. width()/height() are fixed after construction and may be read from any thread.

#include <cstdint>

#include "core/error.h"

namespace lumaslam::pipeline {

struct FrameSlot;

enum class SourceStatus {
  Frame,        // slot filled
  NoFrame,      // nothing this time (timeout, skipped); slot untouched, call again
  EndOfStream,  // no more frames (dataset finished, device gone for good)
};

class FrameSource {
 public:
  FrameSource() = default;
  FrameSource(const FrameSource&) = delete;
  FrameSource& operator=(const FrameSource&) = delete;
  FrameSource(FrameSource&&) = delete;
  FrameSource& operator=(FrameSource&&) = delete;
  virtual ~FrameSource() = default;

  [[nodiscard]] virtual const char* name() const = 0;
  [[nodiscard]] virtual int width() const = 0;
  [[nodiscard]] virtual int height() const = 0;

  // Opens/starts streaming. May allocate.
  virtual Result<void> start() = 0;
  // Per frame. An error ends the run (the Runner drains and reports it).
  virtual Result<SourceStatus> next(FrameSlot& slot) = 0;
  // Stops streaming; idempotent.
  virtual void stop() = 0;

  // lumaslam's exposure control (pipeline/exposure_control.h, run by the Runner on the source
  // thread): whether this source applies an exposure asked per frame, how many frames after
  // the request the exposure takes effect (a driver queueing buffers with their controls
  // applies it to the frames it queues from then on), and the request itself (µs; source
  // thread only; no allocation, no blocking). A source that cannot is left to the camera's
  // own exposure (the defaults).
  [[nodiscard]] virtual bool controlsExposure() const { return false; }
  [[nodiscard]] virtual int exposureLatencyFrames() const { return 1; }
  virtual void requestExposure(double exposure_us) { (void)exposure_us; }
};

}  // namespace lumaslam::pipeline
