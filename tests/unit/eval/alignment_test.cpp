#include "eval/alignment.h"

#include <random>
#include <vector>

#include <Eigen/Geometry>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace lumaslam::eval {
namespace {

using ::testing::HasSubstr;

const Sim3d kKnown(2.5,
                   Eigen::Matrix3d(Eigen::AngleAxisd(0.8,
                                                     Eigen::Vector3d(1, -2, 0.5).normalized())),
                   Eigen::Vector3d(3.0, -1.0, 0.7));

std::vector<Eigen::Vector3d> randomPoints(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  std::vector<Eigen::Vector3d> p;
  p.reserve(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    p.emplace_back(u(rng), u(rng), 0.5 * u(rng));
  }
  return p;
}

std::vector<Eigen::Vector3d> apply(const Sim3d& S, const std::vector<Eigen::Vector3d>& in,
                                   double noise_sigma, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, noise_sigma);
  std::vector<Eigen::Vector3d> out;
  out.reserve(in.size());
  for (const auto& p : in) {
    out.push_back(S * p + (noise_sigma > 0 ? Eigen::Vector3d(n(rng), n(rng), n(rng))
                                           : Eigen::Vector3d::Zero()));
  }
  return out;
}

double rotationError(const Sim3d& a, const Sim3d& b) {
  return (a.so3().inverse() * b.so3()).log().norm();
}

TEST(Umeyama, Sim3RecoversAnExactTransform) {
  const auto est = randomPoints(50, 1);
  const auto gt = apply(kKnown, est, 0.0, 0);
  auto T = alignUmeyama(est, gt, AlignMode::Sim3);
  ASSERT_TRUE(T) << T.error().message;
  EXPECT_NEAR(T->scale(), 2.5, 1e-12);
  EXPECT_NEAR(rotationError(*T, kKnown), 0.0, 1e-12);
  EXPECT_NEAR((T->translation() - kKnown.translation()).norm(), 0.0, 1e-11);
}

TEST(Umeyama, Sim3OnNoisyPointsIsCloseToTheKnownTransform) {
  // 1 cm noise on 400 points spread over ~4 m: the estimate is good to well under a percent.
  const auto est = randomPoints(400, 2);
  const auto gt = apply(kKnown, est, 0.01, 3);
  auto T = alignUmeyama(est, gt, AlignMode::Sim3);
  ASSERT_TRUE(T) << T.error().message;
  EXPECT_NEAR(T->scale(), 2.5, 2.5e-3);
  EXPECT_LT(rotationError(*T, kKnown), 2e-3);
  EXPECT_LT((T->translation() - kKnown.translation()).norm(), 5e-3);
  // And it is the least-squares optimum: perturbing it only makes the residual larger.
  auto residual = [&](const Sim3d& S) {
    double sq = 0;
    for (std::size_t i = 0; i < est.size(); ++i) {
      sq += (gt[i] - S * est[i]).squaredNorm();
    }
    return sq;
  };
  const double best = residual(*T);
  for (int k = 0; k < 7; ++k) {
    Sim3d::Tangent d = Sim3d::Tangent::Zero();
    d[k] = 1e-3;
    EXPECT_GT(residual(Sim3d::exp(d) * *T), best) << k;
    EXPECT_GT(residual(Sim3d::exp(-d) * *T), best) << k;
  }
}

TEST(Umeyama, Se3KeepsScaleOneAndRecoversARigidTransform) {
  const Sim3d rigid(1.0, kKnown.so3(), kKnown.translation());
  const auto est = randomPoints(100, 4);
  auto T = alignUmeyama(est, apply(rigid, est, 0.005, 5), AlignMode::Se3);
  ASSERT_TRUE(T) << T.error().message;
  EXPECT_DOUBLE_EQ(T->scale(), 1.0);
  EXPECT_LT(rotationError(*T, rigid), 3e-3);
  EXPECT_LT((T->translation() - rigid.translation()).norm(), 3e-3);
  // On scaled data Se3 still refuses to scale.
  auto Ts = alignUmeyama(est, apply(kKnown, est, 0.0, 0), AlignMode::Se3);
  ASSERT_TRUE(Ts);
  EXPECT_DOUBLE_EQ(Ts->scale(), 1.0);
}

TEST(Umeyama, NoneIsTheIdentity) {
  const auto est = randomPoints(2, 6);
  auto T = alignUmeyama(est, apply(kKnown, est, 0.0, 0), AlignMode::None);
  ASSERT_TRUE(T);
  EXPECT_DOUBLE_EQ(T->scale(), 1.0);
  EXPECT_EQ(T->translation(), Eigen::Vector3d::Zero());
  EXPECT_DOUBLE_EQ(T->so3().log().norm(), 0.0);
}

TEST(Umeyama, Errors) {
  const auto two = randomPoints(2, 7);
  auto r = alignUmeyama(two, two, AlignMode::Se3);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::Input);
  EXPECT_THAT(r.error().message, HasSubstr("at least 3"));

  const std::vector<Eigen::Vector3d> same(5, Eigen::Vector3d(1, 2, 3));
  r = alignUmeyama(same, randomPoints(5, 8), AlignMode::Sim3);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::Input);
  EXPECT_THAT(r.error().message, HasSubstr("same point"));

  r = alignUmeyama(randomPoints(4, 9), randomPoints(5, 9), AlignMode::Se3);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::Internal);
}

TEST(AlignMode, ParsesAndPrints) {
  for (const AlignMode m : {AlignMode::None, AlignMode::Se3, AlignMode::Sim3}) {
    EXPECT_EQ(parseAlignMode(toString(m)), m);
  }
  EXPECT_FALSE(parseAlignMode("SE3"));
  EXPECT_FALSE(parseAlignMode(""));
}

}  // namespace
}  // namespace lumaslam::eval
