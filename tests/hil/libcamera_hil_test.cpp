// Hardware-in-the-loop tests of drivers/libcamera against the kernel's vimc (built out of tree
// by scripts/hil.sh) and Debian's libcamera 0.0.3 with its vimc pipeline handler and IPA.
// tests/hil/guest.sh loads vimc, runs systemd-udevd (libcamera enumerates media devices through
// udev) and sets LUMASLAM_HIL_LIBCAMERA=1; anywhere else the tests skip.
//
// vimc reports only SensorTimestamp per frame: the exposure/gain-unknown path is what runs here;
// exposure metadata needs a real sensor pipeline (docs/CAMERAS.md).
#include <algorithm>
#include <chrono>
#include <cinttypes>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "libcamera/libcamera_source.h"
#include "pipeline/alloc_counter.h"
#include "pipeline/clock.h"
#include "pipeline/frame.h"

namespace lumaslam::drivers::libcam {
namespace {

using pipeline::FrameMeta;
using pipeline::FrameSlot;
using pipeline::monotonicNs;
using pipeline::SourceStatus;

#define REQUIRE_VIMC()                                                                        \
  if (std::getenv("LUMASLAM_HIL_LIBCAMERA") == nullptr) { /* NOLINT(concurrency-mt-unsafe) */ \
    GTEST_SKIP() << "LUMASLAM_HIL_LIBCAMERA is not set: these tests run in the VM of "        \
                    "scripts/hil.sh with vimc and udevd";                                     \
  }

LibcameraConfig baseConfig(int w, int h) {
  LibcameraConfig c;
  c.camera = "0";
  c.width = w;
  c.height = h;
  c.buffers = 4;
  return c;
}

// vimc's pipeline adjusts sizes (its scaler): the size it really gives for 640x480, read from
// the driver's own one-line error.
std::pair<int, int> vimcSize() {
  auto src = LibcameraSource::open(baseConfig(640, 480));
  if (src) {
    return {640, 480};
  }
  int w = 0;
  int h = 0;
  const std::string& m = src.error().message;
  const auto at = m.find("gives ");
  if (at != std::string::npos && std::sscanf(m.c_str() + at, "gives %dx%d", &w, &h) == 2) {
    return {w, h};
  }
  ADD_FAILURE() << "no size from: " << m;
  return {0, 0};
}

TEST(LibcameraHil, SeesVimcAndNamesTheCamerasWhenAskedForOneThatIsNot) {
  REQUIRE_VIMC();
  auto cams = listCameras();
  ASSERT_TRUE(cams) << cams.error().message;
  ASSERT_FALSE(cams->empty()) << "libcamera sees no camera (udevd? libcamera-ipa?)";
  for (const std::string& c : *cams) {
    std::printf("libcamera camera %s\n", c.c_str());
  }
  EXPECT_NE((*cams)[0].find("vimc"), std::string::npos) << (*cams)[0];

  LibcameraConfig bad = baseConfig(640, 480);
  bad.camera = "no-such-camera";
  auto src = LibcameraSource::open(bad);
  ASSERT_FALSE(src);
  EXPECT_EQ(src.error().kind, ErrorKind::Device);
  EXPECT_NE(src.error().message.find("no such camera"), std::string::npos);
  EXPECT_NE(src.error().message.find("vimc"), std::string::npos) << src.error().message;
  EXPECT_EQ(src.error().message.find('\n'), std::string::npos);
  bad.camera = "7";
  EXPECT_FALSE(LibcameraSource::open(bad));
}

TEST(LibcameraHil, ASizeTheCameraChangesIsAnErrorNamingBothSizes) {
  REQUIRE_VIMC();
  auto src = LibcameraSource::open(baseConfig(641, 479));
  ASSERT_FALSE(src) << "vimc took 641x479 unchanged";
  EXPECT_NE(src.error().message.find("641x479"), std::string::npos) << src.error().message;
  EXPECT_NE(src.error().message.find("gives "), std::string::npos) << src.error().message;
}

TEST(LibcameraHil, CapturesFramesByIdWithMonotonicSensorTimestampsAndExposureUnknown) {
  REQUIRE_VIMC();
  const auto [w, h] = vimcSize();
  ASSERT_GT(w, 0);
  auto cams = listCameras();
  ASSERT_TRUE(cams && !cams->empty());
  // By id this time: "0: <id> (model)" -> <id>.
  const std::string& line = (*cams)[0];
  const std::size_t b = line.find(": ") + 2;
  const std::size_t e = line.find(" (", b);
  LibcameraConfig cfg = baseConfig(w, h);
  cfg.camera = line.substr(b, e == std::string::npos ? std::string::npos : e - b);
  auto src = LibcameraSource::open(cfg);
  ASSERT_TRUE(src) << src.error().message;
  const LibcameraNegotiated& n = (*src)->negotiated();
  std::printf("libcamera %s: %s %dx%d stride %d, %d buffers, exposure control %d, gain %d\n",
              n.libcamera_version.c_str(), n.pixel_format.c_str(), n.width, n.height, n.stride,
              n.buffers, n.exposure_control ? 1 : 0, n.gain_control ? 1 : 0);
  ASSERT_TRUE((*src)->start());
  FrameSlot slot;
  slot.raw.resize(w, h);
  std::vector<FrameMeta> frames;
  std::vector<double> latency_ms;
  std::vector<double> means;
  frames.reserve(64);  // the test's own bookkeeping must not count as the source's allocations
  latency_ms.reserve(64);
  means.reserve(64);
  std::uint64_t allocs_before = 0;
  const std::int64_t deadline = monotonicNs() + 30'000'000'000;
  while (frames.size() < 40 && monotonicNs() < deadline) {
    auto st = (*src)->next(slot);
    ASSERT_TRUE(st) << st.error().message;
    if (*st != SourceStatus::Frame) {
      continue;
    }
    latency_ms.push_back(static_cast<double>(monotonicNs() - slot.meta.t_sensor_ns) / 1e6);
    frames.push_back(slot.meta);
    double sum = 0.0;
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        sum += slot.raw(x, y);
      }
    }
    means.push_back(sum / (static_cast<double>(w) * h));
    if (frames.size() == 10) {
      allocs_before = alloc::threadCount();
    }
  }
  const std::uint64_t allocs = alloc::threadCount() - allocs_before;
  (*src)->stop();
  ASSERT_EQ(frames.size(), 40U) << "vimc delivered too few frames in 30 s";
  const LibcameraStats s = (*src)->stats();
  std::sort(latency_ms.begin(), latency_ms.end());
  const double period_ms =
      static_cast<double>(frames.back().t_sensor_ns - frames.front().t_sensor_ns) / 1e6 /
      static_cast<double>(frames.back().sequence - frames.front().sequence);
  std::printf("libcamera: 40 frames, period %.2f ms per sequence step, %" PRIu64
              " lost, latency sensor stamp -> next() p50 %.2f ms max %.2f ms, picture mean %.1f,"
              " allocations per frame: %.1f on the source thread, %.1f on libcamera's thread"
              " (its requeue)\n",
              period_ms, s.frames_lost, latency_ms[latency_ms.size() / 2], latency_ms.back(),
              means.back(), static_cast<double>(allocs) / 30.0,
              static_cast<double>(s.libcamera_thread_allocations) /
                  static_cast<double>(std::max<std::uint64_t>(s.frames + s.dropped_behind, 1)));
  // The capture path of our source thread allocates nothing per frame (libcamera's requeue
  // runs in its own thread, inside the completion handler).
  if (alloc::available()) {
    EXPECT_EQ(allocs, 0U) << "the source thread allocated in next() after warm-up";
  }
  for (std::size_t i = 1; i < frames.size(); ++i) {
    EXPECT_GT(frames[i].sequence, frames[i - 1].sequence) << "frame " << i;
    EXPECT_GT(frames[i].t_sensor_ns, frames[i - 1].t_sensor_ns) << "frame " << i;
    EXPECT_EQ(frames[i].has(pipeline::FlagDroppedBefore),
              frames[i].sequence > frames[i - 1].sequence + 1)
        << "frame " << i;
  }
  for (const FrameMeta& m : frames) {
    // vimc gives neither: the frames say so rather than invent a value.
    EXPECT_EQ(m.has(pipeline::FlagExposureUnknown), !n.exposure_control);
    EXPECT_EQ(m.has(pipeline::FlagGainUnknown), !n.gain_control);
  }
  EXPECT_EQ(s.frames, 40U);
  EXPECT_EQ(s.exposure_unknown, n.exposure_control ? 0U : 40U);
  EXPECT_EQ(s.timestamps_substituted, 0U) << "vimc's pipeline reports SensorTimestamp";
  // Stamps are CLOCK_MONOTONIC: the frame is handed over after its stamp, within a second.
  EXPECT_GE(latency_ms.front(), 0.0);
  EXPECT_LT(latency_ms[latency_ms.size() / 2], 1000.0);
  // A real picture (vimc's test pattern through debayer and scaler), not a blank buffer.
  EXPECT_GT(means.back(), 5.0);
  EXPECT_LT(means.back(), 250.0);
}

// A pipeline that stops taking frames for a while: the completion handler finds no staging
// image free, drops the frame there (counted) and requeues at once, so the camera never runs
// out of buffers; the frames after the stall say how many were lost.
//
// Not tested here: unplug and re-acquire. libcamera 0.0.3 reports a camera's disconnect only
// for pipelines that register for hot-unplug (its UVC handler alone); vimc's does not, so an
// unbound vimc is never seen as disconnected, and stopping it then trips libcamera's own
// assertion (queued requests never complete). docs/CAMERAS.md says so.
TEST(LibcameraHil, APipelineThatStallsLosesFramesInTheHandlerCountedAndFlagged) {
  REQUIRE_VIMC();
  const auto [w, h] = vimcSize();
  ASSERT_GT(w, 0);
  auto src = LibcameraSource::open(baseConfig(w, h));
  ASSERT_TRUE(src) << src.error().message;
  LibcameraSource& cam = **src;
  ASSERT_TRUE(cam.start());
  FrameSlot slot;
  slot.raw.resize(w, h);
  std::vector<FrameMeta> frames;
  const auto pump = [&](std::size_t want) {
    const std::int64_t deadline = monotonicNs() + 30'000'000'000;
    std::size_t got = 0;
    while (got < want && monotonicNs() < deadline) {
      auto st = cam.next(slot);
      ASSERT_TRUE(st) << st.error().message;
      ASSERT_NE(*st, SourceStatus::EndOfStream) << "the stream ended";
      if (*st == SourceStatus::Frame) {
        frames.push_back(slot.meta);
        ++got;
      }
    }
  };
  pump(5);
  ASSERT_EQ(frames.size(), 5U);
  EXPECT_EQ(cam.stats().dropped_behind, 0U);
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // the pipeline stalls
  pump(10);  // the staged ones, then the first frame after the drop, then more
  ASSERT_EQ(frames.size(), 15U) << "the stream did not go on after the stall";
  cam.stop();
  const LibcameraStats s = cam.stats();
  std::size_t flagged = 0;
  for (std::size_t i = 1; i < frames.size(); ++i) {
    EXPECT_GT(frames[i].sequence, frames[i - 1].sequence) << "frame " << i;
    EXPECT_GT(frames[i].t_sensor_ns, frames[i - 1].t_sensor_ns) << "frame " << i;
    EXPECT_EQ(frames[i].has(pipeline::FlagDroppedBefore),
              frames[i].sequence > frames[i - 1].sequence + 1)
        << "frame " << i;
    flagged += frames[i].has(pipeline::FlagDroppedBefore) ? 1U : 0U;
  }
  std::printf("libcamera stall of 1.5 s: %" PRIu64 " frames dropped in the handler, %" PRIu64
              " lost by sequence, %zu gaps flagged, %" PRIu64 " buffer errors\n",
              s.dropped_behind, s.frames_lost, flagged, s.buffer_errors);
  EXPECT_GE(flagged, 1U);
  EXPECT_GT(s.dropped_behind, 0U);
  // Every frame the handler dropped is a frame the sequence says is lost (vimc may skip more
  // on its own on a busy host).
  EXPECT_GE(s.frames_lost, s.dropped_behind);
  EXPECT_EQ(s.requeue_errors, 0U);
  EXPECT_EQ(s.state, DeviceState::Closed);
}

}  // namespace
}  // namespace lumaslam::drivers::libcam
