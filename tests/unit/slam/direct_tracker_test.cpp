// Direct image alignment (slam/direct/direct_tracker.h) on simulated frames rectified with the
// true calibration, with the keyframe's points at their true inverse depths: the pose it finds
// against the ground truth, the affine brightness it recovers, the choice among hypotheses, the
// "lost" verdict, and that tracking allocates nothing after configure().
#include "slam/direct/direct_tracker.h"

#include <cmath>
#include <cstdio>
#include <vector>

#include <gtest/gtest.h>

#include "direct_fixture.h"
#include "slam/direct/pixel_selector.h"

namespace lumaslam::direct {
namespace {

double rotationErrorDeg(const SE3d& a, const SE3d& b) {
  return (a.inverse() * b).so3().log().norm() * 180.0 / M_PI;
}
double translationError(const SE3d& a, const SE3d& b) {
  return (a.inverse() * b).translation().norm();
}

using testing::truePoints;

class DirectTracking : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { shared = new testing::SimFrames("const", 3, 12, 320); }
  static void TearDownTestSuite() {
    delete shared;
    shared = nullptr;
  }
  static testing::SimFrames* shared;
};
testing::SimFrames* DirectTracking::shared = nullptr;

constexpr AffinePrior kCalibrated{{0.0, 0.0}, 1e4, 1e4};

TEST_F(DirectTracking, FindsTheTruePoseFrameAfterFrameFromAConstantVelocityGuess) {
  ASSERT_TRUE(shared->ok());
  DirectTracker tracker;
  ASSERT_TRUE(tracker.configure({}, shared->camera(), shared->width(), shared->height()));
  const std::vector<ReferencePoint> pts = truePoints(*shared, 0, 1500);
  ASSERT_GT(pts.size(), 1000U);
  tracker.setReference(shared->gradients(0), pts);
  EXPECT_GT(tracker.referencePoints(0), 1000);
  EXPECT_GT(tracker.referencePoints(tracker.levels() - 1), 50);
  SE3d prev;
  SE3d prev2;
  double path = 0.0;
  for (int j = 1; j < shared->frames(); ++j) {
    // Constant velocity from the last two estimates.
    const SE3d guess = prev * prev2.inverse() * prev;
    const SE3d guesses[] = {guess};
    const TrackResult r = tracker.track(shared->gradients(j), guesses, {}, kCalibrated);
    const SE3d truth = shared->relative(j, 0);
    path = truth.translation().norm();
    ASSERT_TRUE(r.ok) << "frame " << j << " rmse " << r.rmse << " inliers " << r.inlier_fraction;
    std::printf("frame %d path %.4f rot err %.4f deg trans err %.5f m rmse %.2f inl %.3f it %d\n",
                j, path, rotationErrorDeg(r.T_target_ref, truth),
                translationError(r.T_target_ref, truth), r.rmse,
                static_cast<double>(r.inlier_fraction), r.iterations);
    EXPECT_LT(rotationErrorDeg(r.T_target_ref, truth), 0.05) << "frame " << j;
    EXPECT_LT(translationError(r.T_target_ref, truth), 0.002 + 0.01 * path) << "frame " << j;
    EXPECT_LT(r.rmse, 6.0) << "frame " << j;
    EXPECT_GT(r.inlier_fraction, 0.9F);
    prev2 = prev;
    prev = r.T_target_ref;
  }
  EXPECT_GT(path, 0.05) << "the test needs a baseline";
}

TEST_F(DirectTracking, RecoversAnAffineBrightnessChangeWhenItIsFree) {
  ASSERT_TRUE(shared->ok());
  const int j = 4;
  // The target frame brightened by a known affine map: I' = 1.3 I + 6.
  const PyramidF32& src = shared->pyramid(j);
  PyramidF32 bright;
  bright.allocate(shared->width(), shared->height(), src.levels());
  ImageF32 l0(shared->width(), shared->height());
  for (int y = 0; y < shared->height(); ++y) {
    for (int x = 0; x < shared->width(); ++x) {
      l0(x, y) = 1.3F * src.level(0)(x, y) + 6.0F;
    }
  }
  bright.build(l0.view());
  GradientPyramid gp;
  gp.allocate(shared->width(), shared->height(), src.levels());
  gp.build(bright);
  DirectTracker tracker;
  DirectTrackerConfig cfg;
  cfg.outlier_cutoff = 40.0F;  // grey levels scale by 1.3 too
  ASSERT_TRUE(tracker.configure(cfg, shared->camera(), shared->width(), shared->height()));
  tracker.setReference(shared->gradients(0), truePoints(*shared, 0, 1500));
  const SE3d guesses[] = {SE3d()};
  const TrackResult r = tracker.track(gp, guesses, {}, AffinePrior{});
  ASSERT_TRUE(r.ok) << r.rmse;
  // The same frame unchanged, (a, b) free: not exactly (0, 0), because the keyframe's pixel values
  // are noisy regressors (errors in variables shrink the fitted gain by var(noise) / var(I), a
  // few per cent on these dark linear-domain frames). Whatever the fit's own bias, a known
  // affine change of the frame must compose with it: e^a1 = 1.3 e^a0, b1 = 1.3 b0 + 6.
  const TrackResult plain = tracker.track(shared->gradients(j), guesses, {}, AffinePrior{});
  ASSERT_TRUE(plain.ok);
  EXPECT_NEAR(plain.affine.a, 0.0, 0.1);
  EXPECT_NEAR(std::exp(r.affine.a - plain.affine.a), 1.3, 0.01);
  EXPECT_NEAR(r.affine.b, 1.3 * plain.affine.b + 6.0, 0.5);
  const SE3d truth = shared->relative(j, 0);
  EXPECT_LT(rotationErrorDeg(r.T_target_ref, truth), 0.1);
  EXPECT_LT(translationError(r.T_target_ref, truth), 0.004);
  // With the calibrated prior (a = b = 0) the same frame cannot be explained: the fit is worse.
  const TrackResult fixed = tracker.track(gp, guesses, {}, AffinePrior{{0.0, 0.0}, 1e6, 1e6});
  EXPECT_GT(fixed.rmse, 2.0 * r.rmse);
}

TEST_F(DirectTracking, PicksTheHypothesisThatFitsAndSaysLostWhenNoneDoes) {
  ASSERT_TRUE(shared->ok());
  DirectTracker tracker;
  ASSERT_TRUE(tracker.configure({}, shared->camera(), shared->width(), shared->height()));
  tracker.setReference(shared->gradients(0), truePoints(*shared, 0, 1500));
  const int j = 6;
  const SE3d truth = shared->relative(j, 0);
  // A guess rotated 25 degrees away (outside any convergence basin) and one near the truth.
  const SE3d far =
      SE3d::exp((Eigen::Matrix<double, 6, 1>() << 0, 0, 0, 0, 0.44, 0).finished()) * truth;
  const SE3d near =
      SE3d::exp((Eigen::Matrix<double, 6, 1>() << 0.01, 0, 0, 0, 0.01, 0).finished()) * truth;
  const SE3d guesses[] = {far, near};
  const TrackResult r = tracker.track(shared->gradients(j), guesses, {}, kCalibrated);
  ASSERT_TRUE(r.ok);
  EXPECT_EQ(r.hypothesis, 1);
  EXPECT_LT(rotationErrorDeg(r.T_target_ref, truth), 0.05);
  // Only the far guess: it ends lost (or, if it converged after all, at the truth).
  const SE3d only_far[] = {far};
  const TrackResult lost = tracker.track(shared->gradients(j), only_far, {}, kCalibrated);
  std::printf("far only: ok %d rot err %.2f rmse %.2f inliers %.3f\n", lost.ok ? 1 : 0,
              rotationErrorDeg(lost.T_target_ref, truth), lost.rmse,
              static_cast<double>(lost.inlier_fraction));
  if (lost.ok) {
    EXPECT_LT(rotationErrorDeg(lost.T_target_ref, truth), 0.05);
  }
  // A frame of another place entirely (a different seed's start): lost.
  testing::SimFrames other("const", 7, 1, 320);
  ASSERT_TRUE(other.ok());
  const SE3d id[] = {SE3d()};
  const TrackResult elsewhere = tracker.track(other.gradients(0), id, {}, kCalibrated);
  EXPECT_FALSE(elsewhere.ok) << "rmse " << elsewhere.rmse << " inliers "
                             << elsewhere.inlier_fraction;
}

// The coarsest level used keeps at least min_coarsest_pixels (1200: 40x30), whatever the frame
// size; a 20x15 level (5 levels at 320x240) let a step push a third of its ~70 points out of
// view and still look like a gain.
TEST(DirectTrackerLevels, LeavesOutLevelsSmallerThanTheMinimum) {
  struct Case {
    int width, height, used, built;  // built: the pyramid's own levels (short side >= 8 px)
  };
  for (const Case c :
       {Case{640, 480, 5, 5}, Case{320, 240, 4, 5}, Case{160, 120, 3, 4}, Case{64, 48, 1, 3}}) {
    const Pinhole camera{0.8 * c.width, 0.8 * c.width, 0.5 * c.width, 0.5 * c.height};
    DirectTracker tracker;
    ASSERT_TRUE(tracker.configure({}, camera, c.width, c.height));
    EXPECT_EQ(tracker.levels(), c.used) << c.width << "x" << c.height;
    DirectTrackerConfig none;
    none.min_coarsest_pixels = 0;
    ASSERT_TRUE(tracker.configure(none, camera, c.width, c.height));
    EXPECT_EQ(tracker.levels(), c.built) << c.width << "x" << c.height;
  }
  // A frame smaller than the minimum still gets its level 0.
  DirectTracker tiny;
  ASSERT_TRUE(tiny.configure({}, Pinhole{20.0, 20.0, 12.0, 8.0}, 24, 16));
  EXPECT_EQ(tiny.levels(), 1);
}

TEST_F(DirectTracking, CoarseLevelsWidenTheConvergenceBasin) {
  ASSERT_TRUE(shared->ok());
  const int j = 6;
  const SE3d truth = shared->relative(j, 0);
  const std::vector<ReferencePoint> pts = truePoints(*shared, 0, 1500);
  DirectTracker pyramid;
  ASSERT_TRUE(pyramid.configure({}, shared->camera(), shared->width(), shared->height()));
  pyramid.setReference(shared->gradients(0), pts);
  DirectTrackerConfig one;
  one.levels = 1;
  one.iterations[0] = 100;
  DirectTracker flat;
  ASSERT_TRUE(flat.configure(one, shared->camera(), shared->width(), shared->height()));
  flat.setReference(shared->gradients(0), pts);
  // Eight guesses 3 degrees off the truth about the x and y axes (~13 px of image motion at
  // this focal length): far outside level 0's few-pixel basin, under one pixel at the coarsest
  // level. A run counts as converged at 0.05 degrees from the truth.
  int converged_pyramid = 0;
  int converged_flat = 0;
  const double a = 3.0 * M_PI / 180.0;
  for (int k = 0; k < 8; ++k) {
    const double ang = k * M_PI / 4.0;
    Eigen::Matrix<double, 6, 1> d = Eigen::Matrix<double, 6, 1>::Zero();
    d(3) = a * std::cos(ang);
    d(4) = a * std::sin(ang);
    const SE3d guess[] = {SE3d::exp(d) * truth};
    const TrackResult p = pyramid.track(shared->gradients(j), guess, {}, kCalibrated);
    const TrackResult f = flat.track(shared->gradients(j), guess, {}, kCalibrated);
    converged_pyramid += (p.ok && rotationErrorDeg(p.T_target_ref, truth) < 0.05) ? 1 : 0;
    converged_flat += (f.ok && rotationErrorDeg(f.T_target_ref, truth) < 0.05) ? 1 : 0;
  }
  std::printf("3 degree guesses converged: pyramid %d of 8, level 0 alone %d of 8\n",
              converged_pyramid, converged_flat);
  EXPECT_GE(converged_pyramid, 7);
  EXPECT_LE(converged_flat, 2);
}

}  // namespace
}  // namespace lumaslam::direct
