// Two-view initialisation (slam/direct/two_view.h) on synthetic correspondences: a 3D cloud and
// a plane seen from two poses (translation a few % of the depth, rotation a few degrees), with
// 0.5 px noise and 20 % outliers. The pose, the inlier classification and the triangulated points
// must match the truth; a pure rotation, a camera at rest and too few correspondences must be
// refused; the same seed must give the same bits. The building blocks (8-point, DLT,
// decompositions, triangulation) are checked on exact data. The synthetic data comes from our own
// generator (splitmix64 + Box-Muller), so it is the same on every platform; the bounds leave
// margins (no assertion on one knife-edge floating point outcome, the test runs under qemu too).
#include "slam/direct/two_view.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <numbers>
#include <optional>
#include <span>
#include <vector>

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <gtest/gtest.h>

namespace lumaslam::direct {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector2d;
using Eigen::Vector3d;

constexpr double kFocal = 500.0;
constexpr double kWidth = 640.0;
constexpr double kHeight = 480.0;
constexpr double kDeg = std::numbers::pi / 180.0;

class TestRng {
 public:
  explicit TestRng(std::uint64_t seed) : state_(seed) {}
  std::uint64_t next() {
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30U)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27U)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31U);
  }
  double uniform(double lo, double hi) {
    const double u = static_cast<double>(next() >> 11U) * 0x1.0p-53;
    return lo + (hi - lo) * u;
  }
  double gaussian() {  // Box-Muller
    const double u1 = uniform(1e-12, 1.0);
    const double u2 = uniform(0.0, 1.0);
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  }

 private:
  std::uint64_t state_;
};

struct Scene {
  std::vector<Vector2d> x1;
  std::vector<Vector2d> x2;
  std::vector<Vector3d> points_1;  // truth, camera 1
  std::vector<std::uint8_t> outlier;
  SE3d T_2_1;
};

struct SceneSpec {
  bool planar = false;
  int n = 400;
  double outlier_fraction = 0.2;
  double noise_px = 0.5;
};

bool inImage(const Vector3d& p) {
  if (!(p.z() > 0.1)) {
    return false;
  }
  const double u = kFocal * p.x() / p.z() + 0.5 * kWidth;
  const double v = kFocal * p.y() / p.z() + 0.5 * kHeight;
  return u >= 0.0 && u < kWidth && v >= 0.0 && v < kHeight;
}

Vector2d randomImagePoint(TestRng& rng) {
  return {(rng.uniform(0.0, kWidth) - 0.5 * kWidth) / kFocal,
          (rng.uniform(0.0, kHeight) - 0.5 * kHeight) / kFocal};
}

// Points visible in both cameras: a cloud of depths 2..6 or the plane n^T X = 4 with n tilted by
// about 13 degrees from the optical axis.
Scene makeScene(const SE3d& T_2_1, const SceneSpec& spec, std::uint64_t seed) {
  TestRng rng(seed);
  Scene scene;
  scene.T_2_1 = T_2_1;
  const Vector3d normal = Vector3d(0.1, -0.2, 1.0).normalized();
  const double sigma = spec.noise_px / kFocal;
  while (static_cast<int>(scene.x1.size()) < spec.n) {
    const Vector2d m = randomImagePoint(rng);
    const Vector3d ray(m.x(), m.y(), 1.0);
    const double depth = spec.planar ? 4.0 / normal.dot(ray) : rng.uniform(2.0, 6.0);
    const Vector3d p1 = depth * ray;
    const Vector3d p2 = T_2_1 * p1;
    if (!inImage(p2)) {
      continue;
    }
    const bool outlier = rng.uniform(0.0, 1.0) < spec.outlier_fraction;
    Vector2d x1 = m + sigma * Vector2d(rng.gaussian(), rng.gaussian());
    Vector2d x2 = p2.head<2>() / p2.z() + sigma * Vector2d(rng.gaussian(), rng.gaussian());
    if (outlier) {
      x2 = randomImagePoint(rng);
    }
    scene.x1.push_back(x1);
    scene.x2.push_back(x2);
    scene.points_1.push_back(p1);
    scene.outlier.push_back(outlier ? 1 : 0);
  }
  return scene;
}

SE3d motion(double angle_deg, const Vector3d& axis, const Vector3d& t) {
  return {Eigen::AngleAxisd(angle_deg * kDeg, axis.normalized()).toRotationMatrix(), t};
}

double rotationErrorDeg(const SE3d& a, const SE3d& b) {
  const Matrix3d R_delta = a.rotationMatrix().transpose() * b.rotationMatrix();
  return std::acos(std::clamp(0.5 * (R_delta.trace() - 1.0), -1.0, 1.0)) / kDeg;
}

double translationErrorDeg(const SE3d& a, const SE3d& b) {
  const double c = a.translation().normalized().dot(b.translation().normalized());
  return std::acos(std::clamp(c, -1.0, 1.0)) / kDeg;
}

struct Figures {
  double rot_deg = 0.0;
  double trans_deg = 0.0;
  double agreement = 0.0;         // inlier flag == truth (not an outlier)
  double median_point_err = 0.0;  // relative, good true inliers, after scaling by |t|
  double p90_point_err = 0.0;
};

Figures figures(const Scene& scene, const TwoViewResult& r) {
  Figures f;
  f.rot_deg = rotationErrorDeg(r.T_2_1, scene.T_2_1);
  f.trans_deg = translationErrorDeg(r.T_2_1, scene.T_2_1);
  const double scale = scene.T_2_1.translation().norm();
  int agree = 0;
  std::vector<double> errors;
  for (std::size_t i = 0; i < scene.x1.size(); ++i) {
    agree += (r.inlier[i] != 0) == (scene.outlier[i] == 0) ? 1 : 0;
    if (r.inlier[i] != 0 && scene.outlier[i] == 0) {
      errors.push_back((scale * r.points_1[i] - scene.points_1[i]).norm() /
                       scene.points_1[i].norm());
    }
  }
  f.agreement = static_cast<double>(agree) / static_cast<double>(scene.x1.size());
  std::sort(errors.begin(), errors.end());
  if (!errors.empty()) {
    f.median_point_err = errors[errors.size() / 2];
    f.p90_point_err = errors[errors.size() * 9 / 10];
  }
  return f;
}

TwoViewResult run(const Scene& scene, const TwoViewConfig& config = {}) {
  return estimateTwoView(scene.x1, scene.x2, kFocal, config);
}

// The motions used below: ~4.5 % of the median depth (4.5) sideways and forward, 3-4 degrees.
SE3d cloudMotion() {
  return motion(3.0, {0.3, 1.0, 0.2}, {0.2, 0.03, 0.05});
}
SE3d planeMotion() {
  return motion(4.0, {-0.5, 0.2, 1.0}, {-0.15, 0.12, 0.04});
}

// ---------------------------------------------------------------------------------------------
// Building blocks on exact data.

TEST(TwoViewBlocks, EightPointSatisfiesTheEpipolarConstraint) {
  const Scene scene =
      makeScene(cloudMotion(), {.n = 60, .outlier_fraction = 0.0, .noise_px = 0.0}, 7);
  for (const std::size_t used : {std::size_t{8}, std::size_t{60}}) {
    const std::span<const Vector2d> x1(scene.x1.data(), used);
    const std::span<const Vector2d> x2(scene.x2.data(), used);
    const std::optional<Matrix3d> E = essentialEightPoint(x1, x2);
    ASSERT_TRUE(E.has_value()) << used;
    double worst = 0.0;
    for (std::size_t i = 0; i < scene.x1.size(); ++i) {  // also the points not in the fit
      const Vector3d p1(scene.x1[i].x(), scene.x1[i].y(), 1.0);
      const Vector3d p2(scene.x2[i].x(), scene.x2[i].y(), 1.0);
      worst = std::max(worst, std::abs(p2.dot(*E * p1)));
    }
    EXPECT_LT(worst, 1e-9) << used;
    const Eigen::Vector3d sigma = Eigen::JacobiSVD<Matrix3d>(*E).singularValues();
    EXPECT_NEAR(sigma(0), 1.0, 1e-9);
    EXPECT_NEAR(sigma(1), 1.0, 1e-9);
    EXPECT_NEAR(sigma(2), 0.0, 1e-9);
    // One of the four motions is the truth.
    double best = 1e9;
    for (const SE3d& T : decomposeEssential(*E)) {
      best = std::min(best, rotationErrorDeg(T, scene.T_2_1) + translationErrorDeg(T, scene.T_2_1));
    }
    EXPECT_LT(best, 1e-4) << used;  // degrees; acos near 1 limits the resolution
  }
  EXPECT_FALSE(essentialEightPoint(std::span(scene.x1.data(), 7), std::span(scene.x2.data(), 7)));
}

TEST(TwoViewBlocks, HomographyDltAndDecompositionOnAPlane) {
  const Scene scene = makeScene(
      planeMotion(), {.planar = true, .n = 40, .outlier_fraction = 0.0, .noise_px = 0.0}, 8);
  for (const std::size_t used : {std::size_t{4}, std::size_t{40}}) {
    const std::optional<Matrix3d> H =
        homographyDlt(std::span(scene.x1.data(), used), std::span(scene.x2.data(), used));
    ASSERT_TRUE(H.has_value()) << used;
    double worst = 0.0;
    for (std::size_t i = 0; i < scene.x1.size(); ++i) {
      const Vector3d p = *H * Vector3d(scene.x1[i].x(), scene.x1[i].y(), 1.0);
      worst = std::max(worst, (p.head<2>() / p.z() - scene.x2[i]).norm());
    }
    EXPECT_LT(worst, 1e-9) << used;
    std::array<SE3d, 8> motions;
    const int count = decomposeHomography(*H, motions);
    ASSERT_EQ(count, 8);
    double best = 1e9;
    for (int c = 0; c < count; ++c) {
      const SE3d& T = motions[static_cast<std::size_t>(c)];
      best = std::min(best, rotationErrorDeg(T, scene.T_2_1) + translationErrorDeg(T, scene.T_2_1));
    }
    EXPECT_LT(best, 1e-4) << used;  // degrees; acos near 1 limits the resolution
  }
  // A rotation-only homography has no translation to decompose.
  std::array<SE3d, 8> motions;
  EXPECT_EQ(decomposeHomography(planeMotion().rotationMatrix(), motions), 0);
}

TEST(TwoViewBlocks, TriangulationIsExactOnExactData) {
  const SE3d T = cloudMotion();
  const Vector3d p(0.4, -0.3, 4.0);
  const Vector3d q = T * p;
  const std::optional<Vector3d> r = triangulateDlt(T, p.head<2>() / p.z(), q.head<2>() / q.z());
  ASSERT_TRUE(r.has_value());
  EXPECT_LT((*r - p).norm(), 1e-9);
}

// ---------------------------------------------------------------------------------------------
// The estimator.

TEST(TwoView, CloudRecoversThePoseInliersAndPoints) {
  for (const std::uint64_t seed : {1U, 2U, 3U}) {
    const Scene scene = makeScene(cloudMotion(), {}, seed);
    const TwoViewResult r = run(scene);
    ASSERT_TRUE(r.ok) << "seed " << seed << ": " << r.reason;
    EXPECT_EQ(r.model, TwoViewModel::Essential);
    EXPECT_STREQ(r.reason, "");
    EXPECT_NEAR(r.T_2_1.translation().norm(), 1.0, 1e-9);
    const Figures f = figures(scene, r);
    std::printf(
        "cloud seed %d: rot %.3f deg, trans %.3f deg, agreement %.3f, point err median %.4f"
        " p90 %.4f, inliers %d/%d, parallax %.2f deg, S_H/(S_H+S_E) %.3f\n",
        static_cast<int>(seed), f.rot_deg, f.trans_deg, f.agreement, f.median_point_err,
        f.p90_point_err, r.inliers, r.model_inliers, r.median_parallax_deg,
        r.score_homography / (r.score_homography + r.score_essential));
    EXPECT_LT(f.rot_deg, 0.5) << seed;
    EXPECT_LT(f.trans_deg, 2.0) << seed;
    EXPECT_GE(f.agreement, 0.9) << seed;
    EXPECT_LT(f.median_point_err, 0.05) << seed;  // 0.5 px at 15-50 px of disparity
    EXPECT_LT(f.p90_point_err, 0.10) << seed;
    EXPECT_GT(r.median_parallax_deg, 1.0) << seed;
    // Flags and points agree.
    int flagged = 0;
    for (std::size_t i = 0; i < scene.x1.size(); ++i) {
      EXPECT_EQ(r.inlier[i] != 0, r.points_1[i].allFinite()) << i;
      flagged += r.inlier[i];
    }
    EXPECT_EQ(flagged, r.inliers);
  }
}

TEST(TwoView, PlanePicksTheHomographyAndRecoversThePose) {
  for (const std::uint64_t seed : {11U, 12U, 13U}) {
    const Scene scene = makeScene(planeMotion(), {.planar = true}, seed);
    const TwoViewResult r = run(scene);
    ASSERT_TRUE(r.ok) << "seed " << seed << ": " << r.reason << " (model "
                      << static_cast<int>(r.model) << ", S_H " << r.score_homography << ", S_E "
                      << r.score_essential << ", good " << r.best_good << ", runner-up "
                      << r.second_good << ")";
    EXPECT_EQ(r.model, TwoViewModel::Homography);
    const Figures f = figures(scene, r);
    std::printf(
        "plane seed %d: rot %.3f deg, trans %.3f deg, agreement %.3f, point err median %.4f"
        " p90 %.4f, inliers %d/%d, parallax %.2f deg, S_H/(S_H+S_E) %.3f, good %d vs %d\n",
        static_cast<int>(seed), f.rot_deg, f.trans_deg, f.agreement, f.median_point_err,
        f.p90_point_err, r.inliers, r.model_inliers, r.median_parallax_deg,
        r.score_homography / (r.score_homography + r.score_essential), r.best_good, r.second_good);
    EXPECT_LT(f.rot_deg, 0.5) << seed;
    EXPECT_LT(f.trans_deg, 2.0) << seed;
    EXPECT_GE(f.agreement, 0.9) << seed;
    EXPECT_LT(f.median_point_err, 0.05) << seed;
    EXPECT_LT(f.p90_point_err, 0.10) << seed;
  }
}

TEST(TwoView, PureRotationIsRefused) {
  for (const bool planar : {false, true}) {
    const Scene scene = makeScene(motion(4.0, {0.2, 1.0, -0.1}, Vector3d::Zero()),
                                  {.planar = planar}, planar ? 21U : 22U);
    const TwoViewResult r = run(scene);
    std::printf("pure rotation, %s: %s, model %d, median parallax %.3f deg, S_H/(S_H+S_E) %.3f\n",
                planar ? "plane" : "cloud", r.reason, static_cast<int>(r.model),
                r.median_parallax_deg,
                r.score_homography / (r.score_homography + r.score_essential));
    EXPECT_FALSE(r.ok) << planar;
    EXPECT_STREQ(r.reason, "no parallax") << planar;
    EXPECT_TRUE(std::all_of(r.inlier.begin(), r.inlier.end(), [](auto v) { return v == 0; }));
  }
}

TEST(TwoView, CameraAtRestIsRefused) {
  const Scene scene = makeScene(SE3d(), {}, 31);
  const TwoViewResult r = run(scene);
  std::printf("at rest: %s, model %d, median parallax %.3f deg\n", r.reason,
              static_cast<int>(r.model), r.median_parallax_deg);
  EXPECT_FALSE(r.ok);
  EXPECT_STREQ(r.reason, "no parallax");
}

TEST(TwoView, TooLittleTranslationIsRefused) {
  // 0.5 % of the depth: ~0.3 degrees of parallax, below min_parallax_deg = 1.
  const Scene scene = makeScene(motion(3.0, {0.3, 1.0, 0.2}, {0.02, 0.003, 0.005}), {}, 41);
  const TwoViewResult r = run(scene);
  std::printf("0.5 %% baseline: %s, model %d, median parallax %.3f deg\n", r.reason,
              static_cast<int>(r.model), r.median_parallax_deg);
  EXPECT_FALSE(r.ok);
  EXPECT_STREQ(r.reason, "no parallax");
  EXPECT_LT(r.median_parallax_deg, 1.0);
}

TEST(TwoView, TooFewCorrespondencesAreRefused) {
  const Scene scene = makeScene(cloudMotion(), {.n = 39}, 51);  // min_inliers = 40
  TwoViewResult r = run(scene);
  EXPECT_FALSE(r.ok);
  EXPECT_STREQ(r.reason, "too few correspondences");
  EXPECT_EQ(r.inlier.size(), scene.x1.size());
  TwoViewConfig config;
  config.min_inliers = 0;  // the 8-point still needs 8
  r = estimateTwoView(std::span(scene.x1.data(), 7), std::span(scene.x2.data(), 7), kFocal, config);
  EXPECT_FALSE(r.ok);
  EXPECT_STREQ(r.reason, "too few correspondences");
  r = estimateTwoView(std::span(scene.x1.data(), 39), std::span(scene.x2.data(), 38), kFocal, {});
  EXPECT_FALSE(r.ok);
  EXPECT_STREQ(r.reason, "size mismatch");
}

// Bit patterns (NaN == NaN, 0.0 != -0.0): "identical" means every double has the same bits.
bool sameBits(double a, double b) {
  return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b);
}

template <typename Derived>
bool sameBits(const Eigen::MatrixBase<Derived>& a, const Eigen::MatrixBase<Derived>& b) {
  for (Eigen::Index k = 0; k < a.size(); ++k) {
    if (!sameBits(a.derived().data()[k], b.derived().data()[k])) {
      return false;
    }
  }
  return true;
}

bool sameBits(const std::vector<Vector3d>& a, const std::vector<Vector3d>& b) {
  if (a.size() != b.size()) {
    return false;
  }
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (!sameBits(a[i], b[i])) {
      return false;
    }
  }
  return true;
}

TEST(TwoView, SameSeedGivesIdenticalBits) {
  for (const bool planar : {false, true}) {
    const Scene scene = makeScene(planar ? planeMotion() : cloudMotion(), {.planar = planar}, 61);
    TwoViewConfig config;
    config.seed = 12345;
    const TwoViewResult a = run(scene, config);
    const TwoViewResult b = run(scene, config);
    ASSERT_TRUE(a.ok) << a.reason;
    const Eigen::Matrix4d Ta = a.T_2_1.matrix();
    const Eigen::Matrix4d Tb = b.T_2_1.matrix();
    EXPECT_TRUE(sameBits(Ta, Tb));
    EXPECT_EQ(a.inlier, b.inlier);
    EXPECT_TRUE(sameBits(a.points_1, b.points_1));
    EXPECT_TRUE(sameBits(a.median_parallax_deg, b.median_parallax_deg));
    EXPECT_EQ(a.model, b.model);
    // Another seed: another sample stream, still the same answer within the noise.
    config.seed = 777;
    const TwoViewResult c = run(scene, config);
    ASSERT_TRUE(c.ok) << c.reason;
    EXPECT_LT(rotationErrorDeg(a.T_2_1, c.T_2_1), 0.5);
    EXPECT_LT(translationErrorDeg(a.T_2_1, c.T_2_1), 2.0);
  }
}

}  // namespace
}  // namespace lumaslam::direct
