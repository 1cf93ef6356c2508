#include "pipeline/runner.h"

#include <chrono>
#include <thread>
#include <utility>

#include <spdlog/spdlog.h>

#include "pipeline/alloc_counter.h"
#include "pipeline/clock.h"
#include "pipeline/shutdown.h"

namespace lumaslam::pipeline {

namespace {

// The exposure control's mean grey level reads every 4th pixel of every 4th row.
constexpr int kExposureMeanStep = 4;

// A CPU hint for spin loops (x86 PAUSE / Arm YIELD), nothing elsewhere. Inline asm rather
// than intrinsics so the same source builds for every target.
inline void cpuRelax() {
#if defined(__x86_64__) || defined(__i386__)
  asm volatile("pause");
#elif defined(__aarch64__) || defined(__arm__)
  asm volatile("yield");
#endif
}

// Consumer-side idle strategy: spin briefly (a frame usually follows within microseconds when
// the pipeline is busy), then yield, then sleep 100 µs so an idle stage costs no CPU. Never used
// by a DropOldest producer. Why not a futex: the producer would pay a syscall per push to wake
// a sleeper, and on a 30 fps camera 100 µs of extra latency is 0.3 % of a frame period.
class Backoff {
 public:
  void idle() {
    ++n_;
    if (n_ <= kSpins) {
      cpuRelax();
    } else if (n_ <= kSpins + kYields) {
      std::this_thread::yield();
    } else {
      std::this_thread::sleep_for(std::chrono::microseconds(100));
    }
  }
  void reset() { n_ = 0; }

 private:
  static constexpr int kSpins = 256;
  static constexpr int kYields = 32;
  int n_ = 0;
};

void bump(std::atomic<std::uint64_t>& a, std::uint64_t by = 1) {
  a.store(a.load(std::memory_order_relaxed) + by, std::memory_order_relaxed);
}

}  // namespace

// Per-stage state. Counters have a single writer (the stage's thread), so they are relaxed
// atomics only so that stats() can read them while the pipeline runs.
struct Runner::StageState {
  Stage* stage = nullptr;
  std::unique_ptr<SpscRing> in;            // the ring feeding this stage
  std::atomic<bool> upstream_done{false};  // the producer of `in` will push no more
  std::atomic<std::uint64_t> processed{0};
  std::atomic<std::uint64_t> consumed{0};
  std::atomic<std::uint64_t> errors{0};
  std::atomic<std::uint64_t> gaps{0};
  std::atomic<std::uint64_t> allocs_in_process{0};
  std::atomic<std::uint64_t> allocs_on_thread{0};
  std::atomic<std::uint64_t> heartbeat{0};
  LatencyHistogram latency;
  std::uint64_t next_seq = 0;
  bool have_seq = false;
  ThreadHandle thread;
  ThreadOutcome outcome;
};

std::uint64_t RunStats::droppedTotal() const {
  std::uint64_t n = dropped_pool_exhausted;
  for (const auto& s : stages) {
    n += s.ring_dropped;
  }
  return n;
}

std::uint64_t RunStats::allocsAfterWarmup() const {
  std::uint64_t n = source_allocs;
  for (const auto& s : stages) {
    n += s.allocs_on_thread;
  }
  return n;
}

std::uint32_t Runner::minPoolSlots(std::uint32_t ring_capacity, std::size_t stages) {
  const SpscRing probe(ring_capacity);
  // Every ring full, every stage holding one frame, the source filling one.
  return static_cast<std::uint32_t>(probe.capacity() * stages + stages + 1);
}

Result<std::unique_ptr<Runner>> Runner::create(FramePool& pool, FrameSource& source,
                                               std::span<Stage* const> stages,
                                               RunnerConfig config) {
  if (stages.empty() || stages.size() > static_cast<std::size_t>(kMaxStages)) {
    return usageError("runner: needs 1.." + std::to_string(kMaxStages) + " stages, got " +
                      std::to_string(stages.size()));
  }
  for (Stage* s : stages) {
    if (s == nullptr) {
      return usageError("runner: null stage");
    }
  }
  if (source.width() != pool.config().width || source.height() != pool.config().height) {
    return usageError("runner: source '" + std::string(source.name()) + "' delivers " +
                      std::to_string(source.width()) + "x" + std::to_string(source.height()) +
                      " but the frame pool holds " + std::to_string(pool.config().width) + "x" +
                      std::to_string(pool.config().height));
  }
  if (config.ring_capacity < 2) {
    return usageError("runner: ring_capacity must be >= 2");
  }
  return std::unique_ptr<Runner>(new Runner(pool, source, stages, std::move(config)));
}

Runner::Runner(FramePool& pool, FrameSource& source, std::span<Stage* const> stages,
               RunnerConfig config)
    : pool_(pool),
      source_(source),
      config_(std::move(config)),
      num_stages_(stages.size()),
      stages_(std::make_unique<StageState[]>(stages.size())),
      scratch_(std::make_unique<FrameSlot>()) {
  for (std::size_t i = 0; i < num_stages_; ++i) {
    stages_[i].stage = stages[i];
    stages_[i].in = std::make_unique<SpscRing>(config_.ring_capacity);
  }
  scratch_->raw.resize(pool.config().width, pool.config().height);
}

Runner::~Runner() {
  if (running_.load(std::memory_order_acquire)) {
    requestStop();
    join();
  }
}

std::size_t Runner::heartbeats(std::span<std::uint64_t> out) const {
  const std::size_t n = std::min(out.size(), threadCount());
  for (std::size_t i = 0; i < n; ++i) {
    out[i] = i == 0 ? source_heartbeat_.load(std::memory_order_relaxed)
                    : stages_[i - 1].heartbeat.load(std::memory_order_relaxed);
  }
  return n;
}

void Runner::requestStop() {
  stop_.store(true, std::memory_order_release);
}

bool Runner::stopRequested() {
  if (stop_.load(std::memory_order_acquire) || (config_.stop_on_signal && shutdown::requested())) {
    stopped_by_request_.store(true, std::memory_order_relaxed);
    return true;
  }
  return false;
}

SlotIndex Runner::acquireSlot() {
  SlotIndex idx = pool_.tryAcquire();
  if (idx != kInvalidSlot) {
    return idx;
  }
  if (!sync_ && config_.overflow == OverflowPolicy::WaitForSpace) {
    Backoff backoff;
    while ((idx = pool_.tryAcquire()) == kInvalidSlot) {
      if (stopRequested()) {
        return kInvalidSlot;
      }
      backoff.idle();
    }
    return idx;
  }
  // Count the overrun (acquire() may also win a slot freed just now).
  idx = pool_.acquire();
  if (idx != kInvalidSlot) {
    return idx;
  }
  // Live source: take the oldest frame still waiting for stage 0. We own its slot (the
  // reference count stays 1) and the ring counts it as a drop. In sync mode nothing is queued:
  // every slot is held by someone else (a stage that addRef'd), so the frame is dropped.
  if (!sync_ && stages_[0].in->tryDropOldest(idx)) {
    return idx;
  }
  return kInvalidSlot;
}

Runner::Step Runner::produce(SlotIndex& out) {
  out = acquireSlot();
  if (out == kInvalidSlot && stopRequested()) {
    return Step::End;
  }
  FrameSlot& slot = out != kInvalidSlot ? pool_.slot(out) : *scratch_;
  slot.meta = FrameMeta{};
  Result<SourceStatus> status = source_.next(slot);
  if (!status || *status != SourceStatus::Frame) {
    if (out != kInvalidSlot) {
      pool_.release(out);
      out = kInvalidSlot;
    }
    if (!status) {
      source_error_ = status.error();
      return Step::End;
    }
    return *status == SourceStatus::NoFrame ? Step::NoFrame : Step::End;
  }
  bump(frames_in_);
  const std::uint64_t seq = slot.meta.sequence;
  if (have_source_seq_ && seq > next_source_seq_) {
    bump(source_gaps_, seq - next_source_seq_);
    slot.meta.flags |= FlagDroppedBefore;
  }
  have_source_seq_ = true;
  next_source_seq_ = seq + 1;
  if (config_.exposure_control != nullptr && source_.controlsExposure()) {
    const double exposure_us =
        slot.meta.has(FlagExposureUnknown) ? 0.0 : static_cast<double>(slot.meta.exposure_us);
    const bool sweep = config_.sweep_wanted && config_.sweep_wanted();
    source_.requestExposure(config_.exposure_control->next(
        exposure_us, sampledMean(slot.raw.view().asConst(), kExposureMeanStep), sweep));
  }
  slot.meta.t_enqueue_ns = monotonicNs();
  if (out == kInvalidSlot) {
    bump(dropped_exhausted_);  // every slot is held downstream: this frame is lost
  }
  return Step::Frame;
}

void Runner::deliver(std::size_t stage, SlotIndex idx) {
  if (sync_) {
    handleFrame(stage, idx);
    return;
  }
  SpscRing& ring = *stages_[stage].in;
  if (config_.overflow == OverflowPolicy::DropOldest) {
    const SpscRing::PushResult r = ring.push(idx);
    if (r.dropped) {
      pool_.release(r.dropped_value);
    }
    return;
  }
  Backoff backoff;
  while (!ring.tryPush(idx)) {
    backoff.idle();  // WaitForSpace: downstream always drains, so this ends
  }
}

void Runner::handleFrame(std::size_t stage, SlotIndex idx) {
  StageState& s = stages_[stage];
  FrameSlot& slot = pool_.slot(idx);
  const std::uint64_t seq = slot.meta.sequence;
  if (s.have_seq && seq > s.next_seq) {
    bump(s.gaps, seq - s.next_seq);
    slot.meta.flags |= FlagDroppedBefore;
  }
  s.have_seq = true;
  s.next_seq = seq + 1;

  const std::uint64_t a0 = alloc::threadCount();
  const std::int64_t t0 = monotonicNs();
  const StageResult result = s.stage->process(slot);
  const std::int64_t t1 = monotonicNs();
  const std::uint64_t allocs = alloc::threadCount() - a0;
  const std::uint64_t n = s.processed.load(std::memory_order_relaxed) + 1;
  s.processed.store(n, std::memory_order_relaxed);
  if (n > config_.warmup_frames) {
    bump(s.allocs_in_process, allocs);
  }
  s.latency.record(t1 - t0);
  slot.meta.t_stage_done_ns[stage] = t1;

  switch (result) {
    case StageResult::Forward:
      if (stage + 1 < num_stages_) {
        deliver(stage + 1, idx);
        return;
      }
      bump(completed_);
      end_to_end_.record(t1 - slot.meta.t_enqueue_ns);
      break;
    case StageResult::Consume:
      bump(s.consumed);
      break;
    case StageResult::Error:
      bump(s.errors);
      break;
  }
  pool_.release(idx);
}

// The source loop of both modes: in sync mode deliver() runs the whole chain inline.
void Runner::produceUntilEnd() {
  std::uint64_t frames = 0;
  for (;;) {
    bump(source_heartbeat_);
    if (stopRequested()) {
      break;
    }
    if (config_.max_frames != 0 &&
        frames_in_.load(std::memory_order_relaxed) >= config_.max_frames) {
      break;
    }
    const std::uint64_t a0 = alloc::threadCount();
    SlotIndex idx = kInvalidSlot;
    const Step step = produce(idx);
    if (step == Step::End) {
      break;
    }
    if (step == Step::Frame && idx != kInvalidSlot) {
      deliver(0, idx);
    }
    const std::uint64_t allocs = alloc::threadCount() - a0;
    if (step == Step::Frame && ++frames > config_.warmup_frames) {
      bump(source_allocs_, allocs);
    }
  }
  source_.stop();
}

void Runner::sourceLoop() {
  produceUntilEnd();
  stages_[0].upstream_done.store(true, std::memory_order_release);
}

void Runner::stageLoop(std::size_t stage) {
  StageState& s = stages_[stage];
  Backoff backoff;
  std::uint64_t frames = 0;
  for (;;) {
    bump(s.heartbeat);
    const std::uint64_t a0 = alloc::threadCount();
    SlotIndex idx = kInvalidSlot;
    if (!s.in->tryPop(idx)) {
      // Check `done` first, then the ring again: a push made before `done` is seen here.
      if (!s.upstream_done.load(std::memory_order_acquire)) {
        backoff.idle();
        continue;
      }
      if (!s.in->tryPop(idx)) {
        break;
      }
    }
    backoff.reset();
    handleFrame(stage, idx);
    const std::uint64_t allocs = alloc::threadCount() - a0;
    if (++frames > config_.warmup_frames) {
      bump(s.allocs_on_thread, allocs);
    }
  }
  if (stage + 1 < num_stages_) {
    stages_[stage + 1].upstream_done.store(true, std::memory_order_release);
  } else {
    finished_.store(true, std::memory_order_release);
  }
}

Result<void> Runner::start() {
  if (running_.load(std::memory_order_acquire)) {
    return usageError("runner: already running");
  }
  sync_ = false;
  // Only threads fill the rings; runSync() holds one frame at a time.
  if (const std::uint32_t need = minPoolSlots(config_.ring_capacity, num_stages_);
      pool_.size() < need) {
    spdlog::warn(
        "runner: frame pool has {} slots, {} needed for full rings; expect "
        "pool-exhausted drops when the stages lag",
        pool_.size(), need);
  }
  if (Result<void> r = source_.start(); !r) {
    return r;
  }
  running_.store(true, std::memory_order_release);
  finished_.store(false, std::memory_order_release);
  // Consumers first, so that the first frames find their readers running.
  for (std::size_t i = num_stages_; i-- > 0;) {
    StageState& s = stages_[i];
    const ThreadSpec spec = config_.threads.find(s.stage->threadName());
    Result<ThreadHandle> t = startThread(
        spec, [this, i] { stageLoop(i); }, &s.outcome);
    if (!t) {
      // Unwind: the started downstream stages see their input end, drain and exit.
      if (i + 1 < num_stages_) {
        stages_[i + 1].upstream_done.store(true, std::memory_order_release);
      }
      for (std::size_t j = i + 1; j < num_stages_; ++j) {
        stages_[j].thread.join();
      }
      source_.stop();
      running_.store(false, std::memory_order_release);
      return tl::unexpected(t.error());
    }
    s.thread = std::move(*t);
  }
  const ThreadSpec spec = config_.threads.find(config_.source_thread);
  Result<ThreadHandle> t = startThread(
      spec, [this] { sourceLoop(); }, &source_outcome_);
  if (!t) {
    stages_[0].upstream_done.store(true, std::memory_order_release);
    for (std::size_t j = 0; j < num_stages_; ++j) {
      stages_[j].thread.join();
    }
    source_.stop();
    running_.store(false, std::memory_order_release);
    return tl::unexpected(t.error());
  }
  source_thread_ = std::move(*t);
  return ok();
}

RunStats Runner::join() {
  source_thread_.join();
  for (std::size_t i = 0; i < num_stages_; ++i) {
    stages_[i].thread.join();
  }
  running_.store(false, std::memory_order_release);
  RunStats st = stats();
  if (source_error_) {
    spdlog::error("source '{}': {}", source_.name(), source_error_->message);
    st.source_error = source_error_;
  }
  return st;
}

Result<RunStats> Runner::run() {
  if (Result<void> r = start(); !r) {
    return tl::unexpected(r.error());
  }
  return join();
}

Result<RunStats> Runner::runSync() {
  if (running_.load(std::memory_order_acquire)) {
    return usageError("runner: already running");
  }
  sync_ = true;
  if (Result<void> r = source_.start(); !r) {
    return tl::unexpected(r.error());
  }
  produceUntilEnd();
  sync_ = false;
  RunStats st = stats();
  if (source_error_) {
    spdlog::error("source '{}': {}", source_.name(), source_error_->message);
    st.source_error = source_error_;
  }
  return st;
}

RunStats Runner::stats() const {
  RunStats st;
  st.frames_in = frames_in_.load(std::memory_order_relaxed);
  st.frames_completed = completed_.load(std::memory_order_relaxed);
  st.dropped_pool_exhausted = dropped_exhausted_.load(std::memory_order_relaxed);
  st.pool_exhausted_events = pool_.exhaustedCount();
  st.source_sequence_gaps = source_gaps_.load(std::memory_order_relaxed);
  st.source_allocs = source_allocs_.load(std::memory_order_relaxed);
  st.end_to_end_p50_ns = end_to_end_.p50Ns();
  st.end_to_end_p99_ns = end_to_end_.p99Ns();
  st.alloc_counting = alloc::available();
  st.stopped_by_request = stopped_by_request_.load(std::memory_order_relaxed);
  st.signal = st.stopped_by_request ? shutdown::signalNumber() : 0;
  if (source_outcome_.started) {
    st.threads.push_back(source_outcome_);
  }
  for (std::size_t i = 0; i < num_stages_; ++i) {
    const StageState& s = stages_[i];
    StageStats ss;
    ss.name = s.stage->name();
    ss.processed = s.processed.load(std::memory_order_relaxed);
    ss.consumed = s.consumed.load(std::memory_order_relaxed);
    ss.errors = s.errors.load(std::memory_order_relaxed);
    ss.sequence_gaps = s.gaps.load(std::memory_order_relaxed);
    ss.ring_dropped = s.in->droppedCount();
    ss.allocs_in_process = s.allocs_in_process.load(std::memory_order_relaxed);
    ss.allocs_on_thread = s.allocs_on_thread.load(std::memory_order_relaxed);
    ss.latency_p50_ns = s.latency.p50Ns();
    ss.latency_p99_ns = s.latency.p99Ns();
    ss.latency_max_ns = s.latency.maxNs();
    st.frames_consumed += ss.consumed + ss.errors;
    st.stages.push_back(std::move(ss));
    if (s.outcome.started) {
      st.threads.push_back(s.outcome);
    }
  }
  return st;
}

}  // namespace lumaslam::pipeline
