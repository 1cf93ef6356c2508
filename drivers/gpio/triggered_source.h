#pragma once
// A camera source with a GPIO line beside it (issue 7, docs/CAMERAS.md "Trigger wiring"):
//
//   trigger  a thread drives an output line with one pulse per frame period (rate_hz) and
//            records each pulse's rising time and width. The width is the exposure for cameras
//            in pulse-width trigger mode: an exposure plan (pulse_plan_ns, cycled pulse by
//            pulse: varied exposures for the response calibration) or else pulse_ns / what
//            setPulseWidthNs() last asked. With exposure_from_pulse, a frame the driver reports
//            without exposure takes its matched pulse's width as exposure_us (counted);
//   strobe   a thread waits for edges on an input line (the camera's strobe / exposure-active
//            output) and records their kernel time stamps.
//
// Either way the times go through a lock-free ring to the source thread, where next() matches
// them to the wrapped source's frames (EdgeMatcher: by time within a window, and by sequence)
// and writes the match into FrameMeta::t_trigger_ns (+ FlagTriggerPresent). Unmatched frames
// and edges, slips and ring overflow are counted (stats(), stats.json source.trigger).
//
// Line faults: after 3 failures in a row (a chip that went away: ENODEV) the GPIO thread closes
// the line and requests it again by its spec, with backoff from 100 ms doubling to 2 s; the
// cadence of trigger mode goes on meanwhile (pulses are skipped, counted as line errors).
//
// Real time: the GPIO thread allocates nothing after start (its own allocation count after the
// first pulses since the last (re)open is in the stats, and the HIL test asserts it is 0); next()
// adds no allocation to the wrapped source's. The GPIO thread is the thread table's "trigger" entry
// (config.thread): it keeps the pulse cadence only when it outranks the SLAM threads (default FIFO
// 47).
//
// Thread-safety: like every FrameSource (start() on the owner's thread, next()/stop() on the
// source thread); setPulseWidthNs() from any thread; stats() after stop().

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/error.h"
#include "gpio/edge_matcher.h"
#include "gpio/gpio_line.h"
#include "pipeline/frame_source.h"
#include "pipeline/spsc_ring.h"
#include "pipeline/thread_table.h"

namespace lumaslam::drivers::gpio {

enum class TriggerMode { Trigger, Strobe };

[[nodiscard]] const char* toString(TriggerMode m);

struct TriggerConfig {
  TriggerMode mode = TriggerMode::Strobe;
  LineSpec line;
  double rate_hz = 30.0;                    // trigger: pulses per second
  std::int64_t pulse_ns = 1'000'000;        // trigger: pulse width
  std::vector<std::int64_t> pulse_plan_ns;  // trigger: widths cycled per pulse (empty: pulse_ns)
  bool exposure_from_pulse = false;   // trigger: exposure-unknown frames take their pulse's width
  EdgeKind edge = EdgeKind::Rising;   // strobe: the edge that marks a frame
  MatchConfig match;                  // frame stamp - edge time, window, pending edges
  std::string consumer = "lumaslam";  // shown by gpioinfo
  pipeline::ThreadSpec thread{"trigger", -1, pipeline::SchedPolicy::Other, 0, 64 * pipeline::kKiB};
};

struct TriggerStats {
  TriggerMode mode = TriggerMode::Strobe;
  std::string line;               // GpioLine::description()
  std::uint64_t pulses = 0;       // trigger: pulses driven
  std::uint64_t late_pulses = 0;  // trigger: woke more than half a period late (period skipped)
  // trigger: the most a pulse stayed high beyond its width (the thread woke late to lower the
  // line: the camera exposed that much longer than the width the frame reports)
  std::int64_t max_pulse_overrun_ns = 0;
  std::uint64_t edges_read = 0;               // strobe: edges read from the line
  std::uint64_t line_errors = 0;              // set/wait/read failures (logged once per episode)
  std::uint64_t reopen_attempts = 0;          // the line closed and requested again after errors
  std::uint64_t reopens = 0;                  // ... successfully (the chip came back)
  std::uint64_t ring_drops = 0;               // times the source thread fell behind by a whole ring
  std::uint64_t exposure_from_pulse = 0;      // frames whose exposure_us is their pulse's width
  std::int64_t gpio_thread_allocations = -1;  // after its first 10 pulses/edges; -1 not counted
  MatchCounters match;
  pipeline::ThreadOutcome thread;  // what the GPIO thread's scheduling request achieved
};

class TriggeredSource final : public pipeline::FrameSource {
 public:
  // Opens the line (errors: a one-line message naming the line); `inner` must outlive this.
  static Result<std::unique_ptr<TriggeredSource>> open(pipeline::FrameSource& inner,
                                                       const TriggerConfig& config);
  TriggeredSource(const TriggeredSource&) = delete;
  TriggeredSource& operator=(const TriggeredSource&) = delete;
  TriggeredSource(TriggeredSource&&) = delete;
  TriggeredSource& operator=(TriggeredSource&&) = delete;
  ~TriggeredSource() override;

  [[nodiscard]] const char* name() const override { return inner_.name(); }
  [[nodiscard]] int width() const override { return inner_.width(); }
  [[nodiscard]] int height() const override { return inner_.height(); }

  Result<void> start() override;
  Result<pipeline::SourceStatus> next(pipeline::FrameSlot& slot) override;
  void stop() override;
  // lumaslam's exposure control: in trigger mode without a plan the pulse width is the
  // exposure (a camera in pulse-width trigger mode), so a request sets the width of the pulses
  // from the next one on; otherwise whatever the wrapped camera can do.
  [[nodiscard]] bool controlsExposure() const override;
  [[nodiscard]] int exposureLatencyFrames() const override;
  void requestExposure(double exposure_us) override;

  // Trigger mode without a plan: width of the pulses from the next one on (clamped to 90 % of
  // the period).
  void setPulseWidthNs(std::int64_t ns) { pulse_ns_.store(ns, std::memory_order_relaxed); }

  [[nodiscard]] TriggerStats stats() const;
  [[nodiscard]] const TriggerConfig& config() const { return config_; }

 private:
  TriggeredSource(pipeline::FrameSource& inner, const TriggerConfig& config, GpioLine line);
  // Trigger mode, no plan, and exposure_from_pulse: the config says the camera exposes for the
  // pulse's width.
  [[nodiscard]] bool pulseWidthIsExposure() const {
    return config_.mode == TriggerMode::Trigger && config_.pulse_plan_ns.empty() &&
           config_.exposure_from_pulse;
  }
  void triggerLoop();
  void strobeLoop();
  void drain();
  void lineError(const Error& e);
  bool maybeReopen();

  pipeline::FrameSource& inner_;
  TriggerConfig config_;
  GpioLine line_;
  std::string line_description_;
  EdgeMatcher matcher_;
  // Strobe: edge times. Trigger: pulse numbers k, each pulse's time and width in records_[k %
  // size] (a seqlock per record: a record the trigger thread has since reused is dropped).
  pipeline::SpscRingOf<std::int64_t, -1> ring_;
  struct PulseRecord {
    std::atomic<std::int64_t> seq{-1};
    std::atomic<std::int64_t> t_ns{0};
    std::atomic<std::int64_t> width_ns{0};
  };
  std::unique_ptr<PulseRecord[]> records_;  // NOLINT(cppcoreguidelines-avoid-c-arrays)
  std::uint64_t records_mask_ = 0;
  std::uint64_t records_lost_ = 0;         // source thread
  std::uint64_t exposure_from_pulse_ = 0;  // source thread
  pipeline::ThreadHandle thread_;
  pipeline::ThreadOutcome thread_outcome_;
  std::atomic<bool> stop_{false};
  std::atomic<std::int64_t> pulse_ns_;
  std::atomic<std::uint64_t> pulses_{0};
  std::atomic<std::uint64_t> late_pulses_{0};
  std::atomic<std::int64_t> max_pulse_overrun_ns_{0};  // written by the GPIO thread only
  std::atomic<std::uint64_t> edges_read_{0};
  std::atomic<std::uint64_t> line_errors_{0};
  std::atomic<std::int64_t> thread_allocations_{-1};
  std::atomic<std::uint64_t> reopen_attempts_{0};
  std::atomic<std::uint64_t> reopens_{0};
  bool in_error_episode_ = false;  // GPIO thread only, as the three below
  int consecutive_errors_ = 0;
  std::int64_t next_reopen_ns_ = 0;
  std::int64_t reopen_backoff_ns_ = 0;
  bool started_ = false;
};

}  // namespace lumaslam::drivers::gpio
