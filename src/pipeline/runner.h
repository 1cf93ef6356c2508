#pragma once
// The thin threaded layer over the stages (DESIGN.md §2):
//
//   source thread ──ring 0──► stage 0 thread ──ring 1──► stage 1 thread ... ──► release
//
// Each stage runs on the thread-table entry named by Stage::threadName(); slot indices travel
// through SpscRings; the last reader releases the slot to the FramePool. runSync() runs the same
// stages on the calling thread, one frame at a time, deterministically (tests, evaluation).
//
// Overflow: with OverflowPolicy::DropOldest (live cameras, --realtime) the source never waits:
// a full ring drops its oldest frame, and when the pool itself is empty the source reclaims the
// oldest frame waiting in ring 0; only when every slot is held downstream does a frame go into a
// private scratch slot and get dropped ("pool exhausted"). Why WaitForSpace exists too: replaying
// a dataset as fast as possible must not lose frames to scheduling noise, or evaluation results
// would vary run to run; there the source (and only the source, which is then not a camera)
// waits for space. Stages never wait on a downstream ring under DropOldest.
//
// Shutdown: requestStop() or SIGINT/SIGTERM (shutdown.h, polled once per frame) stop the
// source; every frame already in a ring is still processed and released (drain); join() returns
// when all threads are done. Invariant afterwards:
//   frames_in == frames_completed + frames_consumed + droppedTotal(), pool.freeCount() == size.
//
// Waiting consumers spin briefly, then yield, then sleep 100 µs: bounded latency without a
// futex per push on the producer side (the producer must stay cheap and non-blocking).
//
// Thread-safety: the Runner's own methods are thread-bound to the owner thread, except
// requestStop() and stats(), which are thread-safe once start() has returned (stats() allocates:
// call it from a status thread, never from the frame path). stats() does not carry
// source_error; the RunStats returned by join()/run()/runSync() does.

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "core/error.h"
#include "pipeline/exposure_control.h"
#include "pipeline/frame.h"
#include "pipeline/frame_pool.h"
#include "pipeline/frame_source.h"
#include "pipeline/latency_histogram.h"
#include "pipeline/spsc_ring.h"
#include "pipeline/stage.h"
#include "pipeline/thread_table.h"

namespace lumaslam::pipeline {

enum class OverflowPolicy { DropOldest, WaitForSpace };

struct RunnerConfig {
  std::uint32_t ring_capacity = 4;  // per ring, rounded up to a power of two
  OverflowPolicy overflow = OverflowPolicy::DropOldest;
  ThreadTable threads = ThreadTable::unpinned();
  std::string source_thread = "source";  // thread-table entry of the source loop
  std::uint64_t warmup_frames = 100;     // allocations are counted after this many frames
  std::uint64_t max_frames = 0;          // stop after this many frames in; 0 = until the end
  bool stop_on_signal = true;            // poll shutdown::requested() once per frame
  // lumaslam's exposure control: when set and the source controlsExposure(), every frame the
  // source delivers (its exposure and sampled mean grey level) gives the exposure the source is
  // asked for next, with the calibration sweep while `sweep_wanted()` (read once per frame,
  // on the source thread; typically InlineCalibration::wantsExposureSweep). Both are lent.
  ExposureControl* exposure_control = nullptr;
  std::function<bool()> sweep_wanted;
};

struct StageStats {
  std::string name;
  std::uint64_t processed = 0;
  std::uint64_t consumed = 0;  // StageResult::Consume
  std::uint64_t errors = 0;    // StageResult::Error
  // Frames missing from the sequence this stage saw (upstream drops, or frames an earlier stage
  // consumed); each such frame has FlagDroppedBefore set.
  std::uint64_t sequence_gaps = 0;
  std::uint64_t ring_dropped = 0;       // oldest frames dropped from this stage's input ring
  std::uint64_t allocs_in_process = 0;  // heap allocations inside process() after warm-up
  std::uint64_t allocs_on_thread = 0;   // whole per-frame loop on its thread after warm-up
  std::int64_t latency_p50_ns = 0;      // process() time
  std::int64_t latency_p99_ns = 0;
  std::int64_t latency_max_ns = 0;
};

struct RunStats {
  std::uint64_t frames_in = 0;               // frames the source delivered
  std::uint64_t frames_completed = 0;        // frames that left the last stage
  std::uint64_t frames_consumed = 0;         // frames a stage ended early (Consume or Error)
  std::uint64_t dropped_pool_exhausted = 0;  // frames lost because no slot was free at all
  std::uint64_t pool_exhausted_events = 0;   // times the pool was found empty (overruns)
  std::uint64_t source_sequence_gaps = 0;    // frames the source itself lost (driver overruns)
  std::uint64_t source_allocs = 0;           // source thread (sync: the one thread) after warm-up
  std::vector<StageStats> stages;
  std::int64_t end_to_end_p50_ns = 0;  // t_enqueue -> last stage done
  std::int64_t end_to_end_p99_ns = 0;
  std::vector<ThreadOutcome> threads;  // what each thread got from the table
  std::optional<Error> source_error;   // the error that ended the run, if any
  bool stopped_by_request = false;     // requestStop() / shutdown::request() / signal
  int signal = 0;                      // the signal that stopped it, 0 if none
  bool alloc_counting = false;         // alloc figures are real (alloc::available())

  [[nodiscard]] std::uint64_t droppedTotal() const;
  // Heap allocations on the per-frame path after warm-up, all threads.
  [[nodiscard]] std::uint64_t allocsAfterWarmup() const;
};

class Runner {
 public:
  // Lends pool, source and stages (they must outlive the Runner). Allocates the rings.
  static Result<std::unique_ptr<Runner>> create(FramePool& pool, FrameSource& source,
                                                std::span<Stage* const> stages,
                                                RunnerConfig config);
  // Slots needed so that the pool never runs dry with every ring full and every thread busy.
  static std::uint32_t minPoolSlots(std::uint32_t ring_capacity, std::size_t stages);

  Runner(const Runner&) = delete;
  Runner& operator=(const Runner&) = delete;
  Runner(Runner&&) = delete;
  Runner& operator=(Runner&&) = delete;
  ~Runner();  // requestStop() + join() if still running

  // Threaded: starts the source, then the stage threads and the source thread.
  Result<void> start();
  // Thread-safe and async-signal-safe: the source stops at its next frame and the rings drain.
  void requestStop();
  // Waits for the source to end (or a stop) and the drain to finish; joins every thread.
  RunStats join();
  // start() + join().
  Result<RunStats> run();
  // Same stages on the calling thread, one frame through all stages at a time. No rings, no
  // drops; deterministic.
  Result<RunStats> runSync();

  // Thread-safe: true once the source has ended and the last stage has drained, i.e. join()
  // will not wait (the owner polls it to print progress).
  [[nodiscard]] bool finished() const { return finished_.load(std::memory_order_acquire); }

  // Live snapshot (exact after join()).
  [[nodiscard]] RunStats stats() const;

  // Liveness for a watchdog: every pipeline thread (the source first, then each stage) bumps
  // its counter once per loop iteration, idle polls included, so a counter that stops moving
  // means a thread is stuck inside a call (a hung driver, a stage that never returns).
  // Allocation-free; fills min(out.size(), threadCount()) entries and returns that count.
  [[nodiscard]] std::size_t threadCount() const { return num_stages_ + 1; }
  std::size_t heartbeats(std::span<std::uint64_t> out) const;

 private:
  struct StageState;
  enum class Step { Frame, NoFrame, End };

  Runner(FramePool& pool, FrameSource& source, std::span<Stage* const> stages, RunnerConfig config);
  bool stopRequested();
  SlotIndex acquireSlot();
  Step produce(SlotIndex& out);
  void deliver(std::size_t stage, SlotIndex idx);
  void handleFrame(std::size_t stage, SlotIndex idx);
  void produceUntilEnd();
  void sourceLoop();
  void stageLoop(std::size_t stage);

  FramePool& pool_;
  FrameSource& source_;
  RunnerConfig config_;
  std::size_t num_stages_ = 0;
  std::unique_ptr<StageState[]> stages_;
  std::unique_ptr<FrameSlot> scratch_;  // receives frames that have no slot (then dropped)
  bool sync_ = false;
  std::atomic<bool> running_{false};
  std::atomic<bool> finished_{false};

  std::atomic<bool> stop_{false};
  std::atomic<bool> stopped_by_request_{false};
  // Source-thread counters (single writer, relaxed; read by stats()).
  std::atomic<std::uint64_t> frames_in_{0};
  std::atomic<std::uint64_t> dropped_exhausted_{0};
  std::atomic<std::uint64_t> source_gaps_{0};
  std::atomic<std::uint64_t> source_allocs_{0};
  std::atomic<std::uint64_t> source_heartbeat_{0};
  std::uint64_t next_source_seq_ = 0;
  bool have_source_seq_ = false;
  // Written by the last stage's thread.
  std::atomic<std::uint64_t> completed_{0};
  LatencyHistogram end_to_end_;

  ThreadHandle source_thread_;
  ThreadOutcome source_outcome_;
  std::optional<Error> source_error_;  // written by the source thread, read after join
};

}  // namespace lumaslam::pipeline
