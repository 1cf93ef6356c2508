// The constrained fits' solver (photometric/detail/constrained_lsq.h) against closed forms —
// the clamped point of a box, the H-metric projection onto one active half-space, the
// unconstrained minimum when no constraint binds — and its memory claim: one solve allocates
// its workspace once and one temporary per Newton step, however many steps it takes. This
// binary links lumaslam_alloc_counter (pipeline/alloc_counter.h); in sanitizer builds the
// allocation test skips.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <gtest/gtest.h>

#include "photometric/detail/constrained_lsq.h"
#include "pipeline/alloc_counter.h"

namespace lumaslam::photometric::detail {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

// A well-conditioned positive definite H of size n.
MatrixXd spd(int n) {
  MatrixXd a = MatrixXd::Zero(n, n);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      a(i, j) = 0.3 * std::sin(1.0 + i * 2.1 + j * 0.7);
    }
  }
  return a.transpose() * a + MatrixXd::Identity(n, n);
}

// min 1/2 |x - a|^2 s.t. x <= b: the solution is min(a, b) per coordinate.
TEST(BarrierQp, BoxConstrainedLeastSquaresIsTheClampedPoint) {
  const int n = 5;
  VectorXd a(n);
  a << 1.0, -2.0, 3.0, 0.5, -0.1;
  VectorXd b(n);
  b << 2.0, -3.0, 1.0, 0.5001, 4.0;
  const auto x = solveBarrierQp(MatrixXd::Identity(n, n), -a, MatrixXd::Identity(n, n), b,
                                VectorXd::Constant(n, -10.0));
  ASSERT_TRUE(x) << x.error().message;
  for (int i = 0; i < n; ++i) {
    EXPECT_NEAR((*x)[i], std::min(a[i], b[i]), 1e-6) << i;
    EXPECT_LT((*x)[i], b[i]);  // strictly feasible
  }
}

// One half-space c^T x <= d that the unconstrained minimum x_u violates: the solution is x_u
// moved back along H^-1 c onto the plane.
TEST(BarrierQp, OneActiveHalfSpaceIsTheProjectionInTheHMetric) {
  const int n = 4;
  const MatrixXd H = spd(n);
  VectorXd f(n);
  f << -1.0, 2.0, -0.5, 0.25;
  VectorXd c(n);
  c << 1.0, 1.0, -0.5, 2.0;
  const Eigen::LDLT<MatrixXd> ldlt(H);
  const VectorXd xu = ldlt.solve(-f);
  const double d = c.dot(xu) - 1.0;  // cuts x_u off by 1
  const VectorXd hc = ldlt.solve(c);
  const VectorXd expected = xu - hc * (c.dot(xu) - d) / c.dot(hc);
  const VectorXd x0 = xu - 10.0 * hc;  // c^T x0 < d
  const auto x = solveBarrierQp(H, f, c.transpose(), VectorXd::Constant(1, d), x0);
  ASSERT_TRUE(x) << x.error().message;
  EXPECT_LT((*x - expected).norm(), 1e-6);
  EXPECT_LT(c.dot(*x), d);
}

TEST(BarrierQp, InactiveConstraintsGiveTheUnconstrainedMinimum) {
  const int n = 6;
  const MatrixXd H = spd(n);
  const VectorXd f = VectorXd::LinSpaced(n, -1.0, 1.0);
  const VectorXd xu = H.ldlt().solve(-f);
  const MatrixXd C = MatrixXd::Identity(n, n);
  const VectorXd d = xu + VectorXd::Constant(n, 5.0);  // far from binding
  const auto x = solveBarrierQp(H, f, C, d, xu);
  ASSERT_TRUE(x) << x.error().message;
  EXPECT_LT((*x - xu).norm(), 1e-6);
}

TEST(BarrierQp, RefusesAStartThatIsNotStrictlyFeasible) {
  const auto x = solveBarrierQp(MatrixXd::Identity(2, 2), VectorXd::Zero(2),
                                MatrixXd::Identity(2, 2), VectorXd::Ones(2), VectorXd::Ones(2));
  ASSERT_FALSE(x);
  EXPECT_NE(x.error().message.find("not strictly feasible"), std::string::npos);
}

// With one Newton step per round and a tolerance it never reaches, a solve takes exactly
// max_rounds steps; ten more steps may cost at most ten more allocations (the C^T (1 / s)
// temporary), whatever the problem's size (200 constraints here, a monotonicity grid's order).
TEST(BarrierQp, AllocatesItsWorkspaceOnceAndAtMostOneTemporaryPerStep) {
  if (!alloc::available()) {
    GTEST_SKIP() << "allocation counting unavailable (sanitizer build)";
  }
  const int n = 5;
  const int m = 200;
  const MatrixXd H = spd(n);
  const VectorXd f = VectorXd::LinSpaced(n, -2.0, 2.0);
  MatrixXd C(m, n);
  for (int i = 0; i < m; ++i) {
    for (int j = 0; j < n; ++j) {
      C(i, j) = std::cos(0.37 * i + 1.3 * j);
    }
  }
  const VectorXd d = VectorXd::Constant(m, 1.0);
  const VectorXd x0 = VectorXd::Zero(n);
  const auto allocations = [&](int rounds) {
    BarrierOptions o;
    o.max_newton_steps = 1;
    o.max_rounds = rounds;
    o.tolerance = 0.0;
    const std::uint64_t before = alloc::threadCount();
    const auto x = solveBarrierQp(H, f, C, d, x0, o);
    const std::uint64_t used = alloc::threadCount() - before;
    EXPECT_TRUE(x);
    return used;
  };
  const std::uint64_t a10 = allocations(10);
  const std::uint64_t a20 = allocations(20);
  std::printf("barrier QP allocations: %llu with 10 steps, %llu with 20\n",
              static_cast<unsigned long long>(a10), static_cast<unsigned long long>(a20));
  EXPECT_LE(a20 - a10, 10U);
  EXPECT_LE(a10, 20U + 10U);  // the workspace (~20 vectors, matrices, LDLT) plus one per step
}

}  // namespace
}  // namespace lumaslam::photometric::detail
