// The direct part's building blocks: pyramid-level intrinsics, the photometric residual's
// Jacobians against numeric differentiation, and gradient-based point selection on a simulated
// frame and on synthetic images.
#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "core/pyramid.h"
#include "core/se3.h"
#include "direct_fixture.h"
#include "slam/direct/gradient_pyramid.h"
#include "slam/direct/pixel_selector.h"
#include "slam/direct/residual.h"

namespace lumaslam::direct {
namespace {

TEST(Pinhole, LevelIntrinsicsProjectToTheLevelPixel) {
  const Pinhole k{320.0, 310.0, 319.5, 239.5};
  const Eigen::Vector3d X(0.3, -0.2, 2.0);
  const double u0 = k.fx * X.x() / X.z() + k.cx;
  const double v0 = k.fy * X.y() / X.z() + k.cy;
  for (int l = 1; l < 5; ++l) {
    const Pinhole kl = k.atLevel(l);
    EXPECT_NEAR(kl.fx * X.x() / X.z() + kl.cx, Pinhole::toLevel(u0, l), 1e-12);
    EXPECT_NEAR(kl.fy * X.y() / X.z() + kl.cy, Pinhole::toLevel(v0, l), 1e-12);
  }
  // The centre of level 0's 2x2 block (0,0),(1,1) is level 1's pixel 0.
  EXPECT_DOUBLE_EQ(Pinhole::toLevel(0.5, 1), 0.0);
}

// A smooth image (low-frequency sinusoids), for residual values.
PyramidF32 smoothPyramid(int w, int h) {
  ImageF32 img(w, h);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      img(x, y) = 500.0F +
                  400.0F * std::sin(0.02F * static_cast<float>(x)) *
                      std::cos(0.017F * static_cast<float>(y)) +
                  150.0F * std::sin(0.008F * static_cast<float>(x + 2 * y));
    }
  }
  PyramidF32 p;
  p.allocate(w, h, 1);
  p.build(img.view());
  return p;
}

// A linear ramp: bilinear interpolation and central differences are exact on it, so numeric
// and analytic Jacobians must agree to float precision through the whole geometric chain
// (projection, pose perturbation, inverse depth, affine); a wrong sign or term shows at once.
PyramidF32 rampPyramid(int w, int h) {
  ImageF32 img(w, h);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      img(x, y) = 300.0F + 3.0F * static_cast<float>(x) - 2.0F * static_cast<float>(y);
    }
  }
  PyramidF32 p;
  p.allocate(w, h, 1);
  p.build(img.view());
  return p;
}

TEST(Residual, JacobiansMatchNumericDifferentiation) {
  const int w = 320;
  const int h = 240;
  const PyramidF32 pyr = rampPyramid(w, h);
  GradientPyramid gp;
  gp.allocate(w, h, 1);
  gp.build(pyr);
  const Pinhole k{250.0, 250.0, 159.5, 119.5};
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  int checked = 0;
  for (int trial = 0; trial < 200; ++trial) {
    Eigen::Matrix<double, 6, 1> xi;
    for (int i = 0; i < 6; ++i) {
      xi(i) = 0.05 * uni(rng);
    }
    const SE3d T = SE3d::exp(xi);
    const float qu = static_cast<float>(160.0 + 100.0 * uni(rng));
    const float qv = static_cast<float>(120.0 + 70.0 * uni(rng));
    const float rho = static_cast<float>(0.5 + 0.3 * uni(rng));
    const float host = 100.0F;
    const double a = 0.1 * uni(rng);
    const double b = 5.0 * uni(rng);
    const auto eval = [&](const SE3d& Tq, double aq, double bq, float rq, PixelResidual& out) {
      return evaluatePixel(k, Tq.rotationMatrix().cast<float>(), Tq.translation().cast<float>(), qu,
                           qv, rq, host, static_cast<float>(std::exp(aq)), static_cast<float>(bq),
                           gp.level(0), 4.0F, out);
    };
    PixelResidual r0;
    if (!eval(T, a, b, rho, r0)) {
      continue;
    }
    ++checked;
    // Pose: left perturbation, steps of about a tenth of a pixel (float rounding stays far
    // below). Compared as a vector: single entries are sums of terms that can cancel.
    const double eps = 1e-3;
    Eigen::Matrix<double, 6, 1> num;
    for (int i = 0; i < 6; ++i) {
      Eigen::Matrix<double, 6, 1> d = Eigen::Matrix<double, 6, 1>::Zero();
      d(i) = eps;
      PixelResidual rp;
      PixelResidual rm;
      ASSERT_TRUE(eval(SE3d::exp(d) * T, a, b, rho, rp));
      ASSERT_TRUE(eval(SE3d::exp(-d) * T, a, b, rho, rm));
      num(i) = static_cast<double>(rp.r - rm.r) / (2.0 * eps);
    }
    const Eigen::Matrix<double, 6, 1> ana = r0.d_xi.cast<double>();
    EXPECT_LT((ana - num).norm(), 2e-3 * num.norm() + 1e-3)
        << ana.transpose() << " vs " << num.transpose();
    PixelResidual rp;
    PixelResidual rm;
    const float drho = 1e-2F;
    ASSERT_TRUE(eval(T, a, b, rho + drho, rp));
    ASSERT_TRUE(eval(T, a, b, rho - drho, rm));
    const double num_rho = static_cast<double>(rp.r - rm.r) / (2.0 * static_cast<double>(drho));
    // r ~ 500 in float: 3e-5 rounding per evaluation over a 0.02 step gives ~3e-3.
    EXPECT_NEAR(static_cast<double>(r0.d_rho), num_rho, 5e-3 * std::abs(num_rho) + 5e-3);
    ASSERT_TRUE(eval(T, a + 1e-3, b, rho, rp));
    ASSERT_TRUE(eval(T, a - 1e-3, b, rho, rm));
    const auto da = static_cast<double>(r0.d_a);
    EXPECT_NEAR(da, static_cast<double>(rp.r - rm.r) / 2e-3, 1e-2 * std::abs(da) + 1e-3);
    ASSERT_TRUE(eval(T, a, b + 0.1, rho, rp));
    ASSERT_TRUE(eval(T, a, b - 0.1, rho, rm));
    EXPECT_NEAR(static_cast<double>(r0.d_b), static_cast<double>(rp.r - rm.r) / 0.2, 1e-3);
  }
  EXPECT_GT(checked, 150);
}

TEST(Residual, IdentityPoseGivesTheAffineResidual) {
  const PyramidF32 pyr = smoothPyramid(64, 48);
  GradientPyramid gp;
  gp.allocate(64, 48, 1);
  gp.build(pyr);
  const Pinhole k{50.0, 50.0, 31.5, 23.5};
  const Eigen::Matrix3f R = Eigen::Matrix3f::Identity();
  const Eigen::Vector3f t = Eigen::Vector3f::Zero();
  PixelResidual r;
  const float host = pyr.level(0)(20, 30);
  ASSERT_TRUE(evaluatePixel(k, R, t, 20.0F, 30.0F, 0.7F, host, 1.0F, 0.0F, gp.level(0), 2.0F, r));
  EXPECT_NEAR(r.r, 0.0F, 1e-4F);
  EXPECT_NEAR(r.u, 20.0F, 1e-4F);
  ASSERT_TRUE(evaluatePixel(k, R, t, 20.0F, 30.0F, 0.7F, host, 1.2F, 3.0F, gp.level(0), 2.0F, r));
  EXPECT_NEAR(r.r, host - (1.2F * host + 3.0F), 1e-3F);
  // Behind the camera / outside: rejected.
  const Eigen::Vector3f back(0.0F, 0.0F, -5.0F);
  EXPECT_FALSE(
      evaluatePixel(k, R, back, 20.0F, 30.0F, 0.7F, host, 1.0F, 0.0F, gp.level(0), 2.0F, r));
  EXPECT_FALSE(evaluatePixel(k, R, t, 1.0F, 30.0F, 0.7F, host, 1.0F, 0.0F, gp.level(0), 2.0F, r));
}

TEST(PixelSelector, SpreadsAboutTheTargetCountOverASimulatedFrame) {
  testing::SimFrames sim("const", 1, 2, 640);
  ASSERT_TRUE(sim.ok());
  PixelSelector sel;
  SelectorConfig cfg;
  cfg.target = 2000;
  ASSERT_TRUE(sel.configure(640, 480, cfg));
  std::vector<Candidate> out(4000);
  SelectionStats st;
  const int n = sel.select(sim.image(0), {}, out, &st);
  EXPECT_GE(n, 1600);
  EXPECT_LE(n, 2500);
  // Spread: a 8x6 grid of 80x80 cells; every cell whose own texture has gradient gets points.
  std::vector<int> per_cell(48, 0);
  for (int i = 0; i < n; ++i) {
    const Candidate& c = out[static_cast<std::size_t>(i)];
    const auto cell_row = static_cast<std::size_t>(c.y / 80.0F);
    const auto cell_col = static_cast<std::size_t>(c.x / 80.0F);
    ++per_cell[cell_row * 8 + cell_col];
    EXPECT_GE(c.x, cfg.border);
    EXPECT_GE(c.y, cfg.border);
    EXPECT_LT(c.x, 640 - cfg.border);
    EXPECT_LT(c.y, 480 - cfg.border);
    EXPECT_GT(c.gradient, 0.0F);
  }
  const int covered = static_cast<int>(
      std::count_if(per_cell.begin(), per_cell.end(), [](int c) { return c > 0; }));
  EXPECT_GE(covered, 44) << "cells with points of 48";
  const int most = *std::max_element(per_cell.begin(), per_cell.end());
  EXPECT_LT(most, 4 * n / 48) << "one cell holds too many points";
  // Selected pixels have a stronger gradient than the frame's median pixel.
  std::vector<float> g;
  g.reserve(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    g.push_back(out[static_cast<std::size_t>(i)].gradient);
  }
  std::nth_element(g.begin(), g.begin() + static_cast<std::ptrdiff_t>(g.size() / 2), g.end());
  EXPECT_GT(g[g.size() / 2], 8.0F);
}

TEST(PixelSelector, FlatImageGivesNoPointsAndNoiseFewCoarseOnes) {
  PixelSelector sel;
  ASSERT_TRUE(sel.configure(320, 240, SelectorConfig{}));
  ImageF32 flat(320, 240);
  flat.fill(100.0F);
  std::vector<Candidate> out(4000);
  EXPECT_EQ(sel.select(flat.view(), {}, out), 0);
  // A single strong edge on a flat image: points only on the edge.
  for (int y = 0; y < 240; ++y) {
    for (int x = 160; x < 320; ++x) {
      flat(x, y) = 180.0F;
    }
  }
  const int n = sel.select(flat.view(), {}, out);
  ASSERT_GT(n, 10);
  for (int i = 0; i < n; ++i) {
    EXPECT_NEAR(out[static_cast<std::size_t>(i)].x, 159.5F, 1.0F);
  }
}

TEST(PixelSelector, CornersTakeTheirCellAndKeepTheirIndex) {
  testing::SimFrames sim("const", 2, 1, 320);
  ASSERT_TRUE(sim.ok());
  PixelSelector sel;
  SelectorConfig cfg;
  cfg.target = 500;
  ASSERT_TRUE(sel.configure(320, 240, cfg));
  const std::vector<float> corners = {50.0F, 60.0F, 200.5F, 100.25F, 1.0F, 1.0F /* border */};
  std::vector<Candidate> out(2000);
  SelectionStats st;
  const int n = sel.select(sim.image(0), corners, out, &st);
  ASSERT_GT(n, 2);
  EXPECT_EQ(st.corners, 2);
  EXPECT_EQ(out[0].kind, CandidateKind::Corner);
  EXPECT_EQ(out[0].corner, 0);
  EXPECT_FLOAT_EQ(out[1].x, 200.5F);
  EXPECT_EQ(out[1].corner, 1);
  // No gradient point shares a corner's cell.
  for (int i = 2; i < n; ++i) {
    const Candidate& c = out[static_cast<std::size_t>(i)];
    EXPECT_NE(c.kind, CandidateKind::Corner);
    const bool same0 = static_cast<int>(c.x) / st.cell == 50 / st.cell &&
                       static_cast<int>(c.y) / st.cell == 60 / st.cell;
    EXPECT_FALSE(same0 && c.kind == CandidateKind::Gradient);
  }
}

}  // namespace
}  // namespace lumaslam::direct
