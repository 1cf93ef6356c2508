// Camera models: round trips over the whole image, Jacobians against central differences,
// float against double, and makeCamera's validation.

#include "core/camera.h"

#include <cmath>
#include <numbers>
#include <random>

#include <gtest/gtest.h>

#include "camera_test_util.h"

namespace lumaslam {
namespace {

using test::NamedSpec;

class CameraModelTest : public ::testing::TestWithParam<NamedSpec> {
 protected:
  void SetUp() override {
    auto cam = makeCamera(GetParam().spec);
    ASSERT_TRUE(cam.has_value()) << cam.error().message;
    cam_ = *cam;
  }
  // Random camera-frame points that project into the image, at depths 0.3..20.
  std::vector<Eigen::Vector3d> pointsInView(int n, unsigned seed = 3) const {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0.0, cam_.width() - 1.0);
    std::uniform_real_distribution<double> v(0.0, cam_.height() - 1.0);
    std::uniform_real_distribution<double> depth(0.3, 20.0);
    std::vector<Eigen::Vector3d> out;
    while (static_cast<int>(out.size()) < n) {
      Eigen::Vector3d b;
      if (cam_.unproject(Eigen::Vector2d(u(rng), v(rng)), &b)) {
        out.push_back(depth(rng) * b);
      }
    }
    return out;
  }

  Camera cam_;
};

TEST_P(CameraModelTest, UnprojectThenProjectIsIdentityAcrossImage) {
  int tried = 0;
  int failed = 0;
  double worst = 0.0;
  for (int v = 0; v < cam_.height(); v += 7) {
    for (int u = 0; u < cam_.width(); u += 7) {
      ++tried;
      const Eigen::Vector2d uv(u, v);
      Eigen::Vector3d b;
      if (!cam_.unproject(uv, &b)) {
        ++failed;
        continue;
      }
      EXPECT_NEAR(b.norm(), 1.0, 1e-12);
      Eigen::Vector2d back;
      ASSERT_TRUE(cam_.project(b, &back)) << uv.transpose();
      worst = std::max(worst, (back - uv).norm());
    }
  }
  EXPECT_LT(worst, 1e-6) << GetParam().name;
  if (GetParam().name == "ShutTumFov") {
    // Only the corners beyond the 180 degree circle may fail.
    EXPECT_GT(failed, 0);
    EXPECT_LT(failed, tried / 10);
  } else {
    EXPECT_EQ(failed, 0) << GetParam().name;
  }
}

TEST_P(CameraModelTest, ProjectThenUnprojectGivesTheBearing) {
  for (const auto& p : pointsInView(300)) {
    const auto uv = cam_.project(p);
    ASSERT_TRUE(uv.has_value());
    EXPECT_TRUE(cam_.isInImage(*uv, -1e-6));
    const auto b = cam_.unproject(*uv);
    ASSERT_TRUE(b.has_value());
    EXPECT_LT((*b - p.normalized()).norm(), 1e-9) << p.transpose();
  }
}

TEST_P(CameraModelTest, ProjectJacobianMatchesNumeric) {
  for (const auto& p : pointsInView(200)) {
    Eigen::Vector2d uv;
    Eigen::Matrix<double, 2, 3> J;
    ASSERT_TRUE(cam_.project(p, &uv, &J));
    const double h = 1e-6 * p.norm();
    Eigen::Matrix<double, 2, 3> J_num;
    for (int i = 0; i < 3; ++i) {
      Eigen::Vector3d d = Eigen::Vector3d::Zero();
      d[i] = h;
      J_num.col(i) = (*cam_.project(p + d) - *cam_.project(p - d)) / (2 * h);
    }
    // Entries are ~f/z; central differences are good to ~1e-8 relative here.
    EXPECT_LT((J - J_num).cwiseAbs().maxCoeff(), 1e-6 * (1.0 + J_num.norm())) << p.transpose();
    EXPECT_EQ(cam_.projectJacobian(p), J);
  }
}

TEST_P(CameraModelTest, FloatModelMatchesDouble) {
  const CameraF camf = cam_.cast<float>();
  EXPECT_EQ(camf.kind(), cam_.kind());
  for (const auto& p : pointsInView(200)) {
    const auto uv = *cam_.project(p);
    Eigen::Vector2f uvf;
    Eigen::Matrix<float, 2, 3> Jf;
    ASSERT_TRUE(camf.project(p.cast<float>(), &uvf, &Jf));
    EXPECT_LT((uvf.cast<double>() - uv).norm(), 2e-3);  // ~float eps x 1000 px
    const Eigen::Matrix<double, 2, 3> J = cam_.projectJacobian(p);
    EXPECT_LT((Jf.cast<double>() - J).cwiseAbs().maxCoeff(), 1e-4 * (1.0 + J.norm()));
    Eigen::Vector3f bf;
    ASSERT_TRUE(camf.unproject(uv.cast<float>(), &bf));
    EXPECT_LT((bf.cast<double>() - p.normalized()).norm(), 1e-5);
  }
}

TEST_P(CameraModelTest, PointsBehindTheCamera) {
  if (cam_.kind() == CameraModelKind::KannalaBrandt) {
    // Kannala-Brandt images rays up to its maximum theta, also behind the lens plane.
    const Eigen::Vector3d behind(0.9, 0.2, -0.3);
    const auto uv = cam_.project(behind);
    ASSERT_TRUE(uv.has_value());
    EXPECT_LT((*cam_.unproject(*uv) - behind.normalized()).norm(), 1e-9);
    return;
  }
  EXPECT_FALSE(cam_.project(Eigen::Vector3d(0.1, 0.2, -1.0)).has_value());
  EXPECT_FALSE(cam_.project(Eigen::Vector3d(0.1, 0.2, 0.0)).has_value());
}

TEST_P(CameraModelTest, PrincipalPointIsTheOpticalAxis) {
  const auto uv = cam_.project(Eigen::Vector3d(0, 0, 2.0));
  ASSERT_TRUE(uv.has_value());
  EXPECT_NEAR(uv->x(), cam_.cx(), 1e-12);
  EXPECT_NEAR(uv->y(), cam_.cy(), 1e-12);
  const auto b = cam_.unproject(Eigen::Vector2d(cam_.cx(), cam_.cy()));
  ASSERT_TRUE(b.has_value());
  EXPECT_LT((*b - Eigen::Vector3d(0, 0, 1)).norm(), 1e-12);
  // Near the axis (the series branches): the Jacobian still matches central differences
  // (FOV's on-axis magnification is 2 tan(omega/2)/omega, not 1, so compare numerically).
  const Eigen::Vector3d p(1e-9, -1e-9, 1.0);
  const Eigen::Matrix<double, 2, 3> J = cam_.projectJacobian(p);
  const double h = 1e-5;
  for (int i = 0; i < 3; ++i) {
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    d[i] = h;
    const Eigen::Vector2d col = (*cam_.project(p + d) - *cam_.project(p - d)) / (2 * h);
    EXPECT_LT((J.col(i) - col).norm(), 1e-6 * cam_.fx()) << "column " << i;
  }
}

INSTANTIATE_TEST_SUITE_P(Realistic, CameraModelTest, ::testing::ValuesIn(test::realisticSpecs()),
                         [](const ::testing::TestParamInfo<NamedSpec>& param_info) {
                           return param_info.param.name;
                         });

TEST(CameraModels, PinholeKnownValue) {
  const PinholeModel<double> m(640, 480, Eigen::Vector4d(500, 400, 320, 240));
  const auto uv = m.project(Eigen::Vector3d(1.0, -0.5, 2.0));
  ASSERT_TRUE(uv.has_value());
  EXPECT_DOUBLE_EQ(uv->x(), 570.0);
  EXPECT_DOUBLE_EQ(uv->y(), 140.0);
  EXPECT_TRUE(m.isInImage(Eigen::Vector2d(639.0, 479.0)));
  EXPECT_FALSE(m.isInImage(Eigen::Vector2d(639.01, 10.0)));
  EXPECT_FALSE(m.isInImage(Eigen::Vector2d(-0.01, 10.0)));
  EXPECT_FALSE(m.isInImage(Eigen::Vector2d(5.0, 5.0), 5.5));
}

TEST(CameraModels, FovKnownValue) {
  // 2 r_u tan(omega/2) = 1  =>  r_d = atan(1)/omega = pi/(4 omega).
  const double omega = 0.9;
  Eigen::Matrix<double, 5, 1> k;
  k << 300, 300, 0, 0, omega;
  const FovModel<double> m(640, 480, k);
  const double r_u = 1.0 / (2.0 * std::tan(omega / 2));
  const auto uv = m.project(Eigen::Vector3d(r_u, 0, 1));
  ASSERT_TRUE(uv.has_value());
  EXPECT_NEAR(uv->x(), 300.0 * std::numbers::pi / (4 * omega), 1e-12);
}

TEST(CameraModels, KannalaBrandtIsEquidistantWithoutCoefficients) {
  // k = 0: pixel radius = f * angle, also beyond 90 degrees.
  Eigen::Matrix<double, 8, 1> k;
  k << 100, 100, 250, 250, 0, 0, 0, 0;
  const KannalaBrandtModel<double> m(500, 500, k);
  const double angle = 2.0;  // 115 degrees off-axis
  const auto uv = m.project(Eigen::Vector3d(std::sin(angle), 0, std::cos(angle)));
  ASSERT_TRUE(uv.has_value());
  EXPECT_NEAR(uv->x(), 250 + 100 * angle, 1e-10);
  const auto b = m.unproject(*uv);
  ASSERT_TRUE(b.has_value());
  EXPECT_NEAR(b->z(), std::cos(angle), 1e-12);
}

TEST(CameraModels, RadTanRejectsPointsBeyondMonotonicRange) {
  // Strong barrel distortion: r (1 - 0.5 r^2) folds back at r^2 = 2/3.
  Eigen::Matrix<double, 9, 1> k;
  k << 300, 300, 320, 240, -0.5, 0, 0, 0, 0;
  const RadTanModel<double> m(640, 480, k);
  EXPECT_NEAR(m.maxRadiusSq(), 2.0 / 3.0, 1e-2);
  EXPECT_TRUE(m.project(Eigen::Vector3d(0.7, 0, 1)).has_value());
  EXPECT_FALSE(m.project(Eigen::Vector3d(0.9, 0, 1)).has_value());
}

TEST(CameraModels, VisitGivesTheConcreteModel) {
  auto cam = makeCamera(test::realisticSpecs()[1].spec);
  ASSERT_TRUE(cam.has_value());
  const bool is_radtan = cam->visit(
      [](const auto& m) { return std::is_same_v<std::decay_t<decltype(m)>, RadTanModel<double>>; });
  EXPECT_TRUE(is_radtan);
  EXPECT_EQ(cam->kind(), CameraModelKind::RadTan);
  EXPECT_EQ(cam->width(), 752);
}

TEST(MakeCamera, RejectsBadSpecsWithInputErrors) {
  using test::makeSpec;
  struct Case {
    CameraSpec spec;
    const char* needle;
  };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::vector<Case> cases = {
      {makeSpec(CameraModelKind::Pinhole, {500, 500, 320}, 640, 480), "needs 4 parameters"},
      {makeSpec(CameraModelKind::RadTan, {1, 1, 1, 1, 0, 0, 0}, 640, 480), "8 or 9"},
      {makeSpec(CameraModelKind::Fov, {1, 1, 1, 1}, 640, 480), "5 parameters"},
      {makeSpec(CameraModelKind::KannalaBrandt, {1, 1, 1, 1, 0, 0, 0, 0, 0}, 640, 480),
       "8 parameters"},
      {makeSpec(CameraModelKind::Pinhole, {-500, 500, 320, 240}, 640, 480), "positive"},
      {makeSpec(CameraModelKind::Pinhole, {500, nan, 320, 240}, 640, 480), "finite"},
      {makeSpec(CameraModelKind::Fov, {500, 500, 320, 240, 0.0}, 640, 480), "omega"},
      {makeSpec(CameraModelKind::Fov, {500, 500, 320, 240, 3.5}, 640, 480), "omega"},
      {makeSpec(CameraModelKind::Pinhole, {500, 500, 320, 240}, 0, 480), "size"},
  };
  for (const auto& c : cases) {
    const auto cam = makeCamera(c.spec);
    ASSERT_FALSE(cam.has_value()) << c.needle;
    EXPECT_EQ(cam.error().kind, ErrorKind::Input);
    EXPECT_NE(cam.error().message.find(c.needle), std::string::npos) << cam.error().message;
    EXPECT_EQ(cam.error().message.find('\n'), std::string::npos);
  }
  EXPECT_TRUE(makeCamera(makeSpec(CameraModelKind::RadTan, {1, 1, 1, 1, 0, 0, 0, 0, 0}, 4, 4)));
}

}  // namespace
}  // namespace lumaslam
