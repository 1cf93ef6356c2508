// End to end: the inline calibration (FeatureTracker tracks -> OnlineCalibrator) on simulated
// video with exact truth (the `autoexp` preset at 320x240, noise, motion blur and rolling shutter
// on), errors against the simulator's response and vignette. The bounds are a little above what
// the estimator measured when this test was written (docs/CALIBRATION.md), so a regression of the
// correspondences (sub-pixel refinement) or of the response model (forward EMoR) fails it.
#include <cstdio>
#include <optional>
#include <string>

#include <gtest/gtest.h>

#include "eval/photometric_metrics.h"
#include "photometric/online_calibrator.h"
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

E2eResult runSequence(std::uint64_t seed, int frames) {
  E2eResult out;
  auto cfg = sim::presetConfig("autoexp", seed);
  EXPECT_TRUE(cfg);
  cfg->frames = frames;
  cfg->width = 320;
  cfg->height = 240;
  cfg->data_dir = LUMASLAM_SHARED_DATA_DIR;
  sim::finalizeConfig(*cfg);
  auto simr = sim::Simulator::create(*cfg);
  EXPECT_TRUE(simr) << simr.error().message;
  sim::Simulator& s = **simr;
  auto basis = readInvEmor(std::string(LUMASLAM_SHARED_DATA_DIR) + "/emor/invemor.txt");
  CalibratorConfig cc;
  cc.width = cfg->width;
  cc.height = cfg->height;
  cc.max_tracks = 600;
  cc.forward_emor_path = std::string(LUMASLAM_SHARED_DATA_DIR) + "/emor/emor.txt";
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
  return out;
}

TEST(OnlineCalibrationAccuracy, AutoExposureSequenceAgainstTruth) {
  const E2eResult r = runSequence(1, 360);
  // Measured 2026-12-14 with flat sampling: response 4.0 %, vignette 2.4 %, not validated
  // within the 360 frames (before it: 5.5 %, 4.75 %; before the LK refinement ~20 %).
  EXPECT_LE(r.response_pct, 5.5);
  EXPECT_LE(r.vignette_pct, 3.5);
}

}  // namespace
}  // namespace lumaslam::photometric
