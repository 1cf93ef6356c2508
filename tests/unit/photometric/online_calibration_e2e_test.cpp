// End to end: the inline calibration (FeatureTracker tracks -> OnlineCalibrator) on simulated
// video with exact truth (the `autoexp` preset at 320x240, noise, motion blur and rolling shutter
// on), errors against the simulator's response and vignette. The bounds are a little above what
// the estimator measured when this test was written (docs/CALIBRATION.md), so a regression of the
// correspondences (sub-pixel refinement) or of the response model (forward EMoR) fails it.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <optional>
#include <string>

#include <gtest/gtest.h>

#include "eval/photometric_metrics.h"
#include "photometric/detail/level_coverage.h"
#include "photometric/online_calibrator.h"
#include "pipeline/exposure_control.h"
#include "sim/simulator.h"
#include "slam/features/feature_tracker.h"

namespace lumaslam::photometric {
namespace {

struct E2eResult {
  double response_pct = -1.0;
  double vignette_pct = -1.0;
  bool validated = false;
  std::int64_t validated_at = -1;
};

using Check = std::function<void(const OnlineCalibrator&, const sim::Simulator&)>;
using Tweak = std::function<void(CalibratorConfig&)>;
using PerFrame = std::function<void(const OnlineCalibrator&)>;
using SimTweak = std::function<void(sim::SimConfig&)>;

// `control`: the simulated camera under lumaslam's exposure control (pipeline/exposure_control.h),
// with the calibration sweep until validation, instead of its own auto-exposure.
E2eResult runSequence(std::uint64_t seed, int frames, const char* preset = "autoexp",
                      const Check& check = {}, const Tweak& tweak = {},
                      const PerFrame& per_frame = {}, const SimTweak& sim_tweak = {},
                      const pipeline::ExposureControlConfig* control = nullptr) {
  E2eResult out;
  auto cfg = sim::presetConfig(preset, seed);
  EXPECT_TRUE(cfg);
  cfg->frames = frames;
  cfg->width = 320;
  cfg->height = 240;
  cfg->data_dir = LUMASLAM_SHARED_DATA_DIR;
  if (sim_tweak) {
    sim_tweak(*cfg);
  }
  if (control != nullptr) {
    cfg->exposure.mode = sim::ExposureConfig::Mode::External;
  }
  sim::finalizeConfig(*cfg);
  auto simr = sim::Simulator::create(*cfg);
  EXPECT_TRUE(simr) << simr.error().message;
  sim::Simulator& s = **simr;
  std::optional<pipeline::ExposureControl> ec;
  if (control != nullptr) {
    ec.emplace(*control, s.initialExposureMs() * 1000.0);
  }
  auto basis = readInvEmor(std::string(LUMASLAM_SHARED_DATA_DIR) + "/emor/invemor.txt");
  CalibratorConfig cc;
  cc.width = cfg->width;
  cc.height = cfg->height;
  cc.max_tracks = 600;
  cc.forward_emor_path = std::string(LUMASLAM_SHARED_DATA_DIR) + "/emor/emor.txt";
  if (tweak) {
    tweak(cc);
  }
  if (control != nullptr) {  // what `lumaslam run` uses under the control (vignette_max_ratio)
    cc.vignette_max_log_ratio = kSweepVignetteMaxLogRatio;
  }
  OnlineCalibrator cal;
  EXPECT_TRUE(cal.configure(cc, basis ? std::optional<InvEmorModel>(*basis) : std::nullopt));
  features::TrackerConfig tc;
  tc.orb.max_features = 600;
  tc.max_tracks = 600;
  features::FeatureTracker tracker;
  EXPECT_TRUE(tracker.configure(cfg->width, cfg->height, tc));
  CalibrationFrame f;
  f.reserve(cfg->width, cfg->height, 600);
  ImageU8 img;
  for (int i = 0; i < frames; ++i) {
    const sim::FrameInfo info = s.next(img);
    auto tracks = tracker.track(img.view());
    f.sequence = static_cast<std::uint64_t>(i);
    f.t_s = info.t_s;
    f.exposure_ms = info.exposure_ms;
    f.exposure_known = true;
    std::copy(img.data(), img.data() + img.pixelCount(), f.raw.data());
    f.tracks.clear();
    if (tracks) {
      for (const auto& t : *tracks) {
        f.tracks.push_back({t.track_id, t.x, t.y, t.level});
      }
    }
    cal.process(f);
    if (ec) {
      s.setNextExposureMs(ec->next(info.exposure_ms * 1000.0,
                                   pipeline::sampledMean(img.view().asConst(), 4),
                                   cal.state() != CalibrationState::Validated) /
                          1000.0);
    }
    if (per_frame) {
      per_frame(cal);
    }
  }
  auto re = eval::responseErrors(cal.model().response.pcalib(), s.response().pcalib());
  const ImageF32 ve = vignetteImage(cal.model().vignette, cfg->width, cfg->height);
  const ImageF32 vt = vignetteImage(s.vignette(), cfg->width, cfg->height);
  auto vr = eval::vignetteRmsePct(ve.view(), vt.view());
  out.response_pct = re ? re->rmse_pct : 100.0;
  out.vignette_pct = vr ? *vr : 100.0;
  out.validated = cal.state() == CalibrationState::Validated;
  out.validated_at = cal.stats().validated_at_frame;
  std::printf("seed %llu: response %.2f %%, vignette %.2f %%, %s (at %lld), %llu estimates\n",
              static_cast<unsigned long long>(seed), out.response_pct, out.vignette_pct,
              toString(cal.state()), static_cast<long long>(out.validated_at),
              static_cast<unsigned long long>(cal.stats().estimates));
  if (check) {
    check(cal, s);
  }
  return out;
}

TEST(OnlineCalibrationAccuracy, AutoExposureSequenceAgainstTruth) {
  const E2eResult r = runSequence(1, 360);
  // Measured 2026-12-24 with the two-term vignette (its samples stop short of the corners):
  // response 4.1 %, vignette 1.2 %, not validated within the 360 frames (with the R^6 term:
  // 4.0 %, 2.4 %; before flat sampling: 5.5 %, 4.75 %; before the LK refinement ~20 %).
  // 2026-12-25: 5.42 %, 1.12 % (x86-64), near the bound: the whole-range figure is mostly the
  // extrapolation's variance here (docs/CALIBRATION.md); the bound is not raised for it. With
  // the vignette pairs aligned by a similarity: 2.52 %, 0.60 %, validated at 238.
  EXPECT_LE(r.response_pct, 5.5);
  EXPECT_LE(r.vignette_pct, 2.0);
}

// The same scenes with the camera under lumaslam's exposure control: the calibration sweep (3
// octaves in 8 steps over 8 s, on top of its auto-exposure) shows the response the bright and
// dark levels the camera's own auto-exposure never reaches (docs/CALIBRATION.md, "lumaslam's
// exposure control"), so the whole-range response is within the issue's 1 % where the camera's
// own gives 4 % (the test above), and it validates.
TEST(OnlineCalibrationAccuracy, ExposureControlSweepCalibratesTheWholeRange) {
  const pipeline::ExposureControlConfig control;
  const E2eResult r = runSequence(1, 360, "autoexp", {}, {}, {}, {}, &control);
  // Measured 2026-12-25: response 0.41 %, vignette 1.56 %, validated at 345 (the vignette bound
  // is the test above's: at 320x240 its samples are noisier than at 640x480); with the vignette
  // pairs aligned by a similarity: 0.49 %, 0.66 %, validated at 120.
  EXPECT_TRUE(r.validated);
  EXPECT_LE(r.response_pct, 1.0);
  EXPECT_LE(r.vignette_pct, 2.0);
}

// How many samples of the bright levels the response store holds at the end of a sequence whose
// exposure is long early and short late, against the most it held: the coverage store (the
// default) keeps pairs of levels its other pairs do not reach, the first-in-first-out store
// forgets them once 48 newer, darker pairs have come (docs/CALIBRATION.md, "Which pairs the
// response store keeps"). Validation is switched off, so that the store keeps turning over
// (with it, this sequence validates at frame 91 and re-opens, which empties the stores).
struct BrightSamples {
  std::size_t most = 0;  // the most the store held at once
  std::size_t last = 0;  // what it holds at the end
};

// Stored response samples (both values of each pair) at levels >= 144.
std::size_t brightSamples(const OnlineCalibrator& cal) {
  std::size_t n = 0;
  for (const PairSet& set : cal.responseSets()) {
    const detail::LevelBins bins = detail::levelBins(set.pairs);
    for (std::size_t b = 9; b < detail::kCoverageBins; ++b) {
      n += bins[b];
    }
  }
  return n;
}

BrightSamples runBright(bool by_coverage) {
  BrightSamples t;
  runSequence(
      1, 240, "autoexp", {},
      [&](CalibratorConfig& c) {
        c.response_store_by_coverage = by_coverage;
        c.validation.required_consecutive = 1'000'000;
      },
      [&](const OnlineCalibrator& cal) {
        t.last = brightSamples(cal);
        t.most = std::max(t.most, t.last);
      },
      [](sim::SimConfig& c) {
        // Bright early, dark at the end: the exposure swings up 2x by frame 60 and down to
        // 1/2x at frame 180 (a sine of period 8 s at 30 fps), fast enough for response pairs.
        c.exposure.mode = sim::ExposureConfig::Mode::Schedule;
        c.exposure.schedule_octaves = 2.0;
        c.exposure.schedule_period_s = 8.0;
      });
  std::printf("%s store: samples at levels >= 144: at most %zu, at the end %zu\n",
              by_coverage ? "coverage" : "fifo", t.most, t.last);
  return t;
}

TEST(OnlineCalibrationAccuracy, ResponseStoreKeepsTheBrightestLevelsItSaw) {
  const BrightSamples cov = runBright(true);
  const BrightSamples fifo = runBright(false);
  EXPECT_GT(cov.most, 100U);
  EXPECT_GE(cov.last, cov.most / 2);
  EXPECT_LT(fifo.last, fifo.most / 2);  // what the coverage store is for (and that this can fail)
}

// At a fixed exposure no response pair exists (k = 1 everywhere), so the response is not
// observable; CalibratorConfig::vignette_before_response fits the vignette alone on the raw
// values. What that should find is the attenuation in the raw domain, W(x) = f(V(x) z) / f(z)
// (exact for a power-law f; measured here at a mid-grey z with f(z) = 100). Every estimate is
// vignette-only, the published response is linear, nothing validates, and W is far closer to
// the raw-domain truth than no correction (W = 1) is.
TEST(OnlineCalibrationAccuracy, FixedExposureFitsTheVignetteAloneOnRawValues) {
  runSequence(1, 240, "const", [](const OnlineCalibrator& cal, const sim::Simulator& s) {
    const CalibratorStats& st = cal.stats();
    EXPECT_GT(st.estimates, 0U);
    EXPECT_EQ(st.vignette_only_estimates, st.estimates);
    EXPECT_EQ(cal.state(), CalibrationState::Estimating);
    for (std::size_t m = 0; m < 256; ++m) {
      EXPECT_NEAR(cal.model().response.inverseTable()[m], static_cast<float>(m) / 255.0F, 1e-6F);
    }
    const int w = s.config().width;
    const int h = s.config().height;
    const float z = s.response().inverse(100.0F);
    const ImageF32 vt = vignetteImage(s.vignette(), w, h);
    ImageF32 raw_truth(w, h);
    ImageF32 none(w, h);
    for (std::size_t i = 0; i < vt.pixelCount(); ++i) {
      raw_truth.data()[i] = s.response().forward(vt.data()[i] * z) / 100.0F;
      none.data()[i] = 1.0F;
    }
    const ImageF32 ve = vignetteImage(cal.model().vignette, w, h);
    auto fitted = eval::vignetteRmsePct(ve.view(), raw_truth.view());
    auto uncorrected = eval::vignetteRmsePct(none.view(), raw_truth.view());
    ASSERT_TRUE(fitted && uncorrected);
    std::printf(
        "fixed exposure: %llu vignette-only estimates, W vs raw-domain truth %.2f %% "
        "(no correction %.2f %%)\n",
        static_cast<unsigned long long>(st.estimates), *fitted, *uncorrected);
    EXPECT_LT(*fitted, 0.5 * *uncorrected);
  });
}

}  // namespace
}  // namespace lumaslam::photometric
