// Marginalisation by the Schur complement (slam/direct/marginalization.h) on a small sliding-
// window-shaped problem: three 6-DoF frames and twenty inverse depths, each point seen from its
// host and the other frames. The marginal prior must reproduce the full solution for the kept
// variables and the kept block of the full covariance, compose (two steps = one), and leave a
// system untouched when nothing is removed. And the window's own elimination of the affine
// dimensions from its prior agrees with it.
#include "slam/direct/marginalization.h"

#include <algorithm>
#include <array>
#include <cstdint>
#include <random>
#include <vector>

#include <Eigen/LU>
#include <gtest/gtest.h>

#include "direct_fixture.h"
#include "slam/direct/window.h"

namespace lumaslam::direct {
namespace {

constexpr int kFrames = 3;
constexpr int kPoints = 20;
constexpr int kN = 6 * kFrames + kPoints;

struct System {
  Eigen::MatrixXd H;
  Eigen::VectorXd b;
};

// Residuals: for every point and every frame but its host, 8 rows depending on the host's and
// the target's poses and on the point's inverse depth (the direct residual's sparsity), plus a
// weak prior on the first frame (the gauge).
System windowSystem(unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  const int rows = kPoints * (kFrames - 1) * 8 + 6;
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(rows, kN);
  Eigen::VectorXd r(rows);
  int row = 0;
  for (int p = 0; p < kPoints; ++p) {
    const int host = p % kFrames;
    for (int f = 0; f < kFrames; ++f) {
      if (f == host) {
        continue;
      }
      for (int k = 0; k < 8; ++k, ++row) {
        for (int d = 0; d < 6; ++d) {
          J(row, 6 * host + d) = n01(rng);
          J(row, 6 * f + d) = n01(rng);
        }
        J(row, 6 * kFrames + p) = 3.0 * n01(rng);
        r(row) = n01(rng);
      }
    }
  }
  for (int d = 0; d < 6; ++d, ++row) {
    J(row, d) = 10.0;
    r(row) = 0.0;
  }
  return {J.transpose() * J, J.transpose() * r};
}

std::vector<std::uint8_t> mask(std::initializer_list<std::pair<int, int>> ranges) {
  std::vector<std::uint8_t> m(kN, 0U);
  for (const auto& [from, to] : ranges) {
    for (int i = from; i < to; ++i) {
      m[static_cast<std::size_t>(i)] = 1U;
    }
  }
  return m;
}

Eigen::VectorXd kept(const Eigen::VectorXd& x, const std::vector<std::uint8_t>& m) {
  Eigen::VectorXd out(static_cast<Eigen::Index>(std::count(m.begin(), m.end(), 0U)));
  Eigen::Index j = 0;
  for (int i = 0; i < kN; ++i) {
    if (m[static_cast<std::size_t>(i)] == 0U) {
      out(j++) = x(i);
    }
  }
  return out;
}

Eigen::MatrixXd keptBlock(const Eigen::MatrixXd& A, const std::vector<std::uint8_t>& m) {
  std::vector<int> idx;
  for (int i = 0; i < kN; ++i) {
    if (m[static_cast<std::size_t>(i)] == 0U) {
      idx.push_back(i);
    }
  }
  const auto n = static_cast<Eigen::Index>(idx.size());
  Eigen::MatrixXd out(n, n);
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < n; ++j) {
      out(i, j) = A(idx[static_cast<std::size_t>(i)], idx[static_cast<std::size_t>(j)]);
    }
  }
  return out;
}

// Marginalise frame 0 and the points it hosts (what leaving the window does).
std::vector<std::uint8_t> oldestFrameAndItsPoints() {
  std::vector<std::uint8_t> m = mask({{0, 6}});
  constexpr auto kFirstPoint = static_cast<std::size_t>(6) * kFrames;
  for (std::size_t p = 0; p < kPoints; p += kFrames) {
    m[kFirstPoint + p] = 1U;
  }
  return m;
}

TEST(Marginalization, ReducedSystemGivesTheFullSolutionAndCovariance) {
  for (unsigned seed = 1; seed <= 5; ++seed) {
    const System s = windowSystem(seed);
    const std::vector<std::uint8_t> m = oldestFrameAndItsPoints();
    const MarginalPrior prior = marginalize(s.H, s.b, m);
    const Eigen::VectorXd dx_full = -s.H.ldlt().solve(s.b);
    const Eigen::VectorXd dx_reduced = -prior.H.ldlt().solve(prior.b);
    EXPECT_LT((kept(dx_full, m) - dx_reduced).norm(), 1e-8 * dx_full.norm()) << seed;
    const Eigen::MatrixXd cov_full = s.H.inverse();
    const Eigen::MatrixXd cov_reduced = prior.H.inverse();
    EXPECT_LT((keptBlock(cov_full, m) - cov_reduced).norm(), 1e-8 * cov_full.norm()) << seed;
    EXPECT_LT((prior.H - prior.H.transpose()).norm(), 1e-12 * prior.H.norm());
  }
}

TEST(Marginalization, TwoStepsEqualOne) {
  const System s = windowSystem(9);
  // Step 1: frame 0's points; step 2: frame 0 itself. Against both at once.
  std::vector<std::uint8_t> points_only(kN, 0U);
  const std::vector<std::uint8_t> both = oldestFrameAndItsPoints();
  for (int i = 6 * kFrames; i < kN; ++i) {
    points_only[static_cast<std::size_t>(i)] = both[static_cast<std::size_t>(i)];
  }
  const MarginalPrior step1 = marginalize(s.H, s.b, points_only);
  std::vector<std::uint8_t> frame_after(static_cast<std::size_t>(step1.H.rows()), 0U);
  for (int i = 0; i < 6; ++i) {
    frame_after[static_cast<std::size_t>(i)] = 1U;  // frame 0 is still first
  }
  const MarginalPrior step2 = marginalize(step1.H, step1.b, frame_after);
  const MarginalPrior once = marginalize(s.H, s.b, both);
  EXPECT_LT((step2.H - once.H).norm(), 1e-9 * once.H.norm());
  EXPECT_LT((step2.b - once.b).norm(), 1e-9 * once.b.norm());
}

TEST(Marginalization, NothingRemovedLeavesTheSystem) {
  const System s = windowSystem(3);
  const std::vector<std::uint8_t> none(kN, 0U);
  const MarginalPrior p = marginalize(s.H, s.b, none);
  EXPECT_EQ((p.H - s.H).norm(), 0.0);
  EXPECT_EQ((p.b - s.b).norm(), 0.0);
}

// Window::forgetBrightness() (the keyframes were re-corrected with new photometric tables): the
// prior left after marginalising a keyframe of a real window (const seed 1, 320x240, three
// keyframes at their true poses, points of the first at their true depths) loses its affine
// dimensions exactly as the reference Schur complement above removes them, and every
// keyframe's (a, b) restarts at 0.
TEST(Marginalization, ForgettingTheBrightnessMarginalisesItOutOfTheWindowsPrior) {
  testing::SimFrames sim("const", 1, 7, 320);
  ASSERT_TRUE(sim.ok());
  Window w;
  ASSERT_TRUE(w.configure(WindowConfig{}, sim.camera(), sim.width(), sim.height()));
  std::array<int, 3> slots{};
  for (int k = 0; k < 3; ++k) {
    slots[static_cast<std::size_t>(k)] =
        w.addKeyframe(k, sim.info(3 * k).T_world_cam.inverse(), {0.01 * k, 0.5 * k});
    w.pyramid(slots[static_cast<std::size_t>(k)]).build(sim.pyramid(3 * k));
  }
  int added = 0;
  for (const ReferencePoint& p : testing::truePoints(sim, 0, 400)) {
    added += w.addPoint(slots[0], p.u, p.v, p.idepth) ? 1 : 0;
  }
  ASSERT_GT(added, 200);
  std::vector<MapPoint> map(1000);
  ASSERT_GT(w.marginalize(slots[0], map), 0);
  ASSERT_TRUE(w.hasPrior());
  const Eigen::MatrixXd H = w.priorHessian();
  const Eigen::VectorXd b = w.priorGradient();
  // The affine dimensions carry information before (or the test would prove nothing).
  const Eigen::Index a1 = kFrameDims * slots[1] + 6;
  ASSERT_GT(H.block(a1, a1, 2, 2).norm(), 0.0);
  std::vector<std::uint8_t> affine(kWindowDims, 0);
  for (std::size_t s = 0; s < kMaxWindow; ++s) {
    affine[kFrameDims * s + 6] = 1;
    affine[kFrameDims * s + 7] = 1;
  }
  const MarginalPrior ref = marginalize(H, b, affine, 1e-9);
  w.forgetBrightness();
  const Eigen::MatrixXd& H2 = w.priorHessian();
  const Eigen::VectorXd b2 = w.priorGradient();
  Eigen::Index k = 0;
  std::vector<Eigen::Index> kept;
  for (Eigen::Index i = 0; i < kWindowDims; ++i) {
    if (affine[static_cast<std::size_t>(i)] == 0U) {
      kept.push_back(i);
    } else {
      EXPECT_EQ(H2.row(i).norm(), 0.0) << i;
      EXPECT_EQ(b2(i), 0.0) << i;
    }
  }
  const double scale = ref.H.norm();
  for (std::size_t i = 0; i < kept.size(); ++i, ++k) {
    EXPECT_NEAR(b2(kept[i]), ref.b(k), 1e-9 * std::max(1.0, ref.b.norm())) << i;
    for (std::size_t j = 0; j < kept.size(); ++j) {
      EXPECT_NEAR(H2(kept[i], kept[j]),
                  ref.H(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)), 1e-9 * scale)
          << i << "," << j;
    }
  }
  for (int s : w.order()) {
    EXPECT_EQ(w.keyframe(s).affine.a, 0.0);
    EXPECT_EQ(w.keyframe(s).affine.b, 0.0);
  }
}

}  // namespace
}  // namespace lumaslam::direct
