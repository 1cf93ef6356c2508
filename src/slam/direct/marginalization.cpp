#include "slam/direct/marginalization.h"

#include <cassert>
#include <vector>

namespace lumaslam::direct {

MarginalPrior marginalize(const Eigen::MatrixXd& H, const Eigen::VectorXd& b,
                          std::span<const std::uint8_t> marginalise, double regulariser) {
  const auto n = static_cast<Eigen::Index>(marginalise.size());
  assert(H.rows() == n && H.cols() == n && b.size() == n);
  std::vector<Eigen::Index> keep;
  std::vector<Eigen::Index> drop;
  for (Eigen::Index i = 0; i < n; ++i) {
    (marginalise[static_cast<std::size_t>(i)] != 0U ? drop : keep).push_back(i);
  }
  const auto nk = static_cast<Eigen::Index>(keep.size());
  const auto nm = static_cast<Eigen::Index>(drop.size());
  Eigen::MatrixXd H_kk(nk, nk);
  Eigen::MatrixXd H_km(nk, nm);
  Eigen::MatrixXd H_mm(nm, nm);
  Eigen::VectorXd b_k(nk);
  Eigen::VectorXd b_m(nm);
  for (Eigen::Index i = 0; i < nk; ++i) {
    b_k(i) = b(keep[static_cast<std::size_t>(i)]);
    for (Eigen::Index j = 0; j < nk; ++j) {
      H_kk(i, j) = H(keep[static_cast<std::size_t>(i)], keep[static_cast<std::size_t>(j)]);
    }
    for (Eigen::Index j = 0; j < nm; ++j) {
      H_km(i, j) = H(keep[static_cast<std::size_t>(i)], drop[static_cast<std::size_t>(j)]);
    }
  }
  for (Eigen::Index i = 0; i < nm; ++i) {
    b_m(i) = b(drop[static_cast<std::size_t>(i)]);
    for (Eigen::Index j = 0; j < nm; ++j) {
      H_mm(i, j) = H(drop[static_cast<std::size_t>(i)], drop[static_cast<std::size_t>(j)]);
    }
  }
  MarginalPrior out;
  if (nm == 0) {
    out.H = H_kk;
    out.b = b_k;
    return out;
  }
  const double scale = H_mm.diagonal().cwiseAbs().maxCoeff();
  H_mm.diagonal().array() += regulariser * (scale > 0.0 ? scale : 1.0);
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(H_mm);
  const Eigen::MatrixXd X = ldlt.solve(H_km.transpose());  // H_mm^-1 H_mk
  out.H = H_kk - H_km * X;
  out.H = 0.5 * (out.H + out.H.transpose());  // symmetric to rounding
  out.b = b_k - X.transpose() * b_m;
  return out;
}

}  // namespace lumaslam::direct
