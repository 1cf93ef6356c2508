#include "photometric/detail/constrained_lsq.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Cholesky>
#include <fmt/format.h>

namespace lumaslam::photometric::detail {
namespace {

// Every vector and matrix one solve needs, allocated once per solve (not per Newton step: the
// calibration thread's estimates made ~20 000 allocations each, nearly all here).
struct Workspace {
  Workspace(Eigen::Index n, Eigen::Index m)
      : Hs(n, n),
        fs(n),
        x(n),
        xt(n),
        hx(n),
        grad(n),
        dx(n),
        hess(n, n),
        ldlt(n),
        s(m),
        cx(m),
        inv_s(m),
        ctv(n),
        ctd(n, m),
        cdx(m) {}
  Eigen::MatrixXd Hs;
  Eigen::VectorXd fs;
  Eigen::VectorXd x;
  Eigen::VectorXd xt;  // a trial point of the line search
  Eigen::VectorXd hx;
  Eigen::VectorXd grad;
  Eigen::VectorXd dx;
  Eigen::MatrixXd hess;
  Eigen::LDLT<Eigen::MatrixXd> ldlt;
  Eigen::VectorXd s;  // slacks d - C x
  Eigen::VectorXd cx;
  Eigen::VectorXd inv_s;
  Eigen::VectorXd ctv;  // C^T (1 / s)
  Eigen::MatrixXd ctd;  // C^T diag(1 / s^2), the Hessian's left factor
  Eigen::VectorXd cdx;
};

// Barrier objective t * (1/2 x^T H x + f^T x) - sum log(d - C x) at x, given the workspace's
// slacks w.s = d - C x and w.hx = Hs x of that x; +inf outside the feasible set.
double barrierAt(const Workspace& w, const Eigen::VectorXd& x, double t) {
  if (!(w.s.minCoeff() > 0.0)) {
    return std::numeric_limits<double>::infinity();
  }
  return t * (0.5 * x.dot(w.hx) + w.fs.dot(x)) - w.s.array().log().sum();
}

// The same at any x: computes the slacks and Hs x into the workspace first.
double barrierValue(Workspace& w, const Eigen::MatrixXd& C, const Eigen::VectorXd& d,
                    const Eigen::VectorXd& x, double t) {
  w.cx.noalias() = C * x;
  w.s = d - w.cx;
  w.hx.noalias() = w.Hs * x;
  return barrierAt(w, x, t);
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
  Workspace w(n, C.rows());
  // Scale the objective to O(1) so that the barrier schedule does not depend on the data's units.
  const double scale = std::max(H.diagonal().cwiseAbs().maxCoeff(), 1e-300);
  w.Hs = H / scale;
  w.fs = f / scale;
  const auto m = static_cast<double>(C.rows());
  Eigen::VectorXd& x = w.x;
  x = x0;
  if (C.rows() == 0) {
    w.ldlt.compute(w.Hs);
    if (w.ldlt.info() != Eigen::Success) {
      return makeError(ErrorKind::Internal, "barrier QP: singular objective");
    }
    return Eigen::VectorXd(w.ldlt.solve(-w.fs));
  }
  double t = 1.0;
  for (int round = 0; round < options.max_rounds; ++round) {
    for (int step = 0; step < options.max_newton_steps; ++step) {
      // grad = t (Hs x + fs) + C^T (1 / s), hess = t Hs + C^T diag(1 / s^2) C.
      w.cx.noalias() = C * x;
      w.s = d - w.cx;
      w.inv_s = w.s.cwiseInverse();
      w.hx.noalias() = w.Hs * x;
      w.ctv = C.transpose() * w.inv_s;  // a temporary: see the header
      w.grad = t * (w.hx + w.fs) + w.ctv;
      w.ctd.noalias() = C.transpose() * w.inv_s.cwiseAbs2().asDiagonal();
      w.hess.noalias() = w.ctd * C;
      w.hess = t * w.Hs + w.hess;
      w.ldlt.compute(w.hess);
      w.dx = w.ldlt.solve(w.grad);
      w.dx = -w.dx;
      const double decrement = -w.grad.dot(w.dx);
      if (w.ldlt.info() != Eigen::Success || !w.dx.allFinite() || !std::isfinite(decrement)) {
        // Numerically exhausted (slacks near underflow at a large barrier weight): the current
        // iterate is strictly feasible and within ~m / t of optimal; return it.
        return Eigen::VectorXd(x);
      }
      if (decrement < 1e-9) {
        break;
      }
      // Largest step that keeps every slack positive, then Armijo backtracking.
      w.cdx.noalias() = C * w.dx;
      double alpha = 1.0;
      for (Eigen::Index i = 0; i < w.cdx.size(); ++i) {
        if (w.cdx[i] > 0.0) {
          alpha = std::min(alpha, 0.99 * w.s[i] / w.cdx[i]);
        }
      }
      // At x: the slacks and Hs x of this step are still in the workspace.
      const double phi = barrierAt(w, x, t);
      while (alpha > 1e-16) {
        w.xt = x + alpha * w.dx;
        if (barrierValue(w, C, d, w.xt, t) <= phi - 0.25 * alpha * decrement) {
          break;
        }
        alpha *= 0.5;
      }
      if (alpha <= 1e-16) {
        break;
      }
      x += alpha * w.dx;
    }
    if (m / t < options.tolerance) {
      break;
    }
    t *= 10.0;
  }
  return Eigen::VectorXd(x);
}

}  // namespace lumaslam::photometric::detail
