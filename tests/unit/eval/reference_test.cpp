// The figures reference tools give on real trajectories (../shared/data/README.md), reproduced
// to 4 significant digits: TUM RGB-D's evaluate_ate.py / evaluate_rpe.py on freiburg1_xyz and
// evo's APE on KITTI 00.
#include <cmath>

#include <gtest/gtest.h>

#include "eval/inputs.h"
#include "eval/report.h"
#include "test_util.h"

namespace lumaslam::eval {
namespace {

const std::string kDir = test::sharedData("trajectories");

// |value - reference| below half a unit of the reference's 4th significant digit.
void expectFourDigits(double value, double reference, const char* what) {
  const double unit = std::pow(10.0, std::floor(std::log10(std::abs(reference))) - 3);
  EXPECT_LT(std::abs(value - reference), 0.5 * unit)
      << what << ": " << value << " vs reference " << reference;
}

LoadedTrajectory load(const std::string& path, const std::string& times = {}) {
  auto t = loadTrajectory(path, times);
  EXPECT_TRUE(t) << t.error().message;
  return t ? std::move(*t) : LoadedTrajectory{};
}

TEST(Reference, Freiburg1XyzAteAndRpeAsTumTools) {
  const std::string gt_path = kDir + "/freiburg1_xyz-groundtruth.txt";
  const std::string est_path = kDir + "/freiburg1_xyz-rgbdslam.txt";
  LUMASLAM_REQUIRE_SHARED_FILE(gt_path);
  LUMASLAM_REQUIRE_SHARED_FILE(est_path);
  const LoadedTrajectory gt = load(gt_path);
  const LoadedTrajectory est = load(est_path);
  EXPECT_EQ(defaultMaxDtSeconds(gt), 0.02);  // a TUM file, not a monoVO folder

  EvalOptions o;  // se3, 20 ms, RPE 1 s: evaluate_ate.py and evaluate_rpe.py --fixed_delta
  auto r = evaluateTrajectories(gt.poses, est.poses, o);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->pairs.size(), 786U);
  expectFourDigits(r->ate.stats.rmse, 0.013473, "ATE rmse");
  expectFourDigits(r->ate.stats.mean, 0.012029, "ATE mean");
  expectFourDigits(r->ate.stats.max, 0.034727, "ATE max");
  ASSERT_TRUE(r->rpe) << r->rpe_unavailable;
  expectFourDigits(r->rpe->trans.rmse, 0.021217, "RPE trans rmse");
  expectFourDigits(r->rpe->rot_deg.rmse, 0.934480, "RPE rot rmse");
  std::printf(
      "freiburg1_xyz: pairs %zu ATE rmse %.6f mean %.6f max %.6f; RPE(1 s) %zu pairs "
      "trans rmse %.6f rot rmse %.6f deg\n",
      r->pairs.size(), r->ate.stats.rmse, r->ate.stats.mean, r->ate.stats.max, r->rpe->trans.count,
      r->rpe->trans.rmse, r->rpe->rot_deg.rmse);
}

TEST(Reference, Kitti00ApeAsEvo) {
  const std::string gt_path = kDir + "/KITTI_00_gt.txt";
  const std::string est_path = kDir + "/KITTI_00_ORB.txt";
  const std::string times = kDir + "/KITTI_00_gt_times.txt";
  LUMASLAM_REQUIRE_SHARED_FILE(gt_path);
  LUMASLAM_REQUIRE_SHARED_FILE(est_path);
  LUMASLAM_REQUIRE_SHARED_FILE(times);
  EvalOptions o;  // SE(3) Umeyama
  // With the times file on both, and without any (t = index s): both pair pose i with pose i.
  for (const bool with_times : {true, false}) {
    const LoadedTrajectory gt = load(gt_path, with_times ? times : "");
    const LoadedTrajectory est = load(est_path, with_times ? times : "");
    ASSERT_EQ(gt.format, TrajectoryFormat::Kitti);
    auto r = evaluateTrajectories(gt.poses, est.poses, o);
    ASSERT_TRUE(r) << r.error().message;
    EXPECT_EQ(r->pairs.size(), 4541U);
    expectFourDigits(r->ate.stats.rmse, 1.30345, "APE rmse");
    expectFourDigits(r->ate.stats.mean, 1.15700, "APE mean");
    expectFourDigits(r->ate.stats.max, 3.58795, "APE max");
    std::printf("KITTI 00 (%s): pairs %zu APE rmse %.6f mean %.6f max %.6f\n",
                with_times ? "times file" : "index", r->pairs.size(), r->ate.stats.rmse,
                r->ate.stats.mean, r->ate.stats.max);
  }
}

TEST(Reference, MonocularOrbKeyframesNeedSim3) {
  const std::string gt_path = kDir + "/freiburg1_xyz-groundtruth.txt";
  const std::string est_path = kDir + "/freiburg1_xyz-ORB_kf_mono.txt";
  LUMASLAM_REQUIRE_SHARED_FILE(gt_path);
  LUMASLAM_REQUIRE_SHARED_FILE(est_path);
  const LoadedTrajectory gt = load(gt_path);
  const LoadedTrajectory est = load(est_path);
  EvalOptions o;
  o.align = AlignMode::Se3;
  auto se3 = evaluateTrajectories(gt.poses, est.poses, o);
  o.align = AlignMode::Sim3;
  auto sim3 = evaluateTrajectories(gt.poses, est.poses, o);
  ASSERT_TRUE(se3) << se3.error().message;
  ASSERT_TRUE(sim3) << sim3.error().message;
  EXPECT_EQ(se3->pairs.size(), sim3->pairs.size());
  EXPECT_GE(sim3->pairs.size(), 25U);
  // The keyframe map has its own scale (here ~10 % off metric): only Sim(3) can undo it, and
  // doing so leaves under a centimetre, well under half of what a rigid alignment leaves.
  EXPECT_GT(se3->ate.stats.rmse, 2.0 * sim3->ate.stats.rmse);
  EXPECT_LT(sim3->ate.stats.rmse, 0.012);
  EXPECT_GT(std::abs(std::log(sim3->ate.T_gt_est.scale())), std::log(1.05));
  std::printf("ORB mono keyframes: %zu pairs, ATE se3 %.6f m, sim3 %.6f m (scale %.4f)\n",
              sim3->pairs.size(), se3->ate.stats.rmse, sim3->ate.stats.rmse,
              sim3->ate.T_gt_est.scale());
}

}  // namespace
}  // namespace lumaslam::eval
