#include "gpio/triggered_source.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <ctime>
#include <utility>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "pipeline/alloc_counter.h"
#include "pipeline/clock.h"
#include "pipeline/frame.h"

namespace lumaslam::drivers::gpio {

namespace {

constexpr std::int64_t kSliceNs = 100'000'000;  // longest sleep: stop() stays prompt
constexpr std::uint64_t kWarmupEvents = 10;     // allocation count starts after these
constexpr int kErrorsBeforeReopen = 3;
constexpr std::int64_t kReopenBackoffNs = 100'000'000;
constexpr std::int64_t kReopenBackoffMaxNs = 2'000'000'000;

// Sleeps until CLOCK_MONOTONIC reaches t_ns, in slices so that `stop` is seen within 100 ms.
// Returns false when stopped.
bool sleepUntil(std::int64_t t_ns, const std::atomic<bool>& stop) {
  for (;;) {
    if (stop.load(std::memory_order_relaxed)) {
      return false;
    }
    const std::int64_t now = pipeline::monotonicNs();
    if (now >= t_ns) {
      return true;
    }
    const std::int64_t until = std::min(t_ns, now + kSliceNs);
    timespec ts{};
    ts.tv_sec = static_cast<time_t>(until / 1'000'000'000);
    ts.tv_nsec = static_cast<long>(until % 1'000'000'000);  // NOLINT(google-runtime-int)
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
  }
}

}  // namespace

const char* toString(TriggerMode m) {
  return m == TriggerMode::Trigger ? "trigger" : "strobe";
}

Result<std::unique_ptr<TriggeredSource>> TriggeredSource::open(pipeline::FrameSource& inner,
                                                               const TriggerConfig& config) {
  if (config.mode == TriggerMode::Trigger) {
    std::vector<std::int64_t> widths = config.pulse_plan_ns;
    widths.push_back(config.pulse_ns);
    for (const std::int64_t w : widths) {
      if (!(config.rate_hz > 0.0) || w <= 0 || static_cast<double>(w) >= 1e9 / config.rate_hz) {
        return usageError(fmt::format(
            "trigger: a pulse ({} us) must be positive and shorter than the period ({:.0f} us)",
            w / 1000, config.rate_hz > 0.0 ? 1e6 / config.rate_hz : 0.0));
      }
    }
  }
  auto line = config.mode == TriggerMode::Trigger
                  ? GpioLine::openOutput(config.line, config.consumer.c_str(), 0)
                  : GpioLine::openEvents(config.line, config.consumer.c_str(), config.edge);
  if (!line) {
    return tl::unexpected(line.error());
  }
  return std::unique_ptr<TriggeredSource>(new TriggeredSource(inner, config, std::move(*line)));
}

TriggeredSource::TriggeredSource(pipeline::FrameSource& inner, const TriggerConfig& config,
                                 GpioLine line)
    : inner_(inner),
      config_(config),
      line_(std::move(line)),
      line_description_(line_.description()),
      matcher_(config.match),
      ring_(std::max<std::uint32_t>(config.match.capacity, 2)),
      pulse_ns_(config.pulse_ns) {
  // Records outlive their ring entry by 4 ring lengths of pulses (a lagging reader loses
  // only records the ring itself would have dropped, and the seqlock tells which).
  std::uint64_t n = 1;
  while (n < 4ULL * ring_.capacity()) {
    n <<= 1U;
  }
  records_ = std::make_unique<PulseRecord[]>(n);  // NOLINT(cppcoreguidelines-avoid-c-arrays)
  records_mask_ = n - 1;
}

TriggeredSource::~TriggeredSource() {
  stop();
}

Result<void> TriggeredSource::start() {
  if (!line_.isOpen()) {
    return deviceError(fmt::format("{}: the GPIO line was released by stop()", line_description_));
  }
  if (auto r = inner_.start(); !r) {
    return r;
  }
  if (!started_) {
    stop_.store(false);
    auto t = pipeline::startThread(
        config_.thread,
        [this] { config_.mode == TriggerMode::Trigger ? triggerLoop() : strobeLoop(); },
        &thread_outcome_);
    if (!t) {
      inner_.stop();
      return tl::unexpected(t.error());
    }
    thread_ = std::move(*t);
    started_ = true;
  }
  spdlog::info("{}: {} on {}", inner_.name(), toString(config_.mode), line_description_);
  return ok();
}

void TriggeredSource::stop() {
  if (started_) {
    stop_.store(true);
    if (thread_.joinable()) {
      thread_.join();
    }
    started_ = false;
    inner_.stop();
    drain();
    matcher_.finish();
    line_.close();
  }
}

void TriggeredSource::drain() {
  std::int64_t v = 0;
  while (ring_.tryPop(v)) {
    if (config_.mode == TriggerMode::Strobe) {
      matcher_.addEdge(v);
      continue;
    }
    const PulseRecord& rec = records_[static_cast<std::uint64_t>(v) & records_mask_];
    if (rec.seq.load(std::memory_order_acquire) != v) {
      ++records_lost_;
      continue;
    }
    const std::int64_t t = rec.t_ns.load(std::memory_order_relaxed);
    const std::int64_t w = rec.width_ns.load(std::memory_order_relaxed);
    std::atomic_thread_fence(std::memory_order_acquire);
    if (rec.seq.load(std::memory_order_relaxed) != v) {
      ++records_lost_;
      continue;
    }
    matcher_.addEdge(t, w);
  }
}

Result<pipeline::SourceStatus> TriggeredSource::next(pipeline::FrameSlot& slot) {
  auto r = inner_.next(slot);
  if (!r || *r != pipeline::SourceStatus::Frame) {
    return r;
  }
  drain();
  pipeline::FrameMeta& m = slot.meta;
  std::int64_t width = 0;
  const std::int64_t t = matcher_.matchFrame(m.sequence, m.t_sensor_ns, &width);
  if (t >= 0) {
    m.t_trigger_ns = t;
    m.flags |= pipeline::FlagTriggerPresent;
    if (config_.exposure_from_pulse && width > 0 && m.has(pipeline::FlagExposureUnknown)) {
      m.exposure_us = static_cast<float>(static_cast<double>(width) * 1e-3);
      m.flags &= ~static_cast<std::uint32_t>(pipeline::FlagExposureUnknown);
      ++exposure_from_pulse_;
    }
  } else {
    m.t_trigger_ns = -1;
    m.flags &= ~static_cast<std::uint32_t>(pipeline::FlagTriggerPresent);
  }
  return r;
}

void TriggeredSource::lineError(const Error& e) {
  line_errors_.fetch_add(1, std::memory_order_relaxed);
  if (!in_error_episode_) {
    spdlog::warn("{} (counted; logged once until the line works again)", e.message);
    in_error_episode_ = true;
    consecutive_errors_ = 0;
    reopen_backoff_ns_ = kReopenBackoffNs;
    next_reopen_ns_ = 0;
  }
  ++consecutive_errors_;
}

// GPIO thread, after line errors: close and request the line again (a fault path: it allocates).
// Returns true when the line is back.
bool TriggeredSource::maybeReopen() {
  const std::int64_t now = pipeline::monotonicNs();
  if (consecutive_errors_ < kErrorsBeforeReopen || now < next_reopen_ns_) {
    return false;
  }
  line_.close();
  reopen_attempts_.fetch_add(1, std::memory_order_relaxed);
  auto l = config_.mode == TriggerMode::Trigger
               ? GpioLine::openOutput(config_.line, config_.consumer.c_str(), 0)
               : GpioLine::openEvents(config_.line, config_.consumer.c_str(), config_.edge);
  if (!l) {
    spdlog::debug("{}: reopening the GPIO line failed: {}", inner_.name(), l.error().message);
    next_reopen_ns_ = now + reopen_backoff_ns_;
    reopen_backoff_ns_ = std::min(reopen_backoff_ns_ * 2, kReopenBackoffMaxNs);
    return false;
  }
  line_ = std::move(*l);
  reopens_.fetch_add(1, std::memory_order_relaxed);
  in_error_episode_ = false;
  consecutive_errors_ = 0;
  spdlog::info("{}: the GPIO line is back: {}", inner_.name(), line_.description());
  return true;
}

void TriggeredSource::triggerLoop() {
  const auto period = static_cast<std::int64_t>(std::llround(1e9 / config_.rate_hz));
  std::int64_t t_next = pipeline::monotonicNs() + period;
  std::uint64_t n = 0;
  std::uint64_t k = 0;  // pulse number: its record, its place in the plan
  std::uint64_t alloc_base = 0;
  while (sleepUntil(t_next, stop_)) {
    const std::int64_t woke = pipeline::monotonicNs();
    if (woke - t_next > period / 2) {
      // Too late to keep the cadence: skip to the next period rather than bunch pulses.
      late_pulses_.fetch_add(1, std::memory_order_relaxed);
      t_next += ((woke - t_next) / period + 1) * period;
      continue;
    }
    const std::int64_t planned = config_.pulse_plan_ns.empty()
                                     ? pulse_ns_.load(std::memory_order_relaxed)
                                     : config_.pulse_plan_ns[k % config_.pulse_plan_ns.size()];
    const std::int64_t width = std::clamp<std::int64_t>(planned, 1, period * 9 / 10);
    // The pulse's time is when we raise the line (the pin changes within the ioctl).
    const std::int64_t t_edge = pipeline::monotonicNs();
    PulseRecord& rec = records_[k & records_mask_];
    rec.seq.store(-1, std::memory_order_relaxed);
    std::atomic_thread_fence(std::memory_order_release);
    rec.t_ns.store(t_edge, std::memory_order_relaxed);
    rec.width_ns.store(width, std::memory_order_relaxed);
    rec.seq.store(static_cast<std::int64_t>(k), std::memory_order_release);
    if (auto r = line_.set(1); !r) {
      lineError(r.error());
      if (maybeReopen()) {
        n = 0;  // the allocation count restarts after the reopen's warm-up
      }
      t_next += period;
      continue;
    }
    ring_.push(static_cast<std::int64_t>(k));
    ++k;
    // A pulse is finished even when stop() comes during it (a cut exposure is a bad frame).
    const std::atomic<bool> never{false};
    sleepUntil(t_edge + width, never);
    if (auto r = line_.set(0); !r) {
      lineError(r.error());
    } else {
      in_error_episode_ = false;
      consecutive_errors_ = 0;
      const std::int64_t overrun = pipeline::monotonicNs() - (t_edge + width);
      if (overrun > max_pulse_overrun_ns_.load(std::memory_order_relaxed)) {
        max_pulse_overrun_ns_.store(overrun, std::memory_order_relaxed);
      }
    }
    pulses_.fetch_add(1, std::memory_order_relaxed);
    if (++n == kWarmupEvents) {
      alloc_base = alloc::threadCount();
    } else if (n > kWarmupEvents && alloc::available()) {
      thread_allocations_.store(static_cast<std::int64_t>(alloc::threadCount() - alloc_base),
                                std::memory_order_relaxed);
    }
    t_next += period;
  }
  (void)line_.set(0);
}

void TriggeredSource::strobeLoop() {
  std::array<EdgeEvent, 16> events{};
  std::uint64_t n = 0;
  std::uint64_t alloc_base = 0;
  while (!stop_.load(std::memory_order_relaxed)) {
    auto r = line_.waitEvents(kSliceNs, events);
    if (!r) {
      lineError(r.error());
      if (maybeReopen()) {
        n = 0;
      } else {
        sleepUntil(pipeline::monotonicNs() + kSliceNs, stop_);
      }
      continue;
    }
    in_error_episode_ = false;
    consecutive_errors_ = 0;
    for (int i = 0; i < *r; ++i) {
      ring_.push(events[static_cast<std::size_t>(i)].t_ns);
      edges_read_.fetch_add(1, std::memory_order_relaxed);
      if (++n == kWarmupEvents) {
        alloc_base = alloc::threadCount();
      }
    }
    if (n > kWarmupEvents && alloc::available()) {
      thread_allocations_.store(static_cast<std::int64_t>(alloc::threadCount() - alloc_base),
                                std::memory_order_relaxed);
    }
  }
}

TriggerStats TriggeredSource::stats() const {
  TriggerStats s;
  s.mode = config_.mode;
  s.line = line_description_;
  s.pulses = pulses_.load();
  s.late_pulses = late_pulses_.load();
  s.max_pulse_overrun_ns = max_pulse_overrun_ns_.load();
  s.edges_read = edges_read_.load();
  s.line_errors = line_errors_.load();
  s.reopen_attempts = reopen_attempts_.load();
  s.reopens = reopens_.load();
  s.ring_drops = ring_.droppedCount() + records_lost_;
  s.exposure_from_pulse = exposure_from_pulse_;
  s.gpio_thread_allocations = thread_allocations_.load();
  s.match = matcher_.counters();
  s.thread = thread_outcome_;
  return s;
}

bool TriggeredSource::controlsExposure() const {
  return pulseWidthIsExposure() || inner_.controlsExposure();
}

int TriggeredSource::exposureLatencyFrames() const {
  // The pulse being generated when the request comes has its width already.
  return pulseWidthIsExposure() ? 2 : inner_.exposureLatencyFrames();
}

void TriggeredSource::requestExposure(double exposure_us) {
  if (pulseWidthIsExposure()) {
    setPulseWidthNs(static_cast<std::int64_t>(std::llround(exposure_us * 1000.0)));
  } else {
    inner_.requestExposure(exposure_us);
  }
}

}  // namespace lumaslam::drivers::gpio
