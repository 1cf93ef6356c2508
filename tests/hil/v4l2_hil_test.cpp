// Hardware-in-the-loop tests of drivers/v4l2 against the kernel's vivid driver. They run inside
// the VM of scripts/hil.sh (tests/hil/guest.sh sets LUMASLAM_HIL_VIDEO); anywhere else they
// skip. vivid's own controls inject the faults: dropped buffers (sequence gaps), a buffer with
// V4L2_BUF_FLAG_ERROR, a fatal streaming error (DQBUF then fails with EIO), a failing STREAMON,
// the 32-bit sequence wrap, a disconnect, and an unbind/bind of the platform device (an unplug
// and replug, done by guest.sh when asked).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fcntl.h>
#include <fstream>
#include <linux/videodev2.h>
#include <string>
#include <sys/ioctl.h>
#include <thread>
#include <unistd.h>
#include <vector>

#include <gtest/gtest.h>

#include "pipeline/alloc_counter.h"
#include "pipeline/clock.h"
#include "pipeline/exposure_control.h"
#include "pipeline/frame.h"
#include "v4l2/v4l2_source.h"

namespace lumaslam::drivers::v4l2 {
namespace {

using pipeline::FrameMeta;
using pipeline::FrameSlot;
using pipeline::SourceStatus;

const char* videoDevice() {
  return std::getenv("LUMASLAM_HIL_VIDEO");  // NOLINT(concurrency-mt-unsafe): before threads
}

#define REQUIRE_DEVICE()                                                           \
  if (videoDevice() == nullptr) {                                                  \
    GTEST_SKIP() << "LUMASLAM_HIL_VIDEO is not set: these tests run in the VM of " \
                    "scripts/hil.sh";                                              \
  }

using pipeline::monotonicNs;

// A second file descriptor on the device, to press vivid's buttons while the source streams (or
// is closed, recovering).
class Controls {
 public:
  explicit Controls(const char* dev) : fd_(::open(dev, O_RDWR | O_NONBLOCK | O_CLOEXEC)) {}
  ~Controls() {
    if (fd_ >= 0) {
      ::close(fd_);
    }
  }
  Controls(const Controls&) = delete;
  Controls& operator=(const Controls&) = delete;
  Controls(Controls&&) = delete;
  Controls& operator=(Controls&&) = delete;

  [[nodiscard]] bool open() const { return fd_ >= 0; }
  // The id of the control called `name` (vivid's names, as VIDIOC_QUERYCTRL gives them), 0 if none.
  [[nodiscard]] std::uint32_t find(const char* name) const {
    v4l2_queryctrl q{};
    q.id = V4L2_CTRL_FLAG_NEXT_CTRL;
    while (::ioctl(fd_, VIDIOC_QUERYCTRL, &q) == 0) {
      if (std::strcmp(reinterpret_cast<const char*>(q.name), name) == 0) {
        return q.id;
      }
      q.id |= V4L2_CTRL_FLAG_NEXT_CTRL;
    }
    return 0;
  }
  bool set(const char* name, std::int32_t value) const {
    const std::uint32_t id = find(name);
    v4l2_control c{id, value};
    return id != 0 && ::ioctl(fd_, VIDIOC_S_CTRL, &c) == 0;
  }

 private:
  int fd_;
};

V4l2Config baseConfig() {
  V4l2Config c;
  c.device = videoDevice();
  c.width = 640;
  c.height = 480;
  c.pixel_format = "GREY";
  c.fps = 25.0;  // the most vivid's webcam input gives at 640x480
  c.input = 0;   // webcam
  c.buffers = 4;
  c.timeout_ms = 1000;
  c.poll_slice_ms = 50;
  c.recovery.backoff_initial_ns = 100'000'000;
  c.recovery.backoff_max_ns = 1'000'000'000;
  return c;
}

struct Captured {
  std::vector<FrameMeta> meta;
  std::vector<std::int64_t> latency_ns;  // next() returned - t_sensor_ns
};

// Pulls frames until `n` arrived or `seconds` passed; `each` runs after every frame.
template <typename Each>
Captured capture(V4l2Source& src, FrameSlot& slot, std::size_t n, double seconds, Each each) {
  Captured c;
  c.meta.reserve(n);
  c.latency_ns.reserve(n);
  const std::int64_t end = monotonicNs() + static_cast<std::int64_t>(seconds * 1e9);
  while (c.meta.size() < n && monotonicNs() < end) {
    Result<SourceStatus> r = src.next(slot);
    if (!r) {
      ADD_FAILURE() << r.error().message;
      break;
    }
    if (*r == SourceStatus::EndOfStream) {
      break;
    }
    if (*r == SourceStatus::Frame) {
      c.latency_ns.push_back(monotonicNs() - slot.meta.t_sensor_ns);
      c.meta.push_back(slot.meta);
      each(c.meta.size());
    }
  }
  return c;
}
Captured capture(V4l2Source& src, FrameSlot& slot, std::size_t n, double seconds) {
  return capture(src, slot, n, seconds, [](std::size_t) {});
}

std::unique_ptr<V4l2Source> openOrFail(const V4l2Config& cfg) {
  auto r = V4l2Source::open(cfg);
  if (!r) {
    ADD_FAILURE() << r.error().message;
    return nullptr;
  }
  return std::move(*r);
}

double percentile(std::vector<std::int64_t> v, double p) {
  if (v.empty()) {
    return 0.0;
  }
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(std::lround(p * static_cast<double>(v.size() - 1)));
  return static_cast<double>(v[i]);
}

// Every frame's FlagDroppedBefore agrees with its sequence jump; returns the frames the jumps
// say were lost.
std::uint64_t checkSequences(const std::vector<FrameMeta>& m) {
  std::uint64_t lost = 0;
  for (std::size_t i = 1; i < m.size(); ++i) {
    EXPECT_GT(m[i].sequence, m[i - 1].sequence) << "frame " << i;
    const std::uint64_t jump = m[i].sequence - m[i - 1].sequence;
    EXPECT_EQ(jump > 1, m[i].has(pipeline::FlagDroppedBefore)) << "frame " << i << " jump " << jump;
    lost += jump > 0 ? jump - 1 : 0;
    EXPECT_GT(m[i].t_sensor_ns, m[i - 1].t_sensor_ns) << "frame " << i;
  }
  return lost;
}

FrameSlot makeSlot() {
  FrameSlot s;
  s.raw.resize(640, 480);
  return s;
}

TEST(V4l2Hil, CapturesGreyAtTheRequestedRateWithMonotonicTimestamps) {
  REQUIRE_DEVICE();
  // 8 buffers (320 ms): an emulated guest on a busy host must not lose frames for its own
  // scheduling; a gap here would be the driver's or ours.
  V4l2Config cfg = baseConfig();
  cfg.buffers = 8;
  auto src = openOrFail(cfg);
  ASSERT_TRUE(src);
  EXPECT_EQ(src->negotiated().driver, "vivid");
  EXPECT_EQ(src->negotiated().format, PixelFormat::Grey);
  EXPECT_NEAR(src->negotiated().fps, 25.0, 1e-6);
  ASSERT_TRUE(src->start());
  FrameSlot slot = makeSlot();
  const Captured c = capture(*src, slot, 60, 20.0);
  ASSERT_EQ(c.meta.size(), 60U);
  EXPECT_TRUE(src->negotiated().monotonic_timestamps);
  // vivid itself skips sequence numbers when its thread runs late (an emulated guest on a busy
  // host): such gaps are the driver's report, and must be flagged and counted as such; the frame
  // period per sequence step is the rate, gaps or not.
  const std::uint64_t lost = checkSequences(c.meta);
  const double period_ms =
      static_cast<double>(c.meta.back().t_sensor_ns - c.meta.front().t_sensor_ns) /
      static_cast<double>(c.meta.back().sequence - c.meta.front().sequence) * 1e-6;
  EXPECT_NEAR(period_ms, 40.0, 2.0);
  // The frame is vivid's colour bar pattern, not a blank buffer.
  double sum = 0.0;
  double sum2 = 0.0;
  for (int y = 0; y < 480; ++y) {
    for (int x = 0; x < 640; ++x) {
      const double v = slot.raw(x, y);
      sum += v;
      sum2 += v * v;
    }
  }
  const double n = 640.0 * 480.0;
  EXPECT_GT(std::sqrt(sum2 / n - (sum / n) * (sum / n)), 20.0);
  const V4l2Stats st = src->stats();
  EXPECT_EQ(st.frames, 60U);
  EXPECT_EQ(st.frames_lost, lost);
  EXPECT_EQ(st.buffer_errors + st.timeouts + st.io_errors, 0U);
  std::printf(
      "HIL capture: %llu frames lost by the driver, period %.2f ms, latency (driver timestamp -> "
      "next() returns) p50 "
      "%.2f ms p99 %.2f ms over %zu frames\n",
      static_cast<unsigned long long>(lost), period_ms, percentile(c.latency_ns, 0.5) * 1e-6,
      percentile(c.latency_ns, 0.99) * 1e-6, c.latency_ns.size());
  RecordProperty("latency_p50_us", static_cast<int>(percentile(c.latency_ns, 0.5) / 1000));
  RecordProperty("latency_p99_us", static_cast<int>(percentile(c.latency_ns, 0.99) / 1000));
}

TEST(V4l2Hil, EveryFormatConvertsToTheSameGreyImage) {
  REQUIRE_DEVICE();
  std::vector<std::uint8_t> reference;
  for (const char* f : {"GREY", "Y10", "Y12", "Y16", "YUYV"}) {
    SCOPED_TRACE(f);
    V4l2Config cfg = baseConfig();
    cfg.pixel_format = f;
    auto src = openOrFail(cfg);
    ASSERT_TRUE(src);
    ASSERT_TRUE(src->start());
    FrameSlot slot = makeSlot();
    ASSERT_EQ(capture(*src, slot, 3, 10.0).meta.size(), 3U);
    std::vector<std::uint8_t> img(slot.raw.data(), slot.raw.data() + slot.raw.view().pixelCount());
    if (reference.empty()) {
      reference = img;
      continue;
    }
    // vivid draws the same pattern in every format (a moving text line aside): the grey planes
    // must agree to a few levels (YUYV's Y is limited range, hence correlation, not equality).
    double sa = 0;
    double sb = 0;
    double saa = 0;
    double sbb = 0;
    double sab = 0;
    for (std::size_t i = 0; i < img.size(); ++i) {
      const double a = reference[i];
      const double b = img[i];
      sa += a;
      sb += b;
      saa += a * a;
      sbb += b * b;
      sab += a * b;
    }
    const double n = static_cast<double>(img.size());
    const double corr = (sab / n - sa / n * sb / n) /
                        std::sqrt((saa / n - sa / n * sa / n) * (sbb / n - sb / n * sb / n));
    EXPECT_GT(corr, 0.97);
  }
}

TEST(V4l2Hil, WrongSizeFormatOrDeviceIsAClearError) {
  REQUIRE_DEVICE();
  V4l2Config cfg = baseConfig();
  cfg.width = 641;
  cfg.height = 479;
  auto r = V4l2Source::open(cfg);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::Device);
  EXPECT_NE(r.error().message.find("the device gives"), std::string::npos) << r.error().message;
  cfg = baseConfig();
  cfg.pixel_format = "MJPG";
  r = V4l2Source::open(cfg);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::Usage);
  cfg = baseConfig();
  cfg.device = "/dev/video9";
  r = V4l2Source::open(cfg);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("/dev/video9: cannot open"), std::string::npos);
  cfg = baseConfig();
  cfg.device = "/dev/null";
  r = V4l2Source::open(cfg);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("not a V4L2 device"), std::string::npos) << r.error().message;
}

TEST(V4l2Hil, GainIsSetAndReadBackPerFrameExposureIsUnknownOnStockVivid) {
  REQUIRE_DEVICE();
  V4l2Config cfg = baseConfig();
  cfg.gain = 40;
  auto src = openOrFail(cfg);
  ASSERT_TRUE(src);
  EXPECT_EQ(src->negotiated().gain_control, "gain");
  EXPECT_EQ(src->negotiated().exposure_control, "");  // stock vivid has none
  ASSERT_TRUE(src->start());
  FrameSlot slot = makeSlot();
  const Captured c = capture(*src, slot, 30, 10.0, [&](std::size_t i) {
    if (i == 10) {
      ASSERT_TRUE(src->setControl(V4L2_CID_GAIN, 90));
    }
  });
  ASSERT_EQ(c.meta.size(), 30U);
  for (std::size_t i = 0; i < c.meta.size(); ++i) {
    EXPECT_FALSE(c.meta[i].has(pipeline::FlagGainUnknown));
    EXPECT_TRUE(c.meta[i].has(pipeline::FlagExposureUnknown));
    EXPECT_FLOAT_EQ(c.meta[i].analogue_gain, i < 10 ? 40.0F : 90.0F) << "frame " << i;
  }
  EXPECT_EQ(src->stats().exposure_unknown, 30U);
}

// The mean of the rows below vivid's text overlay (which is drawn at full white whatever the
// picture's contrast).
double patternMean(const FrameSlot& slot) {
  double sum = 0.0;
  for (int y = 160; y < slot.raw.height(); ++y) {
    for (int x = 0; x < slot.raw.width(); ++x) {
      sum += slot.raw(x, y);
    }
  }
  return sum / (static_cast<double>(slot.raw.width()) * (slot.raw.height() - 160));
}

// On vivid_exp (tests/hil/vivid/add_exposure.py: vivid with V4L2_CID_EXPOSURE_ABSOLUTE, the
// picture above black proportional to it): exposure set at open (manual), changed twice while
// streaming, read back per frame in µs, and every frame's read-back agrees with its picture.
TEST(V4l2Hil, ExposureIsReadBackPerFrameAndMatchesThePicture) {
  REQUIRE_DEVICE();
  if (std::getenv("LUMASLAM_HIL_EXPOSURE") == nullptr) {  // NOLINT(concurrency-mt-unsafe)
    GTEST_SKIP() << "stock vivid has no exposure control; guest.sh runs this on vivid_exp";
  }
  V4l2Config cfg = baseConfig();
  cfg.exposure_mode = "manual";
  cfg.exposure_us = 5000;
  auto src = openOrFail(cfg);
  ASSERT_TRUE(src);
  EXPECT_EQ(src->negotiated().exposure_control, "exposure_absolute");
  ASSERT_TRUE(src->start());
  FrameSlot slot = makeSlot();
  std::vector<double> means;
  const Captured c = capture(*src, slot, 45, 20.0, [&](std::size_t i) {
    means.push_back(patternMean(slot));
    if (i == 15) {
      ASSERT_TRUE(src->setControl(V4L2_CID_EXPOSURE_ABSOLUTE, 100));  // 10 ms
    }
    if (i == 30) {
      ASSERT_TRUE(src->setControl(V4L2_CID_EXPOSURE_ABSOLUTE, 25));  // 2.5 ms
    }
  });
  ASSERT_EQ(c.meta.size(), 45U);
  // Read-back: the set value from the frame after the change on (the driver may apply it a
  // frame later: the two frames after each change may hold either value).
  auto phase = [](std::size_t i) { return i < 15 ? 5000.0F : i < 30 ? 10000.0F : 2500.0F; };
  int settling = 0;
  for (std::size_t i = 0; i < c.meta.size(); ++i) {
    ASSERT_FALSE(c.meta[i].has(pipeline::FlagExposureUnknown)) << i;
    const bool after_change = i == 15 || i == 16 || i == 30 || i == 31;
    if (after_change) {
      settling += c.meta[i].exposure_us != phase(i) ? 1 : 0;
      EXPECT_TRUE(c.meta[i].exposure_us == phase(i) || c.meta[i].exposure_us == phase(i - 2)) << i;
    } else {
      EXPECT_FLOAT_EQ(c.meta[i].exposure_us, phase(i)) << i;
    }
  }
  // The picture: with black level b, (mean - b) is proportional to exposure. b from the 5 and
  // 10 ms phases; the 2.5 ms phase must then be at half the 5 ms one.
  auto phase_mean = [&](std::size_t a, std::size_t z) {
    double m = 0.0;
    for (std::size_t i = a; i < z; ++i) {
      m += means[i];
    }
    return m / static_cast<double>(z - a);
  };
  const double m5 = phase_mean(2, 15);
  const double m10 = phase_mean(18, 30);
  const double m25 = phase_mean(33, 45);
  const double black = 2.0 * m5 - m10;
  EXPECT_GT(m10, m5 * 1.3);
  EXPECT_NEAR((m25 - black) / (m5 - black), 0.5, 0.03)
      << "means " << m5 << " " << m10 << " " << m25 << " black " << black;
  // Every frame's read-back value predicts its picture (a read-back one frame off shows here).
  int mismatched = 0;
  for (std::size_t i = 2; i < c.meta.size(); ++i) {
    const double predicted =
        black + (m5 - black) * static_cast<double>(c.meta[i].exposure_us) / 5000.0;
    mismatched += std::abs(means[i] - predicted) > 0.05 * (m5 - black) ? 1 : 0;
  }
  EXPECT_LE(mismatched, 2) << "frames whose exposure read-back does not match their picture";
  std::printf(
      "HIL exposure: pattern means %.1f / %.1f / %.1f at 5 / 10 / 2.5 ms (black %.1f); "
      "%d frames read back the previous value after a change, %d frames' read-back "
      "did not match their picture\n",
      m5, m10, m25, black, settling, mismatched);
}

// Request mode on stock vivid: each buffer is queued with a request carrying its own gain (a
// ramp, +1 a frame), and every frame reads back the gain of its own request: the values follow
// the ramp one by one, where G_CTRL after DQBUF would report the latest value set (frames ahead).
TEST(V4l2Hil, GainTravelsWithItsFrameInRequestMode) {
  REQUIRE_DEVICE();
  V4l2Config cfg = baseConfig();
  cfg.controls = "request";
  cfg.gain = 40;
  cfg.buffers = 8;  // no gap of the guest's own making (see the first test)
  auto src = openOrFail(cfg);
  ASSERT_TRUE(src);
  EXPECT_EQ(src->mediaDevice().rfind("/dev/media", 0), 0U) << src->mediaDevice();
  ASSERT_TRUE(src->start());
  FrameSlot slot = makeSlot();
  double next_gain = 41.0;
  const Captured c = capture(*src, slot, 40, 20.0, [&](std::size_t) {
    src->setNextControls(0.0, next_gain);
    next_gain += 1.0;
  });
  ASSERT_EQ(c.meta.size(), 40U);
  checkSequences(c.meta);  // a frame vivid skips keeps its buffer and request for the next
  // The first 8 frames were queued at start (gain 40); from then on each frame carries the
  // value queued with it, one more than the frame before.
  for (std::size_t i = 0; i < 8; ++i) {
    EXPECT_FLOAT_EQ(c.meta[i].analogue_gain, 40.0F) << i;
  }
  for (std::size_t i = 9; i < c.meta.size(); ++i) {
    EXPECT_FLOAT_EQ(c.meta[i].analogue_gain - c.meta[i - 1].analogue_gain, 1.0F) << i;
  }
  EXPECT_EQ(src->stats().request_errors, 0U);
}

// Request mode on vivid_exp: a per-frame exposure plan (2.5, 5, 10 ms, repeating) goes with the
// buffers; every frame reads back its own exposure and its picture agrees with it, with no
// settling frame at any change.
TEST(V4l2Hil, ExposurePlanInRequestModeIsExactPerFrame) {
  REQUIRE_DEVICE();
  if (std::getenv("LUMASLAM_HIL_EXPOSURE") == nullptr) {  // NOLINT(concurrency-mt-unsafe)
    GTEST_SKIP() << "stock vivid has no exposure control; guest.sh runs this on vivid_exp";
  }
  V4l2Config cfg = baseConfig();
  cfg.controls = "request";
  cfg.exposure_mode = "manual";
  cfg.exposure_us = 5000;
  auto src = openOrFail(cfg);
  ASSERT_TRUE(src);
  ASSERT_TRUE(src->start());
  FrameSlot slot = makeSlot();
  const double plan[] = {2500.0, 5000.0, 10000.0};
  std::size_t k = 0;
  std::vector<double> means;
  const Captured c = capture(*src, slot, 45, 20.0, [&](std::size_t) {
    means.push_back(patternMean(slot));
    src->setNextControls(plan[k++ % 3], -1.0);
  });
  ASSERT_EQ(c.meta.size(), 45U);
  // Black level and slope from the frames' own read-back (least squares of mean on exposure).
  double sx = 0;
  double sy = 0;
  double sxx = 0;
  double sxy = 0;
  int n = 0;
  int changes = 0;
  for (std::size_t i = 4; i < c.meta.size(); ++i) {
    const auto e = static_cast<double>(c.meta[i].exposure_us);
    ASSERT_FALSE(c.meta[i].has(pipeline::FlagExposureUnknown)) << i;
    changes += c.meta[i].exposure_us != c.meta[i - 1].exposure_us ? 1 : 0;
    sx += e;
    sy += means[i];
    sxx += e * e;
    sxy += e * means[i];
    ++n;
  }
  EXPECT_GE(changes, n - 2);  // the plan changes the exposure every frame
  const double slope = (n * sxy - sx * sy) / (n * sxx - sx * sx);
  const double black = (sy - slope * sx) / n;
  int mismatched = 0;
  for (std::size_t i = 4; i < c.meta.size(); ++i) {
    const double predicted = black + slope * static_cast<double>(c.meta[i].exposure_us);
    mismatched += std::abs(means[i] - predicted) > 0.05 * slope * 5000.0 ? 1 : 0;
  }
  EXPECT_EQ(mismatched, 0) << "frames whose own exposure does not explain their picture";
  EXPECT_NEAR(black, 16.0, 3.0);  // the pattern's black level, limited range
  std::printf(
      "HIL exposure plan (requests): %d of %d frames changed exposure, black %.1f, "
      "%.2f levels per ms, %d frames' picture off their read-back\n",
      changes, n, black, slope * 1000.0, mismatched);
}

// lumaslam's exposure control on vivid_exp in request mode, as the Runner runs it on the source
// thread: each frame's exposure and sampled mean give the next request. Without the sweep the
// picture settles at the target mean; with it the read-back exposures span the octaves asked
// for, around the same base. Exposure limits are the control's (0.1-20 ms).
TEST(V4l2Hil, ExposureControlOfLumaslamSettlesAndSweepsThroughRequests) {
  REQUIRE_DEVICE();
  if (std::getenv("LUMASLAM_HIL_EXPOSURE") == nullptr) {  // NOLINT(concurrency-mt-unsafe)
    GTEST_SKIP() << "stock vivid has no exposure control; guest.sh runs this on vivid_exp";
  }
  V4l2Config cfg = baseConfig();
  cfg.controls = "request";
  cfg.exposure_mode = "manual";
  cfg.exposure_us = 2000;
  auto src = openOrFail(cfg);
  ASSERT_TRUE(src);
  ASSERT_TRUE(src->controlsExposure());
  ASSERT_TRUE(src->start());
  pipeline::ExposureControlConfig ec;
  ec.fps = cfg.fps;
  ec.target_mean = 60.0;
  ec.min_us = 100.0;
  ec.max_us = 20000.0;
  ec.latency_frames = src->exposureLatencyFrames();
  ec.sweep_octaves = 2.0;
  ec.sweep_period_s = 1.6;  // 40 frames at 25 fps
  pipeline::ExposureControl control(ec, cfg.exposure_us);
  FrameSlot slot = makeSlot();
  constexpr std::size_t kSettle = 60;
  constexpr std::size_t kFrames = kSettle + 80;
  std::vector<double> means;
  const Captured c = capture(*src, slot, kFrames, 30.0, [&](std::size_t i) {
    const double mean = pipeline::sampledMean(slot.raw.view().asConst(), 4);
    means.push_back(mean);
    const bool unknown = slot.meta.has(pipeline::FlagExposureUnknown);
    const double e = unknown ? 0.0 : static_cast<double>(slot.meta.exposure_us);
    src->requestExposure(control.next(e, mean, i > kSettle));
  });
  ASSERT_EQ(c.meta.size(), kFrames);
  EXPECT_EQ(control.stats().skipped, 0U);
  EXPECT_NEAR(means[kSettle - 1], 60.0, 3.0) << "settled mean";
  const auto settled_us = static_cast<double>(c.meta[kSettle - 1].exposure_us);
  double lo = 1e9;
  double hi = 0.0;
  for (std::size_t i = kSettle + 20; i < kFrames; ++i) {  // the last 60 frames: 1.5 periods
    lo = std::min(lo, static_cast<double>(c.meta[i].exposure_us));
    hi = std::max(hi, static_cast<double>(c.meta[i].exposure_us));
  }
  const double span = std::log2(hi / lo);
  EXPECT_NEAR(span, 2.0, 0.4);
  EXPECT_NEAR(std::log2(std::sqrt(hi * lo) / settled_us), 0.0, 0.3) << "sweep around the base";
  std::printf(
      "HIL exposure control (requests, latency %d): settled at %.0f us, mean %.1f (target 60), "
      "sweep %.0f-%.0f us = %.2f octaves (asked 2), slope %.2f\n",
      ec.latency_frames, settled_us, means[kSettle - 1], lo, hi, span, control.slope());
}

TEST(V4l2Hil, DroppedBuffersShowAsCountedFlaggedGaps) {
  REQUIRE_DEVICE();
  Controls ctl(videoDevice());
  ASSERT_TRUE(ctl.open());
  auto src = openOrFail(baseConfig());
  ASSERT_TRUE(src);
  ASSERT_TRUE(ctl.set("Percentage of Dropped Buffers", 40));
  ASSERT_TRUE(src->start());
  FrameSlot slot = makeSlot();
  const Captured c = capture(*src, slot, 40, 20.0);
  ASSERT_TRUE(ctl.set("Percentage of Dropped Buffers", 0));
  ASSERT_EQ(c.meta.size(), 40U);
  const std::uint64_t lost = checkSequences(c.meta);
  EXPECT_GT(lost, 5U);  // 40 % of ~65 frame periods
  const V4l2Stats st = src->stats();
  EXPECT_EQ(st.frames_lost, lost);
  EXPECT_GT(st.gaps, 0U);
}

TEST(V4l2Hil, TheDriversSequenceWrapIsContinued) {
  REQUIRE_DEVICE();
  Controls ctl(videoDevice());
  ASSERT_TRUE(ctl.set("Wrap Sequence Number", 1));  // vivid starts 128 frames before 2^32
  V4l2Config cfg = baseConfig();
  cfg.buffers = 8;  // no gap of the guest's own making (see the first test)
  auto src = openOrFail(cfg);
  ASSERT_TRUE(src);
  ASSERT_TRUE(src->start());
  FrameSlot slot = makeSlot();
  const Captured c = capture(*src, slot, 140, 30.0);
  ASSERT_TRUE(ctl.set("Wrap Sequence Number", 0));
  ASSERT_EQ(c.meta.size(), 140U);
  EXPECT_EQ(checkSequences(c.meta), src->stats().frames_lost);  // no jump at the wrap itself
  EXPECT_GE(c.meta.front().sequence, 0xFFFFFF00ULL);
  EXPECT_GT(c.meta.back().sequence, 0xFFFFFFFFULL);  // past the wrap, still counting up
}

TEST(V4l2Hil, ABufferFlaggedInErrorIsSkippedAndCounted) {
  REQUIRE_DEVICE();
  Controls ctl(videoDevice());
  auto src = openOrFail(baseConfig());
  ASSERT_TRUE(src);
  ASSERT_TRUE(src->start());
  FrameSlot slot = makeSlot();
  const Captured c = capture(*src, slot, 20, 10.0, [&](std::size_t i) {
    if (i == 5) {
      ASSERT_TRUE(ctl.set("Inject V4L2_BUF_FLAG_ERROR", 1));
    }
  });
  ASSERT_EQ(c.meta.size(), 20U);
  const std::uint64_t lost = checkSequences(c.meta);
  EXPECT_GE(lost, 1U);  // the errored buffer's frame is missing (and any vivid skipped)
  EXPECT_EQ(src->stats().frames_lost, lost);
  EXPECT_EQ(src->stats().buffer_errors, 1U);
  EXPECT_EQ(src->stats().recovery.episodes, 0U);
}

TEST(V4l2Hil, AFatalStreamingErrorIsRecoveredByReopeningWithBackoff) {
  REQUIRE_DEVICE();
  Controls ctl(videoDevice());
  auto src = openOrFail(baseConfig());
  ASSERT_TRUE(src);
  ASSERT_TRUE(src->start());
  FrameSlot slot = makeSlot();
  // The fatal error makes DQBUF fail with EIO; the STREAMON error makes the first reopen fail.
  const Captured c = capture(*src, slot, 30, 20.0, [&](std::size_t i) {
    if (i == 5) {
      ASSERT_TRUE(ctl.set("Inject VIDIOC_STREAMON Error", 1));
      ASSERT_TRUE(ctl.set("Inject Fatal Streaming Error", 1));
    }
  });
  ASSERT_EQ(c.meta.size(), 30U);
  checkSequences(c.meta);
  const V4l2Stats st = src->stats();
  EXPECT_GE(st.io_errors, 1U);
  EXPECT_EQ(st.recovery.episodes, 1U);
  EXPECT_EQ(st.recovery.recoveries, 1U);
  EXPECT_EQ(st.recovery.failed_attempts, 1U);
  EXPECT_EQ(st.state, DeviceState::Streaming);
  // The first frame after the outage says frames were lost.
  const auto after = std::find_if(c.meta.begin() + 5, c.meta.end(), [](const FrameMeta& m) {
    return m.has(pipeline::FlagDroppedBefore);
  });
  EXPECT_NE(after, c.meta.end());
}

TEST(V4l2Hil, NoFramesForTheTimeoutBudgetReopensTheDevice) {
  REQUIRE_DEVICE();
  Controls ctl(videoDevice());
  V4l2Config cfg = baseConfig();
  cfg.timeout_ms = 300;
  cfg.timeouts_before_reopen = 2;
  auto src = openOrFail(cfg);
  ASSERT_TRUE(src);
  ASSERT_TRUE(src->start());
  FrameSlot slot = makeSlot();
  ASSERT_EQ(capture(*src, slot, 5, 10.0).meta.size(), 5U);
  ASSERT_TRUE(ctl.set("Percentage of Dropped Buffers", 100));  // the stream stalls
  const std::int64_t t0 = monotonicNs();
  while (src->stats().recovery.episodes == 0 && monotonicNs() - t0 < 5'000'000'000) {
    ASSERT_TRUE(src->next(slot));
  }
  ASSERT_TRUE(ctl.set("Percentage of Dropped Buffers", 0));
  const V4l2Stats mid = src->stats();
  EXPECT_GE(mid.timeouts, 2U);
  EXPECT_EQ(mid.recovery.episodes, 1U);
  EXPECT_GE(static_cast<double>(monotonicNs() - t0) * 1e-6, 2 * 300.0 - 50.0);
  ASSERT_EQ(capture(*src, slot, 5, 10.0).meta.size(), 5U);
  EXPECT_EQ(src->stats().state, DeviceState::Streaming);
}

TEST(V4l2Hil, TheCapturePathAllocatesNothingPerFrame) {
  REQUIRE_DEVICE();
  if (!alloc::available()) {
    GTEST_SKIP() << "allocation counting is not available in this build (sanitizer)";
  }
  auto src = openOrFail(baseConfig());
  ASSERT_TRUE(src);
  ASSERT_TRUE(src->start());
  FrameSlot slot = makeSlot();
  ASSERT_EQ(capture(*src, slot, 5, 10.0).meta.size(), 5U);  // warm-up
  const std::uint64_t before = alloc::threadCount();
  int frames = 0;
  const std::int64_t end = monotonicNs() + 10'000'000'000;
  while (frames < 30 && monotonicNs() < end) {
    Result<SourceStatus> r = src->next(slot);
    if (r && *r == SourceStatus::Frame) {
      ++frames;
    }
  }
  const std::uint64_t after = alloc::threadCount();
  EXPECT_EQ(frames, 30);
  EXPECT_EQ(after - before, 0U);
}

// Waits (pulling frames) until `done` or `seconds` passed.
template <typename Done>
void pullUntil(V4l2Source& src, FrameSlot& slot, double seconds, Done done) {
  const std::int64_t end = monotonicNs() + static_cast<std::int64_t>(seconds * 1e9);
  while (!done() && monotonicNs() < end) {
    ASSERT_TRUE(src.next(slot));
  }
}

// After one outage: one episode, recovered after at least two failed reopens, streaming, and
// the first frame after it says frames were lost and continues the sequence (no restart at 0).
void expectRecoveredOnce(const V4l2Source& src, const Captured& after, std::uint64_t seq_before) {
  const V4l2Stats st = src.stats();
  EXPECT_EQ(st.recovery.episodes, 1U);
  EXPECT_EQ(st.recovery.recoveries, 1U);
  EXPECT_GE(st.recovery.failed_attempts, 2U);
  EXPECT_EQ(st.state, DeviceState::Streaming);
  ASSERT_FALSE(after.meta.empty());
  EXPECT_TRUE(after.meta.front().has(pipeline::FlagDroppedBefore));
  EXPECT_GT(after.meta.front().sequence, seq_before + 1);
}

// vivid's Disconnect unregisters the node while it is open (ioctls then fail with ENODEV, and a
// new open() too) until the last file descriptor closes: a held descriptor keeps the camera
// "unplugged", closing it plugs it back.
TEST(V4l2Hil, ADisconnectedDeviceIsReopenedWhenItReturns) {
  REQUIRE_DEVICE();
  auto src = openOrFail(baseConfig());
  ASSERT_TRUE(src);
  ASSERT_TRUE(src->start());
  FrameSlot slot = makeSlot();
  const Captured before = capture(*src, slot, 5, 10.0);
  ASSERT_EQ(before.meta.size(), 5U);
  {
    Controls hold(videoDevice());
    ASSERT_TRUE(hold.set("Disconnect", 1));
    pullUntil(*src, slot, 5.0, [&] { return src->stats().recovery.failed_attempts >= 2; });
    EXPECT_GE(src->stats().device_lost, 1U);
    EXPECT_EQ(src->state(), DeviceState::Recovering);
  }
  const Captured c = capture(*src, slot, 10, 20.0);
  ASSERT_EQ(c.meta.size(), 10U);
  expectRecoveredOnce(*src, c, before.meta.back().sequence);
}

// A real unplug: guest.sh unbinds vivid's platform device (the node disappears under the open
// descriptor, open() then fails with ENOENT) and binds it again 2 s later, when the test asks
// by creating the request file. The same source object must come back on its own.
TEST(V4l2Hil, UnbindAndRebindIsRecovered) {
  REQUIRE_DEVICE();
  const char* request = std::getenv(  // NOLINT(concurrency-mt-unsafe): single-threaded
      "LUMASLAM_HIL_REPLUG_REQUEST");
  if (request == nullptr) {
    GTEST_SKIP() << "LUMASLAM_HIL_REPLUG_REQUEST not set (guest.sh does the unbind/bind)";
  }
  auto src = openOrFail(baseConfig());
  ASSERT_TRUE(src);
  ASSERT_TRUE(src->start());
  FrameSlot slot = makeSlot();
  const Captured before = capture(*src, slot, 5, 10.0);
  ASSERT_EQ(before.meta.size(), 5U);
  { std::ofstream(request) << "replug\n"; }
  pullUntil(*src, slot, 10.0, [&] { return src->stats().recovery.failed_attempts >= 2; });
  EXPECT_GE(src->stats().device_lost, 1U);
  const Captured c = capture(*src, slot, 10, 30.0);
  ASSERT_EQ(c.meta.size(), 10U);
  expectRecoveredOnce(*src, c, before.meta.back().sequence);
  const V4l2Stats st = src->stats();
  std::printf(
      "HIL replug: %llu reopen attempts failed while the device was gone, %llu frames "
      "estimated lost\n",
      static_cast<unsigned long long>(st.recovery.failed_attempts),
      static_cast<unsigned long long>(st.frames_lost));
}

}  // namespace
}  // namespace lumaslam::drivers::v4l2
