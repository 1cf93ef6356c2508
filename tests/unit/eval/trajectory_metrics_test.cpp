#include "eval/trajectory_metrics.h"

#include <cmath>
#include <numbers>
#include <vector>

#include <Eigen/Geometry>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "test_util.h"

namespace lumaslam::eval {
namespace {

using ::testing::HasSubstr;

constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kFrame = 40 * kMs;  // 25 Hz: 1 s is exactly 25 frames

double deg(double rad) {
  return rad * 180.0 / std::numbers::pi;
}

std::vector<IndexPair> identityPairs(std::size_t n) {
  std::vector<IndexPair> p;
  for (std::size_t i = 0; i < n; ++i) {
    p.push_back({i, i});
  }
  return p;
}

// n poses along x at `speed` m/s, yawing at `yaw_rate` rad/s, from `start`.
io::Trajectory line(int n, double speed, double yaw_rate = 0.0,
                    const Eigen::Vector3d& start = Eigen::Vector3d::Zero()) {
  io::Trajectory poses;
  for (int i = 0; i < n; ++i) {
    const double s = static_cast<double>(i) * 0.04;
    io::StampedPose p;
    p.t_ns = 5'000'000'000LL + i * kFrame;
    p.t = start + Eigen::Vector3d(speed * s, 0.0, 0.0);
    p.q = Eigen::Quaterniond(Eigen::AngleAxisd(yaw_rate * s, Eigen::Vector3d::UnitZ()));
    poses.push_back(p);
  }
  return poses;
}

TEST(ErrorStats, MatchesHandComputedValues) {
  const std::vector<double> even = {4.0, 1.0, 3.0, 2.0};
  const ErrorStats s = errorStats(even);
  EXPECT_EQ(s.count, 4U);
  EXPECT_DOUBLE_EQ(s.rmse, std::sqrt(7.5));
  EXPECT_DOUBLE_EQ(s.mean, 2.5);
  EXPECT_DOUBLE_EQ(s.median, 2.5);
  EXPECT_DOUBLE_EQ(s.min, 1.0);
  EXPECT_DOUBLE_EQ(s.max, 4.0);
  EXPECT_DOUBLE_EQ(s.std, std::sqrt(1.25));  // population std, as numpy
  const std::vector<double> odd = {3.0, 1.0, 2.0};
  EXPECT_DOUBLE_EQ(errorStats(odd).median, 2.0);
  EXPECT_EQ(errorStats({}).count, 0U);
}

TEST(Ate, KnownSim3IsRemovedOnlyBySim3Alignment) {
  const io::Trajectory gt = test::smoothTrajectory(600);
  const Sim3d S(2.5,
                Eigen::Matrix3d(Eigen::AngleAxisd(1.1, Eigen::Vector3d(0.3, 1, -0.2).normalized())),
                Eigen::Vector3d(10.0, -4.0, 2.0));
  const io::Trajectory est = test::transformed(gt, S);
  const auto pairs = identityPairs(gt.size());

  auto sim3 = computeAte(gt, est, pairs, AlignMode::Sim3);
  ASSERT_TRUE(sim3) << sim3.error().message;
  EXPECT_LT(sim3->stats.rmse, 1e-9);
  EXPECT_NEAR(sim3->T_gt_est.scale(), 1.0 / 2.5, 1e-12);

  auto se3 = computeAte(gt, est, pairs, AlignMode::Se3);
  ASSERT_TRUE(se3);
  EXPECT_GT(se3->stats.rmse, 1.0);  // the scale error of a ~4 m trajectory cannot be rotated away
  auto none = computeAte(gt, est, pairs, AlignMode::None);
  ASSERT_TRUE(none);
  EXPECT_GT(none->stats.rmse, 5.0);
  EXPECT_GT(none->stats.rmse, se3->stats.rmse);
}

TEST(Ate, ConstantOffsetWithoutAlignmentIsExactlyTheOffset) {
  const io::Trajectory gt = test::smoothTrajectory(300);
  io::Trajectory est = gt;
  for (auto& p : est) {
    p.t += Eigen::Vector3d(0.06, 0.0, 0.08);  // |offset| = 0.1 m
  }
  auto none = computeAte(gt, est, identityPairs(gt.size()), AlignMode::None);
  ASSERT_TRUE(none);
  EXPECT_NEAR(none->stats.rmse, 0.1, 1e-12);
  EXPECT_NEAR(none->stats.mean, 0.1, 1e-12);
  EXPECT_NEAR(none->stats.median, 0.1, 1e-12);
  EXPECT_NEAR(none->stats.min, 0.1, 1e-12);
  EXPECT_NEAR(none->stats.max, 0.1, 1e-12);
  EXPECT_NEAR(none->stats.std, 0.0, 1e-12);
  ASSERT_EQ(none->errors.size(), gt.size());
  // A translation is what SE(3) alignment removes.
  auto se3 = computeAte(gt, est, identityPairs(gt.size()), AlignMode::Se3);
  ASSERT_TRUE(se3);
  EXPECT_LT(se3->stats.rmse, 1e-9);
}

TEST(Ate, RelativeToPathLength) {
  const io::Trajectory gt = line(251, 1.0);  // 10 m in 10 s
  io::Trajectory est = gt;
  for (auto& p : est) {
    p.t.y() += 0.1;
  }
  auto r = computeAte(gt, est, identityPairs(gt.size()), AlignMode::None);
  ASSERT_TRUE(r);
  EXPECT_NEAR(r->gt_path_length, 10.0, 1e-9);
  ASSERT_TRUE(r->rmse_rel_path_pct);
  EXPECT_NEAR(*r->rmse_rel_path_pct, 1.0, 1e-9);

  const io::Trajectory still = line(10, 0.0);
  auto s = computeAte(still, still, identityPairs(still.size()), AlignMode::None);
  ASSERT_TRUE(s);
  EXPECT_FALSE(s->rmse_rel_path_pct);  // no path: not a number we could honestly give
}

TEST(Ate, NeedsPairs) {
  const io::Trajectory gt = test::smoothTrajectory(10);
  auto r = computeAte(gt, gt, {}, AlignMode::None);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::Input);
}

TEST(TrackedFraction, CountsAssociatedAndInRangeFrames) {
  const io::Trajectory gt = test::smoothTrajectory(100);
  io::Trajectory est;
  for (std::size_t i = 0; i < gt.size(); i += 2) {
    est.push_back(gt[i]);
  }
  for (int k = 1; k <= 5; ++k) {  // beyond the end of the GT
    io::StampedPose p = gt.back();
    p.t_ns += k * kFrame;
    est.push_back(p);
  }
  const auto pairs = associate(gt, est, kMs);
  const TrackedFraction f = trackedFraction(gt, est, pairs.size());
  EXPECT_DOUBLE_EQ(f.associated, 0.5);
  EXPECT_EQ(f.est_in_gt_range, 50U);
  EXPECT_DOUBLE_EQ(f.in_gt_range, 0.5);
}

// ---- RPE ---------------------------------------------------------------------------------------

TEST(Rpe, KnownTranslationErrorPerSecond) {
  const io::Trajectory gt = line(251, 1.0);
  const io::Trajectory est = line(251, 1.1);  // 0.1 m too far every second
  auto r = computeRpe(gt, est, {});
  ASSERT_TRUE(r) << r.error().message;
  // Pairs (i, i + 25) except where i + 25 would be the last pose or beyond: 251 - 26.
  EXPECT_EQ(r->candidate_pairs, 225U);
  EXPECT_EQ(r->trans.count, 225U);
  EXPECT_NEAR(r->trans.rmse, 0.1, 1e-9);
  EXPECT_NEAR(r->trans.max, 0.1, 1e-9);
  EXPECT_NEAR(r->trans.mean, 0.1, 1e-9);
  EXPECT_LT(r->rot_deg.rmse, 1e-5);
  EXPECT_NEAR(r->gt_max_time_difference_s, 0.08, 1e-12);
}

TEST(Rpe, KnownRotationErrorPerSecond) {
  const double rate = 10.0 * std::numbers::pi / 180.0;  // 10 deg/s
  const Eigen::Vector3d at(1.0, 2.0, 3.0);
  const io::Trajectory gt = line(251, 0.0, rate, at);
  const io::Trajectory est = line(251, 0.0, rate * 1.05, at);  // 0.5 deg/s too fast
  auto r = computeRpe(gt, est, {});
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->trans.count, 225U);
  EXPECT_NEAR(r->rot_deg.rmse, 0.5, 1e-6);
  EXPECT_NEAR(r->rot_deg.max, 0.5, 1e-6);
  EXPECT_LT(r->trans.rmse, 1e-12);
}

TEST(Rpe, FramesAndMetresUnits) {
  const io::Trajectory gt = line(251, 1.0);
  const io::Trajectory est = line(251, 1.1);
  RpeOptions frames;
  frames.unit = RpeUnit::Frames;
  frames.delta = 25;
  auto f = computeRpe(gt, est, frames);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->trans.count, 225U);
  EXPECT_NEAR(f->trans.rmse, 0.1, 1e-9);

  RpeOptions metres;  // distance travelled along the estimate: 1.1 m is 25 frames
  metres.unit = RpeUnit::Metres;
  metres.delta = 1.1;
  auto m = computeRpe(gt, est, metres);
  ASSERT_TRUE(m);
  EXPECT_EQ(m->trans.count, 225U);
  EXPECT_NEAR(m->trans.rmse, 0.1, 1e-9);

  frames.delta = 50;  // 2 s: twice the error
  auto f2 = computeRpe(gt, est, frames);
  ASSERT_TRUE(f2);
  EXPECT_EQ(f2->trans.count, 200U);
  EXPECT_NEAR(f2->trans.rmse, 0.2, 1e-9);
}

TEST(Rpe, IsInvariantToARigidTransformOfTheEstimate) {
  const io::Trajectory gt = test::smoothTrajectory(400);
  const Sim3d rigid(1.0,
                    Eigen::Matrix3d(Eigen::AngleAxisd(0.9, Eigen::Vector3d(1, 1, 0).normalized())),
                    Eigen::Vector3d(4, 5, 6));
  auto r = computeRpe(gt, test::transformed(gt, rigid), {});
  ASSERT_TRUE(r);
  EXPECT_LT(r->trans.max, 1e-9);
  EXPECT_LT(r->rot_deg.max, 1e-5);
}

TEST(Rpe, EstimateScaleMultipliesRelativeTranslations) {
  const io::Trajectory gt = line(251, 1.0);
  const io::Trajectory est = line(251, 2.2);
  RpeOptions o;
  o.est_scale = 0.5;
  auto r = computeRpe(gt, est, o);
  ASSERT_TRUE(r);
  EXPECT_NEAR(r->trans.rmse, 0.1, 1e-9);
}

TEST(Rpe, PairsWithoutNearbyGroundTruthAreSkipped) {
  const io::Trajectory full = line(251, 1.0);
  io::Trajectory gt;
  for (const auto& p : full) {
    const std::int64_t rel = p.t_ns - full.front().t_ns;
    if (rel <= 4'000 * kMs || rel >= 6'000 * kMs) {  // a 2 s hole in the GT
      gt.push_back(p);
    }
  }
  const io::Trajectory est = line(251, 1.1);
  auto r = computeRpe(gt, est, {});
  ASSERT_TRUE(r) << r.error().message;
  // Median GT interval 40 ms, so a GT pose more than 80 ms away is a gap: estimate frames
  // 103..147 (4.12..5.88 s) have none, which removes every pair (i, i+25) touching them:
  // i in 78..147, 70 of the 225.
  EXPECT_EQ(r->candidate_pairs, 225U);
  EXPECT_EQ(r->trans.count, 155U);
  // No interpolation (as the script): frames 101, 102 take the GT pose at 4.00 s (40/80 ms
  // early), frames 148, 149 the one at 6.00 s (80/40 ms late). Error = 0.1 + dt_j - dt_i with
  // dt = t_est - t_gt: pairs i = 76, 149 give 0.14, i = 77, 148 give 0.18, the other 151 give 0.1.
  const double expected = std::sqrt((151 * 0.01 + 2 * 0.14 * 0.14 + 2 * 0.18 * 0.18) / 155.0);
  EXPECT_NEAR(r->trans.rmse, expected, 1e-9);
  EXPECT_NEAR(r->trans.max, 0.18, 1e-9);
  EXPECT_NEAR(r->trans.median, 0.1, 1e-9);
}

TEST(Rpe, Errors) {
  const io::Trajectory gt = line(50, 1.0);
  auto r = computeRpe(gt, line(1, 1.0), {});
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::Input);
  RpeOptions bad;
  bad.delta = 0.0;
  r = computeRpe(gt, gt, bad);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::Usage);
  // A delta longer than the trajectory leaves no pair.
  RpeOptions long_delta;
  long_delta.delta = 100.0;
  r = computeRpe(gt, gt, long_delta);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::Input);
}

TEST(RpeUnit, ParsesAndPrints) {
  for (const RpeUnit u : {RpeUnit::Seconds, RpeUnit::Metres, RpeUnit::Frames}) {
    EXPECT_EQ(parseRpeUnit(toString(u)), u);
  }
  EXPECT_FALSE(parseRpeUnit("f"));
}

// ---- TUM monoVO drift --------------------------------------------------------------------------

// The estimate = GT rotated (yaw about the world origin) and scaled by amounts that are 0/1 over
// the first 10 s, grow linearly until 10 s before the end, and stay at their end values there.
io::Trajectory drifted(const io::Trajectory& gt, double end_yaw, double end_scale) {
  io::Trajectory est = gt;
  const double span = static_cast<double>(gt.back().t_ns - gt.front().t_ns) * 1e-9;
  for (auto& p : est) {
    const double s = static_cast<double>(p.t_ns - gt.front().t_ns) * 1e-9;
    const double a = std::clamp((s - 10.0) / (span - 20.0), 0.0, 1.0);
    const Eigen::AngleAxisd yaw(a * end_yaw, Eigen::Vector3d::UnitZ());
    p.t = (1.0 + a * (end_scale - 1.0)) * (yaw * p.t);
    p.q = (Eigen::Quaterniond(yaw) * p.q).normalized();
  }
  return est;
}

TEST(MonoVoDrift, LinearlyGrowingYawGivesTheEndRotation) {
  const io::Trajectory gt = test::smoothTrajectory(1500);  // 60 s
  const double end_yaw = 0.2;                              // 11.46 deg
  const io::Trajectory est = drifted(gt, end_yaw, 1.0);
  auto r = computeMonoVoDrift(gt, est, identityPairs(gt.size()), {});
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_DOUBLE_EQ(r->segment_s, 10.0);
  EXPECT_EQ(r->start_pairs, 251U);  // 0..10 s inclusive at 25 Hz
  EXPECT_EQ(r->end_pairs, 251U);
  EXPECT_NEAR(r->e_r_deg, deg(end_yaw), 1e-7);
  EXPECT_NEAR(r->e_s, 1.0, 1e-9);
  EXPECT_LT(r->e_t, 1e-9);  // a rotation about the origin has no translation
  EXPECT_LT(r->rmse_start, 1e-9);
  EXPECT_LT(r->rmse_end, 1e-9);
  // e_align by its definition, on every estimate position: T_s = I, T_e = Rz(-end_yaw).
  const Eigen::AngleAxisd back(-end_yaw, Eigen::Vector3d::UnitZ());
  double sq = 0.0;
  for (const auto& p : est) {
    sq += (p.t - back * p.t).squaredNorm();
  }
  EXPECT_NEAR(r->e_align, std::sqrt(sq / static_cast<double>(est.size())), 1e-9);
  EXPECT_GT(r->e_align, 0.05);
}

TEST(MonoVoDrift, ScaleDriftAndInvarianceToTheEstimateFrame) {
  const io::Trajectory gt = test::smoothTrajectory(1500);
  const io::Trajectory est = drifted(gt, 0.1, 1.5);
  // The estimate lives in its own frame with its own scale: the drift must not care.
  const Sim3d S(0.3, Eigen::Matrix3d(Eigen::AngleAxisd(2.0, Eigen::Vector3d(1, 2, 3).normalized())),
                Eigen::Vector3d(7, -3, 1));
  auto r = computeMonoVoDrift(gt, test::transformed(est, S), identityPairs(gt.size()), {});
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_NEAR(r->e_s, 1.5, 1e-9);
  EXPECT_NEAR(r->T_drift.scale(), 1.0 / 1.5, 1e-9);  // T_e maps the bigger end back down
  EXPECT_NEAR(r->e_r_deg, deg(0.1), 1e-7);
  EXPECT_LT(r->e_t, 1e-8);
}

TEST(MonoVoDrift, NoDriftIsZero) {
  const io::Trajectory gt = test::smoothTrajectory(800);
  const Sim3d S(3.0, Eigen::Matrix3d(Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitX())),
                Eigen::Vector3d(1, 1, 1));
  auto r = computeMonoVoDrift(gt, test::transformed(gt, S), identityPairs(gt.size()), {});
  ASSERT_TRUE(r);
  EXPECT_LT(r->e_align, 1e-9);
  EXPECT_LT(r->e_r_deg, 1e-6);
  EXPECT_NEAR(r->e_s, 1.0, 1e-12);
}

TEST(MonoVoDrift, SegmentIsCappedToAQuarterAndNeedsPosesInBoth) {
  const io::Trajectory gt = test::smoothTrajectory(501);  // 20 s
  auto r = computeMonoVoDrift(gt, gt, identityPairs(gt.size()), {});
  ASSERT_TRUE(r);
  EXPECT_DOUBLE_EQ(r->segment_s, 5.0);
  EXPECT_EQ(r->start_pairs, 126U);

  // An estimate that stops half way has nothing in the end segment.
  io::Trajectory half(gt.begin(), gt.begin() + 250);
  const auto pairs = associate(gt, half, kMs);
  auto h = computeMonoVoDrift(gt, half, pairs, {});
  ASSERT_FALSE(h);
  EXPECT_EQ(h.error().kind, ErrorKind::Input);
  EXPECT_THAT(h.error().message, HasSubstr("at least 3"));

  // A straight line leaves the rotation about it undetermined: no drift figure, and why.
  const io::Trajectory straight = line(1000, 1.0);
  auto c = computeMonoVoDrift(straight, straight, identityPairs(straight.size()), {});
  ASSERT_FALSE(c);
  EXPECT_EQ(c.error().kind, ErrorKind::Input);
  EXPECT_THAT(c.error().message, HasSubstr("straight line"));

  MonoVoOptions bad;
  bad.segment_s = -1.0;
  auto b = computeMonoVoDrift(gt, gt, identityPairs(gt.size()), bad);
  ASSERT_FALSE(b);
  EXPECT_EQ(b.error().kind, ErrorKind::Usage);
}

}  // namespace
}  // namespace lumaslam::eval
