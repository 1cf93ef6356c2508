// Hardware-in-the-loop tests of drivers/gpio against the kernel's gpio-sim (built out of tree by
// scripts/hil.sh). tests/hil/guest.sh creates one simulated chip through configfs, labelled
// LUMASLAM_HIL_GPIO_LABEL, with named lines 0 "cam-trigger-out" and 1 "cam-strobe-in", and
// passes the chip's sysfs directory as LUMASLAM_HIL_GPIO_SYSFS: sim_gpioN/value shows what an
// output line drives, writing pull-up/pull-down to sim_gpioN/pull makes an input edge. Anywhere
// else the tests skip.
//
// Under TCG, edges closer than about 10 ms coalesce: the injected edges are spaced 15 ms and
// more apart.
#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "gpio/gpio_line.h"
#include "gpio/triggered_source.h"
#include "pipeline/alloc_counter.h"
#include "pipeline/clock.h"
#include "pipeline/frame.h"
#include "pipeline/frame_source.h"

namespace lumaslam::drivers::gpio {
namespace {

using pipeline::FrameSlot;
using pipeline::monotonicNs;
using pipeline::SourceStatus;

constexpr std::int64_t kMs = 1'000'000;
constexpr const char* kTriggerLine = "cam-trigger-out";
constexpr const char* kStrobeLine = "cam-strobe-in";

const char* env(const char* name) {
  return std::getenv(name);  // NOLINT(concurrency-mt-unsafe): read before any thread starts
}

#define REQUIRE_GPIO_SIM()                                                                      \
  if (env("LUMASLAM_HIL_GPIO_SYSFS") == nullptr || env("LUMASLAM_HIL_GPIO_LABEL") == nullptr) { \
    GTEST_SKIP() << "LUMASLAM_HIL_GPIO_SYSFS/LABEL are not set: these tests run in the VM of "  \
                    "scripts/hil.sh with gpio-sim";                                             \
  }

std::string simFile(int offset, const char* attr) {
  return std::string(env("LUMASLAM_HIL_GPIO_SYSFS")) + "/sim_gpio" + std::to_string(offset) + "/" +
         attr;
}

int simValue(int offset) {
  std::ifstream f(simFile(offset, "value"));
  int v = -1;
  f >> v;
  return v;
}

// Drives the simulated input line (what the camera's strobe output would do).
bool simPull(int offset, bool up) {
  std::ofstream f(simFile(offset, "pull"));
  f << (up ? "pull-up" : "pull-down");
  f.flush();
  return static_cast<bool>(f);
}

void sleepUntilNs(std::int64_t t) {
  const std::int64_t now = monotonicNs();
  if (t > now) {
    std::this_thread::sleep_for(std::chrono::nanoseconds(t - now));
  }
}

LineSpec byName(const char* name) {
  LineSpec s;
  s.line = name;
  return s;
}

TEST(GpioHil, LinesAreFoundByNameByLabelAndByOffsetWithClearErrors) {
  REQUIRE_GPIO_SIM();
  const std::string label = env("LUMASLAM_HIL_GPIO_LABEL");
  {
    auto a = GpioLine::openOutput(byName(kTriggerLine), "hil", 0);
    ASSERT_TRUE(a) << a.error().message;
    EXPECT_NE(a->description().find(kTriggerLine), std::string::npos) << a->description();
    EXPECT_NE(a->description().find(label), std::string::npos) << a->description();
    // The line is ours now: a second request names who holds it.
    auto busy = GpioLine::openOutput(byName(kTriggerLine), "hil", 0);
    ASSERT_FALSE(busy);
    EXPECT_EQ(busy.error().kind, ErrorKind::Device);
    EXPECT_NE(busy.error().message.find("in use by 'hil'"), std::string::npos)
        << busy.error().message;
  }
  LineSpec by_label{label, kStrobeLine, false};
  auto b = GpioLine::openEvents(by_label, "hil", EdgeKind::Rising);
  ASSERT_TRUE(b) << b.error().message;
  EXPECT_NE(b->description().find("line 1"), std::string::npos) << b->description();
  b->close();
  LineSpec by_offset{label, "1", false};
  auto c = GpioLine::openEvents(by_offset, "hil", EdgeKind::Falling);
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_NE(c->description().find(kStrobeLine), std::string::npos) << c->description();

  auto no_line = GpioLine::openOutput(byName("no-such-line"), "hil", 0);
  ASSERT_FALSE(no_line);
  EXPECT_NE(no_line.error().message.find("no GPIO chip has a line"), std::string::npos)
      << no_line.error().message;
  auto no_chip = GpioLine::openOutput({"no-such-chip", "0", false}, "hil", 0);
  ASSERT_FALSE(no_chip);
  EXPECT_NE(no_chip.error().message.find("no-such-chip"), std::string::npos);
  auto too_far = GpioLine::openOutput({label, "99", false}, "hil", 0);
  ASSERT_FALSE(too_far);
  EXPECT_NE(too_far.error().message.find("has 8 lines"), std::string::npos)
      << too_far.error().message;
  auto offset_without_chip = GpioLine::openOutput(byName("3"), "hil", 0);
  ASSERT_FALSE(offset_without_chip);
  EXPECT_EQ(offset_without_chip.error().kind, ErrorKind::Usage);
}

TEST(GpioHil, AnOutputDrivesTheSimulatedPinAndActiveLowInvertsIt) {
  REQUIRE_GPIO_SIM();
  {
    auto out = GpioLine::openOutput(byName(kTriggerLine), "hil", 0);
    ASSERT_TRUE(out) << out.error().message;
    EXPECT_EQ(simValue(0), 0);
    ASSERT_TRUE(out->set(1));
    EXPECT_EQ(simValue(0), 1);
    ASSERT_TRUE(out->set(0));
    EXPECT_EQ(simValue(0), 0);
  }
  LineSpec inverted = byName(kTriggerLine);
  inverted.active_low = true;
  auto out = GpioLine::openOutput(inverted, "hil", 0);
  ASSERT_TRUE(out) << out.error().message;
  EXPECT_EQ(simValue(0), 1);  // logical 0 = high on an active-low line
  ASSERT_TRUE(out->set(1));
  EXPECT_EQ(simValue(0), 0);
}

TEST(GpioHil, StrobeEdgesCarryKernelMonotonicTimestamps) {
  REQUIRE_GPIO_SIM();
  ASSERT_TRUE(simPull(1, false));
  auto in = GpioLine::openEvents(byName(kStrobeLine), "hil", EdgeKind::Rising);
  ASSERT_TRUE(in) << in.error().message;
  constexpr int kEdges = 10;
  std::vector<std::int64_t> written;
  std::vector<std::int64_t> returned;
  for (int i = 0; i < kEdges; ++i) {
    written.push_back(monotonicNs());
    ASSERT_TRUE(simPull(1, true));
    returned.push_back(monotonicNs());
    std::this_thread::sleep_for(std::chrono::milliseconds(15));
    ASSERT_TRUE(simPull(1, false));
    std::this_thread::sleep_for(std::chrono::milliseconds(15));
  }
  std::vector<EdgeEvent> got;
  std::array<EdgeEvent, 16> buf{};
  while (got.size() < kEdges) {
    auto n = in->waitEvents(500 * kMs, buf);
    ASSERT_TRUE(n) << n.error().message;
    if (*n == 0) {
      break;
    }
    got.insert(got.end(), buf.begin(), buf.begin() + *n);
  }
  ASSERT_EQ(got.size(), static_cast<std::size_t>(kEdges)) << "rising edges only, none lost";
  for (int i = 0; i < kEdges; ++i) {
    EXPECT_TRUE(got[i].rising);
    // Stamped by the kernel while our write was in progress, on our clock (bracketed by clock
    // readings before and after it: exact whatever the load, unlike a fixed latency bound).
    EXPECT_GE(got[i].t_ns, written[i]) << "edge " << i;
    EXPECT_LE(got[i].t_ns, returned[i]) << "edge " << i;
  }
}

// A camera in external-trigger mode, emulated: it watches the trigger pin (sim_gpio0/value)
// and delivers a frame stamped when it saw the rising edge, as a sensor stamps start of
// exposure. The trigger path under test: TriggeredSource's thread -> libgpiod -> the kernel ->
// the pin -> "exposure".
class PinWatchingCamera final : public pipeline::FrameSource {
 public:
  [[nodiscard]] const char* name() const override { return "pin-camera"; }
  [[nodiscard]] int width() const override { return 16; }
  [[nodiscard]] int height() const override { return 16; }
  Result<void> start() override {
    watcher_ = std::thread([this] {
      int last = 0;
      std::int64_t rose = 0;
      std::int64_t prev = 0;
      while (!stop_.load()) {
        const int v = simValue(0);
        const std::int64_t now = monotonicNs();  // after the read: never before the edge
        // An edge seen now happened since the previous poll: that is how late its stamp can be.
        const std::int64_t uncertainty = prev > 0 ? now - prev : 0;
        if (v != last && uncertainty > max_gap_.load()) {
          max_gap_.store(uncertainty);
        }
        prev = now;
        if (v == 1 && last == 0) {
          rose = now;
          stamps_[(seen_.load() % kRing)] = rose;
          seen_.fetch_add(1);
        } else if (v == 0 && last == 1 && seen_.load() > 0) {
          widths_[(seen_.load() - 1) % kRing].store(now - rose);
        }
        last = v;
        std::this_thread::sleep_for(std::chrono::microseconds(500));
      }
    });
    return ok();
  }
  Result<SourceStatus> next(FrameSlot& slot) override {
    const std::int64_t deadline = monotonicNs() + 200 * kMs;
    while (delivered_ == seen_.load()) {
      if (monotonicNs() > deadline) {
        return SourceStatus::NoFrame;
      }
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
    slot.meta.sequence = delivered_;
    slot.meta.t_sensor_ns = stamps_[delivered_ % kRing];
    slot.meta.flags = pipeline::FlagExposureUnknown;  // it exposes for the pulse, unreported
    slot.meta.exposure_us = 0.0F;
    ++delivered_;
    return SourceStatus::Frame;
  }
  void stop() override {
    stop_.store(true);
    if (watcher_.joinable()) {
      watcher_.join();
    }
  }
  ~PinWatchingCamera() override { stop(); }
  PinWatchingCamera() = default;
  PinWatchingCamera(const PinWatchingCamera&) = delete;
  PinWatchingCamera& operator=(const PinWatchingCamera&) = delete;
  PinWatchingCamera(PinWatchingCamera&&) = delete;
  PinWatchingCamera& operator=(PinWatchingCamera&&) = delete;

  [[nodiscard]] std::uint64_t risingEdgesSeen() const { return seen_.load(); }
  // The longest time between the poll that saw an edge (rising or falling) and the poll
  // before it: how late this camera's stamps and widths can be (a VM starved by its host).
  [[nodiscard]] std::int64_t maxEdgeUncertaintyNs() const { return max_gap_.load(); }
  // How long the pin stayed high for frame i, as this camera saw it (polling at 0.5 ms).
  [[nodiscard]] std::int64_t highNs(std::uint64_t i) const { return widths_[i % kRing].load(); }

 private:
  static constexpr std::uint64_t kRing = 1024;
  std::thread watcher_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> seen_{0};
  std::atomic<std::int64_t> max_gap_{0};
  std::array<std::int64_t, kRing> stamps_{};
  std::array<std::atomic<std::int64_t>, kRing> widths_{};
  std::uint64_t delivered_ = 0;
};

// The emulated camera (a polling thread of this test, SCHED_OTHER) and the VM itself share a
// 2-core CI host with TCG emulation: when the host starves the VM, the camera's stamps come
// late and the timing below is the host's, not ours. Such an attempt shows as an edge the
// camera saw more than kStarvedNs after its previous poll, or as a pulse the GPIO thread
// (SCHED_FIFO in the VM) lowered more than kStarvedNs after its width (one .ci/run: 40 ms,
// the next frames matched a pulse off), and is repeated (at most
// kAttempts); the assertions are made on the first attempt without one. If none comes the
// test is reported as skipped, saying so: nothing was measured (one fresh-clone .ci/run had
// all of its then 3 attempts starved, camera poll gaps 34 / 12 / 20 ms, every frame matched).
// Both tests match frames to pulses within +-10 ms; an edge seen 8 ms late is at that edge
// (seen on an idle host: up to 7.3 ms, rarely).
constexpr std::int64_t kStarvedNs = 8 * kMs;
constexpr int kAttempts = 5;

// The attempt was starved (above): the camera saw an edge, or the GPIO thread lowered a line,
// more than kStarvedNs late.
bool vmStarved(const PinWatchingCamera& camera, const TriggerStats& s) {
  return camera.maxEdgeUncertaintyNs() > kStarvedNs || s.max_pulse_overrun_ns > kStarvedNs;
}

// Trigger mode at 20 Hz on the trigger line, the pin-watching camera stamping the exposure start
// (offset 0), +-10 ms matching, the GPIO thread SCHED_FIFO as the service runs it (root in the
// VM). Each test adds its pulse width or plan.
TriggerConfig pinCameraTrigger() {
  TriggerConfig cfg;
  cfg.mode = TriggerMode::Trigger;
  cfg.line = byName(kTriggerLine);
  cfg.rate_hz = 20.0;
  cfg.match.offset_ns = 0;
  cfg.match.window_ns = 10 * kMs;
  cfg.thread.policy = pipeline::SchedPolicy::Fifo;
  cfg.thread.priority = 47;
  return cfg;
}

// Opens `camera` behind a TriggeredSource with `cfg`, reads its frames for `duration`, stops it
// and returns the frames and the source's stats (call through ASSERT_NO_FATAL_FAILURE).
void runTrigger(pipeline::FrameSource& camera, const TriggerConfig& cfg, std::int64_t duration,
                std::vector<pipeline::FrameMeta>& frames, TriggerStats& stats) {
  auto src = TriggeredSource::open(camera, cfg);
  ASSERT_TRUE(src) << src.error().message;
  ASSERT_TRUE((*src)->start());
  FrameSlot slot;
  const std::int64_t end = monotonicNs() + duration;
  while (monotonicNs() < end) {
    auto st = (*src)->next(slot);
    ASSERT_TRUE(st) << st.error().message;
    if (*st == SourceStatus::Frame) {
      frames.push_back(slot.meta);
    }
  }
  (*src)->stop();
  stats = (*src)->stats();
}

TEST(GpioHil, TriggerModePulsesOncePerPeriodAndEveryFrameFindsItsPulse) {
  REQUIRE_GPIO_SIM();
  for (int attempt = 1; attempt <= kAttempts; ++attempt) {
    PinWatchingCamera camera;
    TriggerConfig cfg = pinCameraTrigger();
    cfg.pulse_ns = 15 * kMs;  // the camera's exposure in pulse-width mode
    std::vector<pipeline::FrameMeta> frames;
    TriggerStats s;
    ASSERT_NO_FATAL_FAILURE(runTrigger(camera, cfg, 3000 * kMs, frames, s));
    std::printf(
        "trigger (attempt %d): %llu pulses, %llu seen on the pin, %zu frames, %llu matched, "
        "residual max %.2f ms mean %.2f ms, %llu late, pulse overrun %.2f ms; camera edge "
        "uncertainty max %.2f ms\n",
        attempt, static_cast<unsigned long long>(s.pulses),
        static_cast<unsigned long long>(camera.risingEdgesSeen()), frames.size(),
        static_cast<unsigned long long>(s.match.matched),
        static_cast<double>(s.match.max_abs_residual_ns) / 1e6, s.match.mean_residual_ns / 1e6,
        static_cast<unsigned long long>(s.late_pulses),
        static_cast<double>(s.max_pulse_overrun_ns) / 1e6,
        static_cast<double>(camera.maxEdgeUncertaintyNs()) / 1e6);
    if (vmStarved(camera, s)) {
      if (attempt == kAttempts) {
        GTEST_SKIP() << "the VM was starved on all " << kAttempts << " attempts: not measured";
      }
      continue;
    }
    // 3 s at 20 Hz: 60 periods; a late wake-up under emulation skips one or more, never bunches
    // (seen in .ci/run with a test job beside the VM: 57 pulses + 1 late).
    EXPECT_GE(s.pulses + s.late_pulses, 54U);
    EXPECT_LE(s.pulses, 61U);
    EXPECT_EQ(s.line_errors, 0U);
    // Every pulse reached the pin, and each frame it exposed found that pulse.
    EXPECT_EQ(camera.risingEdgesSeen(), s.pulses);
    EXPECT_GE(frames.size() + 1, s.pulses);
    EXPECT_EQ(s.match.matched, frames.size());
    EXPECT_EQ(s.match.unmatched_frames, 0U);
    EXPECT_EQ(s.match.sequence_slips, 0U);
    EXPECT_LE(s.match.unmatched_edges, 1U);  // the last pulse, if its frame came after stop
    EXPECT_EQ(s.ring_drops, 0U);
    ASSERT_FALSE(frames.empty());
    // The pulses keep an absolute cadence: each lies near t0 + k x 50 ms (a late wake-up delays
    // one pulse, never the ones after it). The phase of each pulse (signed, in a 50 ms period) is
    // taken against the pulses' median phase, not against the first pulse: a late first pulse
    // (3.7 ms under emulation in one .ci/run) would otherwise offset all the others by as much.
    const auto wrap = [](double ms) { return ms - 50.0 * std::round(ms / 50.0); };
    std::vector<double> signed_ms;
    for (std::size_t i = 0; i < frames.size(); ++i) {
      EXPECT_TRUE(frames[i].has(pipeline::FlagTriggerPresent)) << "frame " << i;
      EXPECT_LE(frames[i].t_trigger_ns, frames[i].t_sensor_ns) << "frame " << i;
      const double since = static_cast<double>(frames[i].t_trigger_ns - frames[0].t_trigger_ns);
      signed_ms.push_back(wrap(since / kMs));
    }
    std::vector<double> sorted = signed_ms;
    std::sort(sorted.begin(), sorted.end());
    const double median_ms = sorted[sorted.size() / 2];
    std::vector<double> phase_ms;
    phase_ms.reserve(signed_ms.size());
    for (const double d : signed_ms) {
      phase_ms.push_back(std::abs(wrap(d - median_ms)));
    }
    std::sort(phase_ms.begin(), phase_ms.end());
    std::printf("trigger cadence: phase error p50 %.2f ms, max %.2f ms\n",
                phase_ms[phase_ms.size() / 2], phase_ms.back());
    EXPECT_LT(phase_ms[phase_ms.size() / 2], 2.0);
    EXPECT_LT(phase_ms.back(), 15.0);
    if (alloc::available()) {
      EXPECT_EQ(s.gpio_thread_allocations, 0) << "the trigger thread allocated after warm-up";
    }
    break;
  }
}

// An exposure plan: the pulse widths cycle 10 / 20 / 30 ms, the pin stays high that long, and
// every frame (the camera reports no exposure) takes its own pulse's width as its exposure.
TEST(GpioHil, AnExposurePlanCyclesThePulseWidthAndEachFrameGetsItsOwnPulsesWidth) {
  REQUIRE_GPIO_SIM();
  for (int attempt = 1; attempt <= kAttempts; ++attempt) {
    PinWatchingCamera camera;
    TriggerConfig cfg = pinCameraTrigger();
    cfg.pulse_plan_ns = {10 * kMs, 20 * kMs, 30 * kMs};
    cfg.exposure_from_pulse = true;
    std::vector<pipeline::FrameMeta> frames;
    TriggerStats s;
    ASSERT_NO_FATAL_FAILURE(runTrigger(camera, cfg, 2000 * kMs, frames, s));
    if (vmStarved(camera, s)) {
      std::printf(
          "exposure plan (attempt %d): camera edge uncertainty %.2f ms, pulse overrun %.2f ms: "
          "the VM was starved; again\n",
          attempt, static_cast<double>(camera.maxEdgeUncertaintyNs()) / 1e6,
          static_cast<double>(s.max_pulse_overrun_ns) / 1e6);
      if (attempt == kAttempts) {
        GTEST_SKIP() << "the VM was starved on all " << kAttempts << " attempts: not measured";
      }
      continue;
    }
    ASSERT_GE(frames.size(), 30U);
    std::vector<double> err_ms;
    for (std::size_t i = 0; i < frames.size(); ++i) {
      const double planned_us = 10000.0 * static_cast<double>(i % 3 + 1);
      EXPECT_FALSE(frames[i].has(pipeline::FlagExposureUnknown)) << "frame " << i;
      EXPECT_DOUBLE_EQ(frames[i].exposure_us, planned_us) << "frame " << i;
      const std::int64_t high = camera.highNs(i);
      if (high > 0) {
        err_ms.push_back(std::abs(static_cast<double>(high) / 1e3 - planned_us) / 1e3);
      }
    }
    ASSERT_GE(err_ms.size(), frames.size() - 1);  // the last pulse may end after stop's read
    std::sort(err_ms.begin(), err_ms.end());
    std::printf(
        "exposure plan: %zu frames, exposure from the pulse for %llu; pin high vs plan: "
        "p50 %.2f ms, max %.2f ms off\n",
        frames.size(), static_cast<unsigned long long>(s.exposure_from_pulse),
        err_ms[err_ms.size() / 2], err_ms.back());
    EXPECT_EQ(s.exposure_from_pulse, frames.size());
    EXPECT_EQ(s.match.unmatched_frames, 0U);
    EXPECT_EQ(s.match.sequence_slips, 0U);
    // The pin really follows the plan (the camera polls it every 0.5 ms under emulation).
    EXPECT_LT(err_ms[err_ms.size() / 2], 3.0);
    EXPECT_LT(err_ms.back(), 12.0);
    break;
  }
}

// Frames at a fixed cadence on our clock, the stand-in for a free-running camera whose strobe
// output is wired to the input line; the edges are injected through gpio-sim in the test.
// Frames stamped every `period` from t0, each delivered `delivery_lag` after its stamp (as a
// driver hands out a frame after its readout).
class ClockCamera final : public pipeline::FrameSource {
 public:
  ClockCamera(std::int64_t t0, std::int64_t period, std::uint64_t frames, std::int64_t delivery_lag)
      : t0_(t0), period_(period), frames_(frames), lag_(delivery_lag) {}
  [[nodiscard]] const char* name() const override { return "clock-camera"; }
  [[nodiscard]] int width() const override { return 16; }
  [[nodiscard]] int height() const override { return 16; }
  Result<void> start() override { return ok(); }
  Result<SourceStatus> next(FrameSlot& slot) override {
    if (k_ == frames_) {
      return SourceStatus::EndOfStream;
    }
    const std::int64_t t = t0_ + static_cast<std::int64_t>(k_) * period_;
    sleepUntilNs(t + lag_);
    slot.meta.sequence = k_++;
    slot.meta.t_sensor_ns = t;
    return SourceStatus::Frame;
  }
  void stop() override {}

 private:
  std::int64_t t0_;
  std::int64_t period_;
  std::uint64_t frames_;
  std::int64_t lag_;
  std::uint64_t k_ = 0;
};

// The camera's strobe is emulated by a thread of this test pulling the pin. Under TCG emulation
// on a loaded 2-core CI machine that thread can wake 10+ ms late, and then the input was not the
// planned one (an edge outside its frame's window is rightly unmatched). Such an attempt is
// detected from the thread's own clock readings around each pull and repeated (at most 3
// attempts); the assertions are only made on an attempt whose every edge came as planned.
TEST(GpioHil, StrobeModeMatchesEdgesToFramesAndCountsMissingAndSpuriousOnes) {
  REQUIRE_GPIO_SIM();
  constexpr std::int64_t kPeriod = 100 * kMs;
  constexpr std::int64_t kLead = 30 * kMs;  // strobe edge 30 ms before the frame's stamp
  constexpr std::int64_t kWindow = 10 * kMs;
  constexpr std::int64_t kOnTime = kWindow - 2 * kMs;  // an edge later than this is not planned
  constexpr std::uint64_t kFrames = 24;
  for (int attempt = 1; attempt <= kAttempts; ++attempt) {
    ASSERT_TRUE(simPull(1, false));
    const std::int64_t t0 = monotonicNs() + 300 * kMs;
    ClockCamera camera(t0, kPeriod, kFrames, 20 * kMs);
    TriggerConfig cfg;
    cfg.mode = TriggerMode::Strobe;
    cfg.line = byName(kStrobeLine);
    cfg.match.offset_ns = kLead;
    cfg.match.window_ns = kWindow;
    auto src = TriggeredSource::open(camera, cfg);
    ASSERT_TRUE(src) << src.error().message;
    ASSERT_TRUE((*src)->start());

    // The "camera's strobe": one pulse per frame, none for frames 5 and 13, and a glitch 40 ms
    // after frame 8's stamp (far from any frame's window). The kernel stamps each edge during
    // the pull's write, so it lies between the clock readings before and after it: `late` is
    // the worst lateness of the write's start against the plan (the edge is at least that
    // late), `late_end` that of its end (under arm64 emulation a write can take several ms).
    std::int64_t late = 0;
    std::int64_t late_end = 0;
    std::uint64_t late_pulse = 0;
    std::thread strobe([&] {
      const auto pulse = [&](std::int64_t at, std::uint64_t k) {
        sleepUntilNs(at);
        const std::int64_t begin = monotonicNs();
        simPull(1, true);
        late_end = std::max(late_end, monotonicNs() - at);
        if (begin - at > late) {
          late = begin - at;
          late_pulse = k;
        }
        sleepUntilNs(at + 15 * kMs);
        simPull(1, false);
      };
      for (std::uint64_t k = 0; k < kFrames; ++k) {
        const std::int64_t tk = t0 + static_cast<std::int64_t>(k) * kPeriod;
        if (k != 5 && k != 13) {
          pulse(tk - kLead, k);
        }
        if (k == 8) {
          pulse(tk + 40 * kMs, k);
        }
      }
    });
    FrameSlot slot;
    std::vector<pipeline::FrameMeta> frames;
    for (;;) {
      auto st = (*src)->next(slot);
      ASSERT_TRUE(st) << st.error().message;
      if (*st == SourceStatus::EndOfStream) {
        break;
      }
      if (*st == SourceStatus::Frame) {
        frames.push_back(slot.meta);
      }
    }
    strobe.join();
    (*src)->stop();
    const TriggerStats s = (*src)->stats();
    std::printf(
        "strobe (attempt %d): %llu edges read, %llu matched, %llu unmatched frames, %llu "
        "unmatched edges, %llu slips, residual max %.2f ms; the emulated strobe was up to "
        "%.2f ms late (pulse %llu), its writes ended up to %.2f ms after the plan\n",
        attempt, static_cast<unsigned long long>(s.edges_read),
        static_cast<unsigned long long>(s.match.matched),
        static_cast<unsigned long long>(s.match.unmatched_frames),
        static_cast<unsigned long long>(s.match.unmatched_edges),
        static_cast<unsigned long long>(s.match.sequence_slips),
        static_cast<double>(s.match.max_abs_residual_ns) / 1e6, static_cast<double>(late) / 1e6,
        static_cast<unsigned long long>(late_pulse), static_cast<double>(late_end) / 1e6);
    if (late > kOnTime) {
      ASSERT_LT(attempt, kAttempts) << "the emulated strobe was late on every attempt: the test "
                                       "could not produce its input";
      continue;
    }
    ASSERT_EQ(frames.size(), kFrames);
    EXPECT_EQ(s.edges_read, kFrames - 2 + 1);
    EXPECT_EQ(s.match.matched, kFrames - 2);
    EXPECT_EQ(s.match.unmatched_frames, 2U);
    EXPECT_EQ(s.match.unmatched_edges, 1U);
    EXPECT_EQ(s.match.sequence_slips, 3U);  // two missing edges and one extra: three shifts
    EXPECT_LE(s.match.max_abs_residual_ns, cfg.match.window_ns);
    for (std::uint64_t k = 0; k < kFrames; ++k) {
      const bool expect_edge = k != 5 && k != 13;
      EXPECT_EQ(frames[k].has(pipeline::FlagTriggerPresent), expect_edge) << "frame " << k;
      if (expect_edge) {
        EXPECT_NEAR(static_cast<double>(frames[k].t_sensor_ns - frames[k].t_trigger_ns),
                    static_cast<double>(kLead), 10.0 * kMs)
            << "frame " << k;
      }
    }
    if (alloc::available()) {
      EXPECT_EQ(s.gpio_thread_allocations, 0) << "the strobe thread allocated after warm-up";
    }
    break;
  }
}

// The chip goes away under a running trigger (gpio-sim's `live` set to 0 by the guest, set back
// to 1 after 1.5 s: the same label and line names, a new chip device): the trigger thread counts
// the failures, requests the line again by name once it is back, and pulses on.
TEST(GpioHil, TriggerModeReopensTheLineWhenItsChipGoesAwayAndComesBack) {
  REQUIRE_GPIO_SIM();
  const char* req =
      std::getenv("LUMASLAM_HIL_GPIO_UNPLUG_REQUEST");  // NOLINT(concurrency-mt-unsafe)
  if (req == nullptr) {
    GTEST_SKIP() << "LUMASLAM_HIL_GPIO_UNPLUG_REQUEST is not set (tests/hil/guest.sh)";
  }
  ClockCamera camera(monotonicNs(), 50 * kMs, 1'000'000, 0);
  TriggerConfig cfg;
  cfg.mode = TriggerMode::Trigger;
  cfg.line = byName(kTriggerLine);
  cfg.rate_hz = 20.0;
  cfg.pulse_ns = 5 * kMs;
  cfg.thread.policy = pipeline::SchedPolicy::Fifo;
  cfg.thread.priority = 47;
  auto src = TriggeredSource::open(camera, cfg);
  ASSERT_TRUE(src) << src.error().message;
  ASSERT_TRUE((*src)->start());
  FrameSlot slot;
  const auto run_for = [&](std::int64_t ns) {
    const std::int64_t end = monotonicNs() + ns;
    while (monotonicNs() < end) {
      ASSERT_TRUE((*src)->next(slot));
    }
  };
  run_for(1000 * kMs);
  const std::uint64_t before = (*src)->stats().pulses;
  EXPECT_GE(before, 15U);
  {
    std::FILE* f = std::fopen(req, "w");
    ASSERT_NE(f, nullptr);
    std::fclose(f);
  }
  const std::int64_t deadline = monotonicNs() + 10'000 * kMs;
  for (;;) {
    run_for(100 * kMs);
    std::FILE* f = std::fopen(req, "r");
    if (f == nullptr) {
      break;  // the guest removed the chip, waited and made it live again
    }
    std::fclose(f);
    ASSERT_LT(monotonicNs(), deadline) << "the guest did not unplug/replug gpio-sim";
  }
  const std::uint64_t during = (*src)->stats().pulses;
  run_for(2000 * kMs);
  (*src)->stop();
  const TriggerStats s = (*src)->stats();
  std::printf(
      "trigger across a chip unplug: %llu pulses before, %llu after the replug, %llu line "
      "errors, %llu reopen attempts, %llu reopens\n",
      static_cast<unsigned long long>(before), static_cast<unsigned long long>(s.pulses - during),
      static_cast<unsigned long long>(s.line_errors),
      static_cast<unsigned long long>(s.reopen_attempts),
      static_cast<unsigned long long>(s.reopens));
  EXPECT_GT(s.line_errors, 0U) << "the unplug went unnoticed";
  EXPECT_GE(s.reopen_attempts, s.reopens);
  EXPECT_GE(s.reopens, 1U);
  // 2 s at 20 Hz after the replug; the reopen backoff may cost up to ~1 s of it.
  EXPECT_GE(s.pulses - during, 15U) << "no pulses after the chip came back";
}

}  // namespace
}  // namespace lumaslam::drivers::gpio
