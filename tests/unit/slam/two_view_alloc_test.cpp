// Zero heap allocations in TwoViewEstimator::estimate() after configure() (DESIGN.md §2): the
// essential case (a cloud), the homography case (a plane), a pure rotation (refused), too many
// correspondences (refused), each several times. The correspondences come from a small generator
// of our own (splitmix64, Box-Muller), made before counting starts. This binary links
// lumaslam_alloc_counter (pipeline/alloc_counter.h); in sanitizer builds it skips.
#include <cmath>
#include <cstdint>
#include <numbers>
#include <string_view>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "pipeline/alloc_counter.h"
#include "slam/direct/two_view.h"

namespace lumaslam::direct {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

constexpr double kFocal = 500.0;

class Rng {
 public:
  explicit Rng(std::uint64_t seed) : state_(seed) {}
  double uniform(double lo, double hi) {
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30U)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27U)) * 0x94D049BB133111EBULL;
    z ^= z >> 31U;
    return lo + (hi - lo) * static_cast<double>(z >> 11U) * 0x1.0p-53;
  }
  double gaussian() {
    const double u1 = uniform(1e-12, 1.0);
    const double u2 = uniform(0.0, 1.0);
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  }

 private:
  std::uint64_t state_;
};

struct Correspondences {
  std::vector<Vector2d> x1;
  std::vector<Vector2d> x2;
};

// n points over a 640 x 480 image (depths 2..6, or the plane z = 4 tilted), 0.5 px noise, 20 %
// outliers; points leaving camera 2's image are kept (the estimator does not care).
Correspondences makeCorrespondences(const SE3d& T_2_1, bool planar, int n, std::uint64_t seed) {
  Rng rng(seed);
  Correspondences c;
  const Vector3d normal = Vector3d(0.1, -0.2, 1.0).normalized();
  const double sigma = 0.5 / kFocal;
  for (int i = 0; i < n; ++i) {
    const Vector2d m(rng.uniform(-0.64, 0.64), rng.uniform(-0.48, 0.48));
    const Vector3d ray(m.x(), m.y(), 1.0);
    const double depth = planar ? 4.0 / normal.dot(ray) : rng.uniform(2.0, 6.0);
    const Vector3d p2 = T_2_1 * (depth * ray);
    Vector2d x2 = p2.head<2>() / p2.z() + sigma * Vector2d(rng.gaussian(), rng.gaussian());
    if (rng.uniform(0.0, 1.0) < 0.2) {
      x2 = Vector2d(rng.uniform(-0.64, 0.64), rng.uniform(-0.48, 0.48));
    }
    c.x1.push_back(m + sigma * Vector2d(rng.gaussian(), rng.gaussian()));
    c.x2.push_back(x2);
  }
  return c;
}

SE3d motion(double angle_deg, const Vector3d& axis, const Vector3d& t) {
  return {
      Eigen::AngleAxisd(angle_deg * std::numbers::pi / 180.0, axis.normalized()).toRotationMatrix(),
      t};
}

TEST(TwoViewAlloc, EstimateAllocatesNothingAfterConfigure) {
  if (!alloc::available()) {
    GTEST_SKIP() << "allocation counter unavailable (sanitizer build)";
  }
  constexpr int kMax = 400;
  const Correspondences cloud =
      makeCorrespondences(motion(3.0, {0.3, 1.0, 0.2}, {0.2, 0.03, 0.05}), false, kMax, 1);
  const Correspondences plane =
      makeCorrespondences(motion(4.0, {-0.5, 0.2, 1.0}, {-0.15, 0.12, 0.04}), true, 300, 2);
  const Correspondences rotation =
      makeCorrespondences(motion(4.0, {0.2, 1.0, -0.1}, Vector3d::Zero()), false, 350, 3);
  const Correspondences too_many =
      makeCorrespondences(motion(3.0, {0.3, 1.0, 0.2}, {0.2, 0.03, 0.05}), false, kMax + 1, 4);
  TwoViewEstimator estimator;
  ASSERT_TRUE(estimator.configure(kMax, TwoViewConfig{}));

  const std::uint64_t before = alloc::threadCount();
  int accepted_essential = 0;
  int accepted_homography = 0;
  int refused_rotation = 0;
  int refused_too_many = 0;
  for (int round = 0; round < 3; ++round) {
    const TwoViewResult& e = estimator.estimate(cloud.x1, cloud.x2, kFocal);
    accepted_essential += e.ok && e.model == TwoViewModel::Essential ? 1 : 0;
    const TwoViewResult& h = estimator.estimate(plane.x1, plane.x2, kFocal);
    accepted_homography += h.ok && h.model == TwoViewModel::Homography ? 1 : 0;
    const TwoViewResult& r = estimator.estimate(rotation.x1, rotation.x2, kFocal);
    refused_rotation += !r.ok && std::string_view(r.reason) == "no parallax" ? 1 : 0;
    const TwoViewResult& m = estimator.estimate(too_many.x1, too_many.x2, kFocal);
    refused_too_many += !m.ok && std::string_view(m.reason) == "too many correspondences" ? 1 : 0;
  }
  const std::uint64_t allocations = alloc::threadCount() - before;

  EXPECT_EQ(allocations, 0U);
  // The calls did the work whose allocations were counted.
  EXPECT_EQ(accepted_essential, 3);
  EXPECT_EQ(accepted_homography, 3);
  EXPECT_EQ(refused_rotation, 3);
  EXPECT_EQ(refused_too_many, 3);
  const TwoViewResult& last = estimator.estimate(cloud.x1, cloud.x2, kFocal);
  EXPECT_EQ(last.inlier.size(), cloud.x1.size());
  EXPECT_EQ(last.points_1.size(), cloud.x1.size());
  EXPECT_GT(last.inliers, 250);
}

}  // namespace
}  // namespace lumaslam::direct
