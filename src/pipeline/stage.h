#pragma once
// A pipeline stage: one algorithm step with libcamera's init/configure/process lifecycle
// reduced to what the frame path needs. configure() runs at start-up and may allocate;
// process() runs once per frame and must not allocate, throw or block (the Runner measures its
// heap allocations after warm-up, so a violation shows in stats.json and in the alloc test).
//
// Stages know nothing about threads or rings: tests call process() directly; the Runner runs
// each stage on the thread named by threadName() from the thread table.
//
// Thread-safety: thread-bound. A stage's process() is only ever called from one thread.

namespace lumaslam::pipeline {

struct FrameSlot;

enum class StageResult {
  Forward,  // hand the frame to the next stage (or finish it if this is the last)
  Consume,  // this stage is done with the frame and the rest of the chain should skip it
  Error,    // processing failed for this frame; counted, the frame is released
};

class Stage {
 public:
  Stage() = default;
  Stage(const Stage&) = delete;
  Stage& operator=(const Stage&) = delete;
  Stage(Stage&&) = delete;
  Stage& operator=(Stage&&) = delete;
  virtual ~Stage() = default;

  // Short, stable, for logs and stats.json.
  [[nodiscard]] virtual const char* name() const = 0;
  // The thread-table entry this stage runs on (e.g. "photometric", "tracking").
  [[nodiscard]] virtual const char* threadName() const = 0;
  virtual StageResult process(FrameSlot& slot) = 0;
};

}  // namespace lumaslam::pipeline
