#include "eval/report.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "test_util.h"

namespace lumaslam::eval {
namespace {

using ::testing::HasSubstr;

TEST(Evaluate, SimilarityTransformedEstimateWithSim3) {
  const io::Trajectory gt = test::smoothTrajectory(1000);  // 40 s at 25 Hz
  const Sim3d S(0.4, Eigen::Matrix3d(Eigen::AngleAxisd(0.6, Eigen::Vector3d::UnitY())),
                Eigen::Vector3d(1, 2, 3));
  const io::Trajectory est = test::transformed(gt, S);
  EvalOptions o;
  o.align = AlignMode::Sim3;
  o.max_dt_s = 0.001;
  auto r = evaluateTrajectories(gt, est, o);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->pairs.size(), gt.size());
  EXPECT_DOUBLE_EQ(r->tracked.associated, 1.0);
  EXPECT_LT(r->ate.stats.rmse, 1e-9);
  ASSERT_TRUE(r->rpe) << r->rpe_unavailable;
  // Sim3: the RPE measures the estimate's relative motion at the fitted scale, so it is 0 too.
  EXPECT_NEAR(r->rpe->options.est_scale, 2.5, 1e-9);
  EXPECT_LT(r->rpe->trans.rmse, 1e-9);
  ASSERT_TRUE(r->monovo) << r->monovo_unavailable;
  EXPECT_LT(r->monovo->e_align, 1e-9);
  EXPECT_FALSE(r->photometric);

  // With SE(3) the same estimate is far off and the RPE sees the unscaled motion.
  o.align = AlignMode::Se3;
  auto se3 = evaluateTrajectories(gt, est, o);
  ASSERT_TRUE(se3);
  EXPECT_GT(se3->ate.stats.rmse, 0.5);
  ASSERT_TRUE(se3->rpe);
  EXPECT_DOUBLE_EQ(se3->rpe->options.est_scale, 1.0);
  EXPECT_GT(se3->rpe->trans.rmse, 0.01);
}

TEST(Evaluate, UnavailableMetricsSayWhy) {
  const io::Trajectory gt = test::smoothTrajectory(40);  // 1.56 s: shorter than the RPE delta
  io::Trajectory est(gt.begin(), gt.begin() + 20);       // 0.76 s
  EvalOptions o;
  o.max_dt_s = 0.001;
  auto r = evaluateTrajectories(gt, est, o);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_NEAR(r->tracked.associated, 0.5, 1e-12);
  EXPECT_FALSE(r->rpe);
  EXPECT_THAT(r->rpe_unavailable, HasSubstr("RPE"));
  EXPECT_FALSE(r->monovo);  // the estimate stops before the end segment
  EXPECT_THAT(r->monovo_unavailable, HasSubstr("at least 3"));
  LoadedTrajectory gt_in;
  gt_in.poses = gt;
  gt_in.file = "gt.txt";
  LoadedTrajectory est_in;
  est_in.poses = est;
  est_in.file = "est.txt";
  const std::string table = formatTable(*r, gt_in, est_in);
  EXPECT_THAT(table, HasSubstr("20 (|dt| < 0.001 s)"));
  EXPECT_THAT(table, HasSubstr("ATE [m]"));
  EXPECT_THAT(table, HasSubstr("n/a"));
}

TEST(Evaluate, NothingAssociatedIsAnInputError) {
  const io::Trajectory gt = test::smoothTrajectory(50);
  const io::Trajectory late = test::smoothTrajectory(50, 40'000'000, 900'000'000'000LL);
  EvalOptions o;
  auto r = evaluateTrajectories(gt, late, o);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::Input);
  EXPECT_THAT(r.error().message, HasSubstr("no estimate pose"));
  o.max_dt_s = 0.0;
  auto u = evaluateTrajectories(gt, gt, o);
  ASSERT_FALSE(u);
  EXPECT_EQ(u.error().kind, ErrorKind::Usage);
}

io::InverseResponse curve(float gain) {
  io::InverseResponse g{};
  for (std::size_t k = 0; k < g.size(); ++k) {
    g[k] = gain * static_cast<float>(k * k + k);
  }
  return g;
}

TEST(EvaluatePhotometric, ComparesWhatBothHave) {
  PhotometricFolder truth;
  truth.dir = "truth";
  truth.response = curve(1.0F);
  truth.vignette = ImageF32(4, 3);
  truth.vignette->fill(1.0F);
  truth.exposures = ExposureList{{0, 1'000'000'000, 2'000'000'000}, {10.0, 20.0, 5.0}, "times"};

  PhotometricFolder est;
  est.dir = "calib";
  est.response = curve(7.0F);
  // Stamps 0.2 ms off and one frame missing; exposures at half scale.
  est.exposures = ExposureList{{200'000, 2'000'200'000}, {5.0, 2.5}, "exposures"};
  auto r = evaluatePhotometric(est, truth, 1'000'000);
  ASSERT_TRUE(r) << r.error().message;
  ASSERT_TRUE(r->response);
  EXPECT_NEAR(r->response->rmse_pct, 0.0, 1e-4);
  EXPECT_FALSE(r->vignette_rmse_pct);
  EXPECT_THAT(r->vignette_unavailable, HasSubstr("calib"));
  ASSERT_TRUE(r->exposure) << r->exposure_unavailable;
  EXPECT_EQ(r->exposure->count, 2U);
  EXPECT_NEAR(r->exposure->scale, 2.0, 1e-12);
  EXPECT_NEAR(r->exposure->rmse_pct, 0.0, 1e-10);

  est.vignette = ImageF32(5, 3);
  est.vignette->fill(1.0F);
  auto mismatch = evaluatePhotometric(est, truth, 1'000'000);
  ASSERT_FALSE(mismatch);
  EXPECT_EQ(mismatch.error().kind, ErrorKind::Input);

  est.vignette = ImageF32(4, 3);
  est.vignette->fill(0.9F);
  auto v = evaluatePhotometric(est, truth, 1'000'000);
  ASSERT_TRUE(v);
  ASSERT_TRUE(v->vignette_rmse_pct);
  EXPECT_NEAR(*v->vignette_rmse_pct, 10.0, 1e-4);
}

}  // namespace
}  // namespace lumaslam::eval
