// The exposure control (pipeline/exposure_control.h) against a model camera whose mean grey
// level is 255 (k L e)^gamma, clipped at 255: the auto-exposure reaches its target, the
// calibration sweep spans what it asks for without the auto-exposure undoing it (the slope
// estimate finds gamma), the sweep ends at a zero crossing, requests stay within the bounds.
#include "pipeline/exposure_control.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

namespace lumaslam::pipeline {
namespace {

struct ModelCamera {
  double gamma = 0.6;
  double radiance = 1.0;  // scene brightness (k L), per µs
  [[nodiscard]] double mean(double exposure_us) const {
    return std::min(255.0, 255.0 * std::pow(radiance * exposure_us * 1e-4, gamma));
  }
};

// Runs `frames` frames with a request latency of `latency`; returns the exposures the frames
// were taken with.
std::vector<double> runLoop(ExposureControl& control, ModelCamera& cam, int frames, int latency,
                            double first_us, const std::vector<bool>& sweep) {
  std::vector<double> taken;
  std::vector<double> pending(static_cast<std::size_t>(latency), first_us);
  for (int n = 0; n < frames; ++n) {
    const double e = pending.front();
    pending.erase(pending.begin());
    taken.push_back(e);
    const bool s = sweep.empty() ? false : sweep[static_cast<std::size_t>(n)];
    pending.push_back(control.next(e, cam.mean(e), s));
  }
  return taken;
}

// A smooth sweep of 4 s (120 frames); the staircase has its own test.
ExposureControlConfig config30(int latency = 1) {
  ExposureControlConfig c;
  c.fps = 30.0;
  c.latency_frames = latency;
  c.sweep_period_s = 4.0;
  c.sweep_steps = 0;
  c.target_mean = 105.0;
  return c;
}

// Latency 4: a V4L2 driver with 4 buffers queued applies a request 4 frames later.
TEST(ExposureControl, AutoExposureReachesItsTargetWithoutTheSweep) {
  for (const double gamma : {0.45, 0.6, 1.0}) {
    for (const int latency : {1, 2, 4}) {
      ModelCamera cam{gamma, 1.0};
      ExposureControl control(config30(latency), 200.0);
      const std::vector<double> e = runLoop(control, cam, 90, latency, 200.0, {});
      EXPECT_NEAR(cam.mean(e.back()), 105.0, 105.0 * 0.02)
          << "gamma " << gamma << " lat " << latency;
      EXPECT_FALSE(control.sweeping());
      EXPECT_EQ(control.stats().sweep_frames, 0U);
    }
  }
}

TEST(ExposureControl, AutoExposureFollowsASceneThatBrightensFourfold) {
  ModelCamera cam{0.5, 1.0};
  ExposureControl control(config30(), 1000.0);
  runLoop(control, cam, 60, 2, 1000.0, {});
  cam.radiance = 4.0;
  const std::vector<double> e = runLoop(control, cam, 60, 2, control.base(), {});
  EXPECT_NEAR(cam.mean(e.back()), 105.0, 105.0 * 0.03);
}

// The sweep spans its octaves and the base stays put: the slope estimate converges on the
// camera's gamma although it starts at 0.45, for gammas on both sides of that.
TEST(ExposureControl, SweepSpansItsOctavesAndTheAutoExposureDoesNotUndoIt) {
  for (const double gamma : {0.3, 0.6, 0.8}) {
    for (const int latency : {1, 2, 4}) {
      // Bright enough that the base is ~5 ms: the sweep's top (2.8x) is not clamped.
      ModelCamera cam{gamma, std::pow(105.0 / 255.0, 1.0 / gamma) / 0.5};
      ExposureControl control(config30(latency), 3000.0);
      const int period = 120;  // 4 s at 30 fps
      const std::vector<bool> sweep(static_cast<std::size_t>(5 * period), true);
      const std::vector<double> e = runLoop(control, cam, 5 * period, latency, 3000.0, sweep);
      EXPECT_NEAR(control.slope(), gamma, 0.1 * gamma) << "gamma " << gamma << " lat " << latency;
      // The last period: the span of the exposures and the base's drift.
      const auto last = e.end() - period;
      const double span =
          std::log2(*std::max_element(last, e.end()) / *std::min_element(last, e.end()));
      EXPECT_NEAR(span, 3.0, 0.3) << "gamma " << gamma << " latency " << latency;
      const double b0 = control.base();
      runLoop(control, cam, period / 4, latency, e.back(), sweep);
      EXPECT_NEAR(std::log2(control.base() / b0), 0.0, 0.15) << "gamma " << gamma;
      // Around the base that puts the mean at the target.
      EXPECT_NEAR(cam.mean(control.base()), 105.0, 105.0 * 0.1) << "gamma " << gamma;
    }
  }
}

// Without the slope estimate (a prior that outweighs any sweep), a camera far from the prior's
// gamma makes the auto-exposure fight the sweep: the span shrinks or grows. This is why the
// estimate exists, and it shows the test above can fail.
TEST(ExposureControl, AFixedWrongSlopeDistortsTheSweep) {
  ModelCamera cam{0.8, std::pow(105.0 / 255.0, 1.0 / 0.8) / 0.5};  // as above, unclamped
  ExposureControlConfig c = config30();
  c.slope_prior_weight = 1e9;
  ExposureControl control(c, 3000.0);
  const int period = 120;
  const std::vector<bool> sweep(static_cast<std::size_t>(4 * period), true);
  const std::vector<double> e = runLoop(control, cam, 4 * period, 1, 3000.0, sweep);
  EXPECT_NEAR(control.slope(), 0.45, 1e-6);
  const auto last = e.end() - period;
  const double span =
      std::log2(*std::max_element(last, e.end()) / *std::min_element(last, e.end()));
  EXPECT_GT(std::abs(span - 3.0), 0.5) << span;
  std::printf("fixed slope: span %.2f octaves\n", span);
}

TEST(ExposureControl, SweepStopsAtItsNextZeroCrossingWithoutAJump) {
  ModelCamera cam{0.6, 0.2};
  ExposureControl control(config30(), 3000.0);
  std::vector<bool> sweep(300, true);
  std::fill(sweep.begin() + 150, sweep.end(), false);  // validated mid-swing
  const std::vector<double> e = runLoop(control, cam, 300, 1, 3000.0, sweep);
  EXPECT_FALSE(control.sweeping());
  EXPECT_DOUBLE_EQ(control.sweepFactor(), 1.0);
  // Once the auto-exposure has settled (frame 60), no step between consecutive frames larger
  // than the sweep's own steepest (1.5 octaves * 2 pi / 120 per frame ~ 0.079 octaves) plus the
  // auto-exposure's share.
  for (std::size_t n = 60; n < e.size(); ++n) {
    EXPECT_LT(std::abs(std::log2(e[n] / e[n - 1])), 0.12) << "frame " << n;
  }
  // It ended within half a period of being told.
  EXPECT_LE(control.stats().sweep_frames, 150U + 60U);
  EXPECT_GE(control.stats().sweep_frames, 150U);
}

// The default sweep: 8 steps of 1 s over 8 s. Each step holds one exposure (up to the
// auto-exposure's share), the steps span the octaves, and the slope is found as with the sine,
// also when the driver's latency is one frame off what it says (a step lands a frame early or
// late: the HIL run on vivid_exp found a V4L2 queue one frame longer than assumed).
TEST(ExposureControl, StaircaseSweepHoldsEachStepAndSpansItsOctaves) {
  const double gamma = 0.6;
  for (const auto& [actual, said] : {std::pair{1, 1}, std::pair{5, 4}, std::pair{4, 5}}) {
    ModelCamera cam{gamma, std::pow(105.0 / 255.0, 1.0 / gamma) / 0.5};
    ExposureControlConfig c;
    c.fps = 30.0;
    c.latency_frames = said;
    ASSERT_EQ(c.sweep_steps, 8);
    ASSERT_DOUBLE_EQ(c.sweep_period_s, 8.0);
    ExposureControl control(c, 5000.0);
    const int period = 240;
    const std::vector<bool> sweep(static_cast<std::size_t>(3 * period), true);
    const std::vector<double> e = runLoop(control, cam, 3 * period, actual, 5000.0, sweep);
    EXPECT_NEAR(control.slope(), gamma, 0.1 * gamma) << "latency " << actual << ", said " << said;
    const auto last = e.end() - period;
    EXPECT_NEAR(std::log2(*std::max_element(last, e.end()) / *std::min_element(last, e.end())), 3.0,
                0.3);
    // Within the last period: the distinct levels (changes of more than 5 %) are the 8 steps.
    int changes = 0;
    for (auto it = last + 1; it != e.end(); ++it) {
      changes += std::abs(std::log(*it / *(it - 1))) > 0.05 ? 1 : 0;
    }
    EXPECT_GE(changes, 6);
    EXPECT_LE(changes, 9);
  }
}

TEST(ExposureControl, RequestsStayWithinTheFramePeriod) {
  ModelCamera cam{0.5, 0.001};  // too dark for any exposure
  ExposureControl control(config30(), 1000.0);
  const std::vector<bool> sweep(200, true);
  const std::vector<double> e = runLoop(control, cam, 200, 1, 1000.0, sweep);
  EXPECT_DOUBLE_EQ(control.maxUs(), 1e6 / 30.0);
  for (const double v : e) {
    EXPECT_LE(v, 1e6 / 30.0 + 1e-9);
  }
  EXPECT_DOUBLE_EQ(control.base(), 1e6 / 30.0);
  EXPECT_GT(control.stats().clamped, 0U);
  // The sweep still reaches down from the top (half its span): exposure ratios for the response.
  const auto last = e.end() - 120;
  EXPECT_NEAR(std::log2(*std::max_element(last, e.end()) / *std::min_element(last, e.end())), 1.5,
              0.1);
}

TEST(ExposureControl, FramesWithoutExposureAreSkipped) {
  ExposureControl control(config30(), 1000.0);
  EXPECT_DOUBLE_EQ(control.next(0.0, 100.0, false), 1000.0);
  EXPECT_DOUBLE_EQ(control.next(1000.0, 0.0, false), 1000.0);
  EXPECT_EQ(control.stats().skipped, 2U);
  EXPECT_EQ(control.stats().frames, 0U);
}

TEST(ExposureControl, SampledMeanReadsTheGrid) {
  std::vector<std::uint8_t> px(static_cast<std::size_t>(8 * 6));
  for (int y = 0; y < 6; ++y) {
    for (int x = 0; x < 8; ++x) {
      px[static_cast<std::size_t>(y) * 8 + static_cast<std::size_t>(x)] =
          static_cast<std::uint8_t>(x % 2 == 1 ? 200 : 10);
    }
  }
  // step 2 reads x = 1, 3, 5, 7: all 200.
  EXPECT_DOUBLE_EQ(sampledMean(ImageView<const std::uint8_t>(px.data(), 8, 6, 8), 2), 200.0);
  EXPECT_DOUBLE_EQ(sampledMean(ImageView<const std::uint8_t>(px.data(), 8, 6, 8), 1), 105.0);
}

}  // namespace
}  // namespace lumaslam::pipeline
