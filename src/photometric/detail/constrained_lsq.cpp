#include "photometric/detail/constrained_lsq.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Cholesky>
#include <fmt/format.h>

namespace lumaslam::photometric::detail {
namespace {

// Barrier objective t * (1/2 x^T H x + f^T x) - sum log(d - C x); +inf outside the feasible set.
double barrierValue(const Eigen::MatrixXd& H, const Eigen::VectorXd& f, const Eigen::MatrixXd& C,
                    const Eigen::VectorXd& d, const Eigen::VectorXd& x, double t) {
  const Eigen::VectorXd s = d - C * x;
  if (!(s.minCoeff() > 0.0)) {
    return std::numeric_limits<double>::infinity();
  }
  return t * (0.5 * x.dot(H * x) + f.dot(x)) - s.array().log().sum();
}

}  // namespace

Result<Eigen::VectorXd> solveBarrierQp(const Eigen::MatrixXd& H, const Eigen::VectorXd& f,
                                       const Eigen::MatrixXd& C, const Eigen::VectorXd& d,
                                       const Eigen::VectorXd& x0, const BarrierOptions& options) {
  const Eigen::Index n = x0.size();
  if (H.rows() != n || H.cols() != n || f.size() != n || C.cols() != n || C.rows() != d.size()) {
    return makeError(ErrorKind::Internal, "barrier QP: inconsistent dimensions");
  }
  if (!H.allFinite() || !f.allFinite() || !C.allFinite() || !d.allFinite() || !x0.allFinite()) {
    return makeError(ErrorKind::Internal, "barrier QP: non-finite input");
  }
  if (C.rows() > 0 && !((d - C * x0).minCoeff() > 0.0)) {
    return makeError(ErrorKind::Internal, "barrier QP: start point is not strictly feasible");
  }
  // Scale the objective to O(1) so that the barrier schedule does not depend on the data's units.
  const double scale = std::max(H.diagonal().cwiseAbs().maxCoeff(), 1e-300);
  const Eigen::MatrixXd Hs = H / scale;
  const Eigen::VectorXd fs = f / scale;
  const auto m = static_cast<double>(C.rows());
  Eigen::VectorXd x = x0;
  if (C.rows() == 0) {
    Eigen::LDLT<Eigen::MatrixXd> ldlt(Hs);
    if (ldlt.info() != Eigen::Success) {
      return makeError(ErrorKind::Internal, "barrier QP: singular objective");
    }
    return Eigen::VectorXd(ldlt.solve(-fs));
  }
  double t = 1.0;
  for (int round = 0; round < options.max_rounds; ++round) {
    for (int step = 0; step < options.max_newton_steps; ++step) {
      const Eigen::VectorXd s = d - C * x;
      const Eigen::VectorXd inv_s = s.cwiseInverse();
      const Eigen::VectorXd grad = t * (Hs * x + fs) + C.transpose() * inv_s;
      const Eigen::MatrixXd hess = t * Hs + C.transpose() * inv_s.cwiseAbs2().asDiagonal() * C;
      Eigen::LDLT<Eigen::MatrixXd> ldlt(hess);
      const Eigen::VectorXd dx = -ldlt.solve(grad);
      const double decrement = -grad.dot(dx);
      if (ldlt.info() != Eigen::Success || !dx.allFinite() || !std::isfinite(decrement)) {
        // Numerically exhausted (slacks near underflow at a large barrier weight): the current
        // iterate is strictly feasible and within ~m / t of optimal; return it.
        return x;
      }
      if (decrement < 1e-9) {
        break;
      }
      // Largest step that keeps every slack positive, then Armijo backtracking.
      const Eigen::VectorXd cdx = C * dx;
      double alpha = 1.0;
      for (Eigen::Index i = 0; i < cdx.size(); ++i) {
        if (cdx[i] > 0.0) {
          alpha = std::min(alpha, 0.99 * s[i] / cdx[i]);
        }
      }
      const double phi = barrierValue(Hs, fs, C, d, x, t);
      while (alpha > 1e-16 &&
             !(barrierValue(Hs, fs, C, d, x + alpha * dx, t) <= phi - 0.25 * alpha * decrement)) {
        alpha *= 0.5;
      }
      if (alpha <= 1e-16) {
        break;
      }
      x += alpha * dx;
    }
    if (m / t < options.tolerance) {
      break;
    }
    t *= 10.0;
  }
  return x;
}

}  // namespace lumaslam::photometric::detail
