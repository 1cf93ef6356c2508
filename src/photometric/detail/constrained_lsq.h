#pragma once
// Internal: a small dense convex QP with linear inequality constraints,
//   minimise 1/2 x^T H x + f^T x   subject to   C x <= d,
// solved by a log-barrier interior-point method (Newton steps with a feasibility-preserving
// backtracking line search, barrier weight raised tenfold per round).
//
// Why this and not Ceres or an active-set solver: the photometric fits have at most a handful of
// unknowns (3 vignette coefficients, up to ~10 EMoR coefficients) and up to ~1000 constraints
// (monotonicity on a grid); the barrier method is ~100 lines, needs only Eigen, never leaves the
// feasible set (so every iterate is a valid, monotone curve) and costs microseconds here.
//
// Memory: one solve allocates its working vectors once (~20 allocations), and one temporary per
// Newton step (C^T (1 / s): evaluated in place, clang-tidy's analyzer reports a false positive
// inside Eigen's transposed matrix-vector product). BarrierQp.AllocatesItsWorkspaceOnce... counts
// them.
//
// Thread-safety: pure function.

#include <Eigen/Core>

#include "core/error.h"

namespace lumaslam::photometric::detail {

struct BarrierOptions {
  double tolerance = 1e-9;    // stop when (constraints / barrier weight) < tolerance x scale
  int max_newton_steps = 50;  // per barrier round
  int max_rounds = 40;
};

// x0 must be strictly feasible (C x0 < d); returns an error otherwise or on non-finite input.
// The result is strictly feasible too.
Result<Eigen::VectorXd> solveBarrierQp(const Eigen::MatrixXd& H, const Eigen::VectorXd& f,
                                       const Eigen::MatrixXd& C, const Eigen::VectorXd& d,
                                       const Eigen::VectorXd& x0,
                                       const BarrierOptions& options = {});

}  // namespace lumaslam::photometric::detail
