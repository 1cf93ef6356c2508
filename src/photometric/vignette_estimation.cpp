#include "photometric/vignette_estimation.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include <Eigen/Core>
#include <fmt/format.h>

#include "photometric/detail/constrained_lsq.h"

namespace lumaslam::photometric {

Result<VignetteFit> estimateVignette(std::span<const PairSet> sets, const Response& response,
                                     const VignetteEstimationOptions& options) {
  if (!(options.min_value < options.max_value) || options.irls_iterations < 1 ||
      options.grid_points < 2 || !(options.min_corner > 0.0 && options.min_corner < 0.9) ||
      !(options.full_model_radius >= 0.0)) {
    return usageError("vignette estimation: bad options");
  }
  // Rows of the linear residual: a + A v, v = (v1, v2, v3), each divided by its noise's standard
  // deviation (weight_by_noise) or by (g1 + k g2) / 2.
  std::vector<Eigen::RowVector4d> rows;
  std::vector<double> to_relative;  // per row: what turns its residual into a relative one
  constexpr int kRadiusBins = 200;
  std::array<std::size_t, kRadiusBins + 1> radius_hist{};
  for (const PairSet& set : sets) {
    if (!set.hasRatio()) {
      continue;
    }
    for (const PixelPair& p : set.pairs) {
      if (p.m1 < options.min_value || p.m1 > options.max_value || p.m2 < options.min_value ||
          p.m2 > options.max_value ||
          !(static_cast<double>(std::abs(p.r1 - p.r2)) >= options.min_radial_displacement)) {
        continue;
      }
      ++radius_hist[static_cast<std::size_t>(
          std::clamp(static_cast<int>(static_cast<double>(std::max(p.r1, p.r2)) * kRadiusBins), 0,
                     kRadiusBins))];
      const auto g1 = static_cast<double>(response.inverse(p.m1));
      const auto g2 = static_cast<double>(response.inverse(p.m2));
      const double kg2 = set.k * g2;
      const double relative = 2.0 / (g1 + kg2);  // 1 / ((g1 + k g2) / 2)
      double norm = relative;
      if (options.weight_by_noise) {
        // sd of g1 V2 - k g2 V1 for one grey level of noise in each of M1 and M2 (V ~ 1).
        const auto slope = [&](float m) {
          const float lo = std::max(m - 1.0F, 0.0F);
          const float hi = std::min(m + 1.0F, 255.0F);
          return static_cast<double>(response.inverse(hi) - response.inverse(lo)) /
                 static_cast<double>(hi - lo);
        };
        const double d1 = slope(p.m1);
        const double d2 = set.k * slope(p.m2);
        norm = 1.0 / std::max(std::sqrt(d1 * d1 + d2 * d2), 1e-9);
      }
      to_relative.push_back(relative / norm);
      const double s1 = static_cast<double>(p.r1) * static_cast<double>(p.r1);
      const double s2 = static_cast<double>(p.r2) * static_cast<double>(p.r2);
      // g1 (1 + v1 s2 + v2 s2^2 + v3 s2^3) - k g2 (1 + v1 s1 + v2 s1^2 + v3 s1^3)
      rows.emplace_back(norm * (g1 - kg2), norm * (g1 * s2 - kg2 * s1),
                        norm * (g1 * s2 * s2 - kg2 * s1 * s1),
                        norm * (g1 * s2 * s2 * s2 - kg2 * s1 * s1 * s1));
    }
  }
  if (rows.size() < std::max<std::size_t>(options.min_samples, 1)) {
    return inputError(fmt::format(
        "vignette estimation: {} usable samples (need {}): no pairs with a known exposure ratio, "
        "radial displacement >= {} and unsaturated values",
        rows.size(), options.min_samples, options.min_radial_displacement));
  }
  // How far out the samples reach: 99 % of them within observed_radius.
  double observed_radius = 0.0;
  const std::size_t within = rows.size() - rows.size() / 100;
  std::size_t count = 0;
  for (int b = 0; b <= kRadiusBins; ++b) {
    count += radius_hist[static_cast<std::size_t>(b)];
    if (count >= within) {
      observed_radius = std::min(1.0, static_cast<double>(b + 1) / kRadiusBins);
      break;
    }
  }
  const Eigen::Index terms = observed_radius >= options.full_model_radius ? 3 : 2;
  const auto n = static_cast<Eigen::Index>(rows.size());
  Eigen::MatrixXd A(n, terms);
  Eigen::VectorXd a(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto& row = rows[static_cast<std::size_t>(i)];
    a[i] = row[0];
    A.row(i) = row.segment(1, terms);
  }
  // Constraints C v <= d: V'(R) / (2R) = v1 + 2 v2 s + 3 v3 s^2 <= 0 for s = R^2 on a grid, and
  // -(v1 + v2 + v3) <= 1 - min_corner (V(1) >= min_corner); the v3 column only with three terms.
  const int m = options.grid_points;
  Eigen::MatrixXd C(m + 1, terms);
  Eigen::VectorXd d(m + 1);
  for (int i = 0; i < m; ++i) {
    const double s = static_cast<double>(i) / (m - 1);
    const Eigen::RowVector3d row(1.0, 2.0 * s, 3.0 * s * s);
    C.row(i) = row.head(terms);
    d[i] = 0.0;
  }
  C.row(m).setConstant(-1.0);
  d[m] = 1.0 - options.min_corner;
  // Strictly feasible start: V = 1 - 0.01 R^2.
  Eigen::VectorXd start = Eigen::VectorXd::Zero(terms);
  start[0] = -0.01;
  Eigen::VectorXd v = start;
  Eigen::VectorXd w = Eigen::VectorXd::Ones(n);
  Eigen::VectorXd r(n);
  for (int it = 0; it < options.irls_iterations; ++it) {
    const Eigen::MatrixXd H = A.transpose() * w.asDiagonal() * A;
    const Eigen::VectorXd f = A.transpose() * (w.asDiagonal() * a);
    // Restart slightly inside: the previous optimum may sit on a constraint.
    const Eigen::VectorXd x0 = 0.9 * v + 0.1 * start;
    auto solved = detail::solveBarrierQp(H, f, C, d, x0);
    if (!solved) {
      return tl::unexpected(solved.error());
    }
    v = *solved;
    r = a + A * v;
    for (Eigen::Index i = 0; i < n; ++i) {
      w[i] = 1.0 / std::max(std::abs(r[i]), options.l1_epsilon);
    }
  }
  const auto model_of = [terms](const Eigen::VectorXd& x) {
    return VignetteModel{x[0], x[1], terms == 3 ? x[2] : 0.0};
  };
  VignetteModel model = model_of(v);
  // The grid bounds V' only at its points; blend towards the strictly physical start if needed.
  for (const double alpha : {0.0, 1e-3, 1e-2, 1e-1, 1.0}) {
    model = model_of((1.0 - alpha) * v + alpha * start);
    if (model.physical()) {
      break;
    }
  }
  double relative_sum = 0.0;
  for (Eigen::Index i = 0; i < n; ++i) {
    relative_sum += std::abs(r[i]) * to_relative[static_cast<std::size_t>(i)];
  }
  VignetteFit fit{model, rows.size(), relative_sum / static_cast<double>(n), observed_radius,
                  static_cast<int>(terms)};
  return fit;
}

double vignetteRmse(const VignetteModel& a, const VignetteModel& b, double max_radius) {
  constexpr int kSteps = 1000;
  double s = 0.0;
  for (int i = 0; i <= kSteps; ++i) {
    const double x = max_radius * static_cast<double>(i) / kSteps;
    const double e = a(x) - b(x);
    s += e * e;
  }
  return std::sqrt(s / (kSteps + 1));
}

}  // namespace lumaslam::photometric
