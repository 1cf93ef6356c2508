#pragma once
// Marginalisation of a Gauss-Newton system by the Schur complement (DESIGN.md §5): removing the
// variables `m` from H dx = -b while keeping what the measurements said about the others,
//
//   H' = H_kk - H_km H_mm^-1 H_mk,     b' = b_k - H_km H_mm^-1 b_m,
//
// which is the prior the sliding window keeps when a keyframe (with its points) leaves. Solving
// the reduced system gives exactly the kept variables' part of the full solution, and H'^-1 is
// the kept block of H^-1 (the marginal covariance) — the two properties its test checks. H_mm is
// inverted through an LDLT with a small relative regulariser (a marginalised point can be
// weakly constrained); the caller evaluates H and b at the first estimates of the variables it
// keeps linking (first-estimate Jacobians), which this function cannot see.
//
// Thread-safety: pure function.

#include <cstdint>
#include <span>

#include <Eigen/Cholesky>
#include <Eigen/Core>

namespace lumaslam::direct {

struct MarginalPrior {
  Eigen::MatrixXd H;  // over the kept variables, in their original order
  Eigen::VectorXd b;
};

// `marginalise[i]` nonzero: variable i is removed (bytes, not vector<bool>: a span needs contiguous
// storage). H symmetric n x n, b of size n.
MarginalPrior marginalize(const Eigen::MatrixXd& H, const Eigen::VectorXd& b,
                          std::span<const std::uint8_t> marginalise, double regulariser = 1e-12);

}  // namespace lumaslam::direct
