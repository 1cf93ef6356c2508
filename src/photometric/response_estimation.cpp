#include "photometric/response_estimation.h"

#include <algorithm>
#include <array>
#include <cmath>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <fmt/format.h>

#include "photometric/detail/constrained_lsq.h"
#include "photometric/detail/robust.h"

namespace lumaslam::photometric {
namespace {

struct Sample {
  double x1;  // M1 / 255
  double x2;  // M2 / 255
  double k;
};

bool usableRatio(double k, const ResponseEstimationOptions& o) {
  return std::isfinite(k) && k > 0.0 && (k <= o.max_ratio_below_one || k >= o.min_ratio_above_one);
}

// Also drops samples whose order contradicts k (g increasing: k > 1 needs M1 > M2), beyond a
// noise margin: such a sample is a mismatch whatever the curve is.
bool usablePair(const PixelPair& p, double k, const ResponseEstimationOptions& o) {
  const bool order_ok = k > 1.0 ? p.m1 >= p.m2 - o.order_margin : p.m1 <= p.m2 + o.order_margin;
  return order_ok && p.m1 >= o.min_value && p.m1 <= o.max_value && p.m2 >= o.min_value &&
         p.m2 <= o.max_value &&
         static_cast<double>(std::abs(p.r1 - p.r2)) <= o.max_radial_displacement;
}

std::vector<Sample> collectSamples(std::span<const PairSet> sets,
                                   const ResponseEstimationOptions& o) {
  std::vector<Sample> out;
  out.reserve(countResponseSamples(sets, o));
  for (const PairSet& set : sets) {
    if (!usableResponseSet(set, o)) {
      continue;
    }
    for (const PixelPair& p : set.pairs) {
      if (usablePair(p, set.k, o)) {
        const double kv =
            set.k * o.vignette(static_cast<double>(p.r1)) / o.vignette(static_cast<double>(p.r2));
        out.push_back({static_cast<double>(p.m1) / 255.0, static_cast<double>(p.m2) / 255.0, kv});
      }
    }
  }
  return out;
}

Result<std::vector<Sample>> checkedSamples(std::span<const PairSet> sets,
                                           const ResponseEstimationOptions& o) {
  if (!(o.min_value < o.max_value) || o.irls_iterations < 1) {
    return usageError("response estimation: bad options (value range or IRLS iterations)");
  }
  std::vector<Sample> samples = collectSamples(sets, o);
  if (samples.size() < std::max<std::size_t>(o.min_samples, 1)) {
    return inputError(fmt::format(
        "response estimation: {} usable samples (need {}): no pairs with k <= {} or k >= {}, "
        "radial displacement <= {} and unsaturated values ({} pairs dropped by the sign test: "
        "their pictures contradict k)",
        samples.size(), o.min_samples, o.max_ratio_below_one, o.min_ratio_above_one,
        o.max_radial_displacement, countOrderRejectedSets(sets, o)));
  }
  return samples;
}

// Huber weights of the residuals r (already scaled by the form weight), in robust sigmas.
void huberWeights(const std::vector<double>& r, double huber_k, std::vector<double>& scratch,
                  std::vector<double>& w) {
  const double sigma = std::max(detail::madSigma(r, scratch), 1e-12);
  w.resize(r.size());
  for (std::size_t i = 0; i < r.size(); ++i) {
    const double u = std::abs(r[i]) / sigma;
    // Huber near the fit, Cauchy-like descent far from it (gross mismatches lose their say).
    const double huber = u <= huber_k ? 1.0 : huber_k / u;
    const double far = u / (4.0 * huber_k);
    w[i] = huber / (1.0 + far * far);
  }
}

double rms(const std::vector<double>& r) {
  double s = 0.0;
  for (const double v : r) {
    s += v * v;
  }
  return r.empty() ? 0.0 : std::sqrt(s / static_cast<double>(r.size()));
}

// Linear interpolation of a function sampled uniformly on [0, 1].
double sampleAt(const std::vector<double>& f, double x) {
  const double t = std::clamp(x, 0.0, 1.0) * static_cast<double>(f.size() - 1);
  const auto i = std::min(static_cast<std::size_t>(t), f.size() - 2);
  const double w = t - static_cast<double>(i);
  return f[i] + w * (f[i + 1] - f[i]);
}

// Slope of a function sampled uniformly on [0, 1], over +-4 samples around x (smooths the
// piecewise-linear kinks).
double slopeAt(const std::vector<double>& f, double x) {
  const double h = 4.0 / static_cast<double>(f.size() - 1);
  const double lo = std::max(x - h, 0.0);
  const double hi = std::min(x + h, 1.0);
  return (sampleAt(f, hi) - sampleAt(f, lo)) / (hi - lo);
}

}  // namespace

OrderAgreement orderAgreement(const PairSet& set, const ResponseEstimationOptions& options) {
  OrderAgreement a;
  const bool brighter_first = set.k > 1.0;
  for (const PixelPair& p : set.pairs) {
    if (p.m1 < options.min_value || p.m1 > options.max_value || p.m2 < options.min_value ||
        p.m2 > options.max_value) {
      continue;
    }
    if (p.m1 == p.m2) {
      ++a.ties;
    } else if ((p.m1 > p.m2) == brighter_first) {
      ++a.agree;
    } else {
      ++a.contra;
    }
  }
  return a;
}

bool usableResponseSet(const PairSet& set, const ResponseEstimationOptions& options) {
  if (!usableRatio(set.k, options)) {
    return false;
  }
  if (options.min_order_agreement < 0.0) {
    return true;
  }
  const OrderAgreement a = orderAgreement(set, options);
  return a.agree + a.contra >= options.min_decisive_samples &&
         a.score() >= options.min_order_agreement;
}

std::size_t countOrderRejectedSets(std::span<const PairSet> sets,
                                   const ResponseEstimationOptions& options) {
  std::size_t n = 0;
  for (const PairSet& set : sets) {
    n += usableRatio(set.k, options) && !usableResponseSet(set, options) ? 1 : 0;
  }
  return n;
}

std::size_t countResponseSamples(std::span<const PairSet> sets,
                                 const ResponseEstimationOptions& options) {
  std::size_t n = 0;
  for (const PairSet& set : sets) {
    if (!usableResponseSet(set, options)) {
      continue;
    }
    for (const PixelPair& p : set.pairs) {
      n += usablePair(p, set.k, options) ? 1 : 0;
    }
  }
  return n;
}

ObservedLevels observedResponseLevels(std::span<const PairSet> sets,
                                      const ResponseEstimationOptions& options,
                                      double tail_fraction) {
  std::array<std::size_t, 256> hist{};
  std::size_t n = 0;
  const auto level = [](float m) {
    return static_cast<std::size_t>(std::clamp(static_cast<int>(std::lround(m)), 0, 255));
  };
  for (const PairSet& set : sets) {
    if (!usableResponseSet(set, options)) {
      continue;
    }
    for (const PixelPair& p : set.pairs) {
      if (usablePair(p, set.k, options)) {
        ++hist[level(p.m1)];
        ++hist[level(p.m2)];
        n += 2;
      }
    }
  }
  ObservedLevels r;
  r.values = n;
  if (n == 0) {
    return r;
  }
  const auto tail =
      static_cast<std::size_t>(std::clamp(tail_fraction, 0.0, 0.5) * static_cast<double>(n));
  std::size_t below = 0;
  for (int m = 0; m < 256; ++m) {
    below += hist[static_cast<std::size_t>(m)];
    if (below > tail) {
      r.lo = m;
      break;
    }
  }
  std::size_t above = 0;
  for (int m = 255; m >= 0; --m) {
    above += hist[static_cast<std::size_t>(m)];
    if (above > tail) {
      r.hi = m;
      break;
    }
  }
  return r;
}

Result<ResponseFit> estimateResponse(std::span<const PairSet> sets,
                                     const ResponseEstimationOptions& options,
                                     const InvEmorModel* basis) {
  if (options.model == ResponseModelKind::Quadratic) {
    return estimateQuadraticResponse(sets, options);
  }
  if (basis == nullptr) {
    return usageError("response estimation: the EMoR model needs the invemor.txt basis");
  }
  return estimateEmorResponse(sets, *basis, options);
}

Result<ResponseFit> estimateQuadraticResponse(std::span<const PairSet> sets,
                                              const ResponseEstimationOptions& options) {
  auto samples = checkedSamples(sets, options);
  if (!samples) {
    return tl::unexpected(samples.error());
  }
  const std::size_t n = samples->size();
  // g(x) = x + c2 (x^2 - x); residual g(x1) - k g(x2) = a + c2 b.
  std::vector<double> a(n);
  std::vector<double> b(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Sample& s = (*samples)[i];
    a[i] = s.x1 - s.k * s.x2;
    b[i] = (s.x1 * s.x1 - s.x1) - s.k * (s.x2 * s.x2 - s.x2);
  }
  // g' = 1 - c2 + 2 c2 x > 0 on [0, 1]  <=>  |c2| < 1; keep a margin.
  const double c2_limit = 1.0 - std::clamp(options.min_slope, 1e-6, 0.5);
  std::vector<double> form(n, 1.0);
  std::vector<double> robust(n, 1.0);
  std::vector<double> r(n);
  std::vector<double> z(n);
  std::vector<double> scratch;
  double c2 = 0.0;
  for (int it = 0; it < options.irls_iterations; ++it) {
    double num = 0.0;
    double den = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      const double w = form[i] * robust[i];
      num += w * a[i] * b[i];
      den += w * b[i] * b[i];
    }
    if (options.residual == ResidualForm::NoiseWeighted && it > 0) {
      // Bias correction as in the EMoR fit: g' = 1 + c2 (2x - 1), so p = 1, q = 2x - 1.
      double s2 = 0.0;
      double wsum = 0.0;
      double hn = 0.0;
      double fnum = 0.0;
      for (std::size_t i = 0; i < n; ++i) {
        s2 += robust[i] * r[i] * r[i];
        wsum += robust[i];
      }
      s2 /= std::max(wsum, 1e-300);
      for (std::size_t i = 0; i < n; ++i) {
        const Sample& s = (*samples)[i];
        const double w = form[i] * robust[i];
        const double q1 = 2.0 * s.x1 - 1.0;
        const double q2 = 2.0 * s.x2 - 1.0;
        hn += w * (q1 * q1 + s.k * s.k * q2 * q2);
        fnum += w * (q1 + s.k * s.k * q2);
      }
      for (int halving = 0; halving < 10; ++halving) {
        const double scale = std::ldexp(1.0, -halving);
        if (den - scale * s2 * hn > 0.0) {
          den -= scale * s2 * hn;
          num -= scale * s2 * fnum;
          break;
        }
      }
    }
    if (!(den > 0.0)) {
      return inputError("response estimation: samples do not constrain the quadratic term");
    }
    c2 = std::clamp(-num / den, -c2_limit, c2_limit);
    for (std::size_t i = 0; i < n; ++i) {
      const Sample& s = (*samples)[i];
      if (options.residual == ResidualForm::Relative) {
        const double g1 = s.x1 + c2 * (s.x1 * s.x1 - s.x1);
        const double g2 = s.x2 + c2 * (s.x2 * s.x2 - s.x2);
        const double half = 0.5 * (g1 + s.k * g2);
        form[i] = 1.0 / std::max(half * half, 1e-12);
      } else if (options.residual == ResidualForm::NoiseWeighted) {
        const double d1 = 1.0 + c2 * (2.0 * s.x1 - 1.0);
        const double d2 = 1.0 + c2 * (2.0 * s.x2 - 1.0);
        form[i] = 1.0 / std::max(d1 * d1 + s.k * s.k * d2 * d2, 1e-12);
      }
      r[i] = (a[i] + c2 * b[i]) * std::sqrt(form[i]);
      // Robust weights from the residual in noise units, whatever the residual form: the
      // absolute residuals of dark samples are tiny, which would make every bright one an
      // "outlier" to a single MAD scale.
      const double d1 = 1.0 + c2 * (2.0 * s.x1 - 1.0);
      const double d2 = 1.0 + c2 * (2.0 * s.x2 - 1.0);
      z[i] = (a[i] + c2 * b[i]) / std::sqrt(std::max(d1 * d1 + s.k * s.k * d2 * d2, 1e-12));
    }
    huberWeights(z, options.huber_k, scratch, robust);
  }
  std::array<float, 256> g{};
  for (std::size_t m = 0; m < 256; ++m) {
    const double x = static_cast<double>(m) / 255.0;
    g[m] = static_cast<float>(x + c2 * (x * x - x));
  }
  auto response = Response::fromInverse(g, "quadratic response fit");
  if (!response) {
    return tl::unexpected(response.error());
  }
  ResponseFit fit{*response, ResponseModelKind::Quadratic, {0.0, 1.0 - c2, c2}, n, rms(r)};
  return fit;
}

Result<ResponseFit> estimateEmorResponse(std::span<const PairSet> sets, const InvEmorModel& basis,
                                         const ResponseEstimationOptions& options) {
  const std::size_t nb = basis.b.size();
  const int n_coeffs = options.emor_coefficients;
  if (n_coeffs < 1 || static_cast<std::size_t>(n_coeffs) > basis.hinv.size()) {
    return usageError(fmt::format("response estimation: {} EMoR coefficients, the basis has {}",
                                  n_coeffs, basis.hinv.size()));
  }
  if (nb < 16 || basis.g0.size() != nb) {
    return usageError("response estimation: malformed inverse EMoR basis");
  }
  for (std::size_t i = 0; i < nb; ++i) {
    if (std::abs(basis.b[i] - static_cast<double>(i) / static_cast<double>(nb - 1)) > 1e-5) {
      return usageError("response estimation: inverse EMoR samples B are not uniform on [0, 1]");
    }
  }
  auto samples = checkedSamples(sets, options);
  if (!samples) {
    return tl::unexpected(samples.error());
  }
  // Scale anchor. g(1) = 1 is pinned at the end of the range, where no sample is (saturation),
  // so a fit of g itself can shrink g over the observed range (the residuals are homogeneous of
  // degree 2 in g) and make up with a jump near 1. Fit G = s g instead, with G(x_a) = 1 at the
  // median sample value x_a; eliminating s = (1 - u^T d) / g0(x_a), u = hinv(x_a), makes G
  // affine in d: G = g0 / g0(x_a) + sum_j d_j (hinv_j - g0 u_j / g0(x_a)). Finally g = G / G(1).
  const auto nc = static_cast<Eigen::Index>(n_coeffs);
  std::vector<double> xs;
  xs.reserve(2 * samples->size());
  for (const Sample& smp : *samples) {
    xs.push_back(smp.x1);
    xs.push_back(smp.x2);
  }
  const double x_anchor = std::clamp(detail::medianInPlace(xs), 0.05, 0.95);
  const double g0_anchor = sampleAt(basis.g0, x_anchor);
  std::vector<double> base(nb);
  std::vector<std::vector<double>> hm(static_cast<std::size_t>(n_coeffs), std::vector<double>(nb));
  for (std::size_t i = 0; i < nb; ++i) {
    base[i] = basis.g0[i] / g0_anchor;
  }
  for (std::size_t j = 0; j < hm.size(); ++j) {
    const double u = sampleAt(basis.hinv[j], x_anchor);
    for (std::size_t i = 0; i < nb; ++i) {
      hm[j][i] = basis.hinv[j][i] - basis.g0[i] * u / g0_anchor;
    }
  }
  // Monotonicity at the 256 pixel levels (what Response needs): G((m + 1) / 255) - G(m / 255)
  // >= min_slope / 255 / g0(x_a), i.e. C d <= e.
  constexpr Eigen::Index kLevels = 256;
  Eigen::MatrixXd C(kLevels - 1, nc);
  Eigen::VectorXd d(kLevels - 1);
  for (Eigen::Index m = 0; m + 1 < kLevels; ++m) {
    const double x0 = static_cast<double>(m) / 255.0;
    const double x1 = static_cast<double>(m + 1) / 255.0;
    for (Eigen::Index j = 0; j < nc; ++j) {
      const auto& h = hm[static_cast<std::size_t>(j)];
      C(m, j) = -(sampleAt(h, x1) - sampleAt(h, x0));
    }
    d[m] = (sampleAt(base, x1) - sampleAt(base, x0)) - options.min_slope / 255.0 / g0_anchor;
  }
  if (!(d.minCoeff() > 0.0)) {
    return usageError("response estimation: the mean curve g0 is flatter than min_slope");
  }
  const std::size_t n = samples->size();
  // Residual g(x1) - k g(x2) = a + B c.
  Eigen::VectorXd a(static_cast<Eigen::Index>(n));
  Eigen::MatrixXd B(static_cast<Eigen::Index>(n), nc);
  for (std::size_t i = 0; i < n; ++i) {
    const Sample& s = (*samples)[i];
    const auto row = static_cast<Eigen::Index>(i);
    a[row] = sampleAt(base, s.x1) - s.k * sampleAt(base, s.x2);
    for (Eigen::Index j = 0; j < nc; ++j) {
      const auto& h = hm[static_cast<std::size_t>(j)];
      B(row, j) = sampleAt(h, s.x1) - s.k * sampleAt(h, s.x2);
    }
  }
  // Slopes g0'(x) = p and hinv_j'(x) = Q(., j) at the samples, for the noise model.
  Eigen::VectorXd p1(static_cast<Eigen::Index>(n));
  Eigen::VectorXd p2(static_cast<Eigen::Index>(n));
  Eigen::MatrixXd Q1(static_cast<Eigen::Index>(n), nc);
  Eigen::MatrixXd Q2(static_cast<Eigen::Index>(n), nc);
  for (std::size_t i = 0; i < n; ++i) {
    const Sample& s = (*samples)[i];
    const auto row = static_cast<Eigen::Index>(i);
    p1[row] = slopeAt(base, s.x1);
    p2[row] = slopeAt(base, s.x2);
    for (Eigen::Index j = 0; j < nc; ++j) {
      const auto& h = hm[static_cast<std::size_t>(j)];
      Q1(row, j) = slopeAt(h, s.x1);
      Q2(row, j) = slopeAt(h, s.x2);
    }
  }
  Eigen::VectorXd c = Eigen::VectorXd::Zero(nc);
  std::vector<double> form(n, 1.0);
  std::vector<double> robust(n, 1.0);
  std::vector<double> r(n);
  std::vector<double> z(n);
  std::vector<double> scratch;
  std::vector<double> g_curve(nb);
  for (int it = 0; it < options.irls_iterations; ++it) {
    Eigen::VectorXd w(static_cast<Eigen::Index>(n));
    for (std::size_t i = 0; i < n; ++i) {
      w[static_cast<Eigen::Index>(i)] = form[i] * robust[i];
    }
    Eigen::MatrixXd H = B.transpose() * w.asDiagonal() * B;
    Eigen::VectorXd f = B.transpose() * (w.asDiagonal() * a);
    H.diagonal().array() += options.ridge * H.trace() / static_cast<double>(nc) + 1e-15;
    if (options.residual == ResidualForm::NoiseWeighted && it > 0) {
      // Bias correction (FNS): subtract the expected noise part of the weighted cost,
      // s^2 sum w (g'(x1)^2 + k^2 g'(x2)^2), quadratic in c; s^2 from the last residuals.
      double s2 = 0.0;
      double wsum = 0.0;
      for (std::size_t i = 0; i < n; ++i) {
        s2 += robust[i] * r[i] * r[i];
        wsum += robust[i];
      }
      s2 /= std::max(wsum, 1e-300);
      Eigen::MatrixXd Hn = Eigen::MatrixXd::Zero(nc, nc);
      Eigen::VectorXd fn = Eigen::VectorXd::Zero(nc);
      for (std::size_t i = 0; i < n; ++i) {
        const auto row = static_cast<Eigen::Index>(i);
        const double wi = w[row];
        const double kk = (*samples)[i].k * (*samples)[i].k;
        Hn.noalias() += wi * (Q1.row(row).transpose() * Q1.row(row) +
                              kk * Q2.row(row).transpose() * Q2.row(row));
        fn.noalias() +=
            wi * (p1[row] * Q1.row(row).transpose() + kk * p2[row] * Q2.row(row).transpose());
      }
      // Keep the corrected objective convex: shrink the correction until H stays definite.
      for (int halving = 0; halving < 10; ++halving) {
        const double scale = std::ldexp(1.0, -halving);
        const Eigen::MatrixXd Hc = H - scale * s2 * Hn;
        Eigen::LLT<Eigen::MatrixXd> llt(Hc);
        if (llt.info() == Eigen::Success) {
          H = Hc;
          f -= scale * s2 * fn;
          break;
        }
      }
    }
    // Warm start strictly inside: the last optimum may sit on a constraint, d = 0 never does.
    auto solved = detail::solveBarrierQp(H, f, C, d, 0.9 * c);
    if (!solved) {
      solved = detail::solveBarrierQp(H, f, C, d, Eigen::VectorXd::Zero(nc));
    }
    if (!solved) {
      return tl::unexpected(solved.error());
    }
    c = *solved;
    for (std::size_t i = 0; i < nb; ++i) {
      double v = base[i];
      for (Eigen::Index j = 0; j < nc; ++j) {
        v += c[j] * hm[static_cast<std::size_t>(j)][i];
      }
      g_curve[i] = v;
    }
    const Eigen::VectorXd res = a + B * c;
    for (std::size_t i = 0; i < n; ++i) {
      const Sample& s = (*samples)[i];
      if (options.residual == ResidualForm::Relative) {
        const double half = 0.5 * (sampleAt(g_curve, s.x1) + s.k * sampleAt(g_curve, s.x2));
        form[i] = 1.0 / std::max(half * half, 1e-12);
      } else if (options.residual == ResidualForm::NoiseWeighted) {
        const double d1 = slopeAt(g_curve, s.x1);
        const double d2 = slopeAt(g_curve, s.x2);
        form[i] = 1.0 / std::max(d1 * d1 + s.k * s.k * d2 * d2, 1e-12);
      }
      r[i] = res[static_cast<Eigen::Index>(i)] * std::sqrt(form[i]);
      // Robust weights from the residual in noise units (see the quadratic fit).
      const double d1 = slopeAt(g_curve, s.x1);
      const double d2 = slopeAt(g_curve, s.x2);
      z[i] = res[static_cast<Eigen::Index>(i)] /
             std::sqrt(std::max(d1 * d1 + s.k * s.k * d2 * d2, 1e-12));
    }
    huberWeights(z, options.huber_k, scratch, robust);
  }
  // Back to g = G / G(1) = g0 + sum c_j hinv_j, c = d / s.
  const double scale = g_curve.back();
  if (!(scale > 0.0)) {
    return makeError(ErrorKind::Internal, "response estimation: fitted curve has no scale");
  }
  std::array<float, 256> g{};
  for (std::size_t m = 0; m < 256; ++m) {
    g[m] = static_cast<float>(sampleAt(g_curve, static_cast<double>(m) / 255.0) / scale);
  }
  c /= scale;
  auto response = Response::fromInverse(g, "EMoR response fit");
  if (!response) {
    return tl::unexpected(response.error());
  }
  ResponseFit fit{*response, ResponseModelKind::Emor, std::vector<double>(c.data(), c.data() + nc),
                  n, rms(r)};
  return fit;
}

Result<ResponseFit> estimateForwardEmorResponse(std::span<const PairSet> sets,
                                                const EmorModel& model,
                                                const ResponseEstimationOptions& options) {
  const int nc = options.emor_coefficients;
  if (nc < 1 || static_cast<std::size_t>(nc) > model.h.size()) {
    return usageError(fmt::format("response estimation: {} EMoR coefficients, the model has {}", nc,
                                  model.h.size()));
  }
  auto all = checkedSamples(sets, options);
  if (!all) {
    return tl::unexpected(all.error());
  }
  // An even subsample (the fit's cost is linear in the samples; 4e4 pin 5 coefficients well).
  std::vector<Sample> samples;
  const std::size_t cap = std::max<std::size_t>(options.max_forward_samples, 1);
  const std::size_t stride = (all->size() + cap - 1) / cap;
  samples.reserve(all->size() / std::max<std::size_t>(stride, 1) + 1);
  for (std::size_t i = 0; i < all->size(); i += std::max<std::size_t>(stride, 1)) {
    samples.push_back((*all)[i]);
  }
  const std::size_t n = samples.size();
  const auto ncs = static_cast<std::size_t>(nc);
  // Residuals (in units of the 8-bit range) of the curve with coefficients c into r (2n);
  // false when c gives no valid (strictly increasing) response.
  const auto residuals = [&](const std::vector<double>& c, std::vector<double>& r) {
    auto resp = Response::fromEmor(model, c);
    if (!resp) {
      return false;
    }
    r.resize(2 * n);
    for (std::size_t i = 0; i < n; ++i) {
      const Sample& s = samples[i];
      const double g1 = static_cast<double>(resp->inverse(static_cast<float>(255.0 * s.x1)));
      const double g2 = static_cast<double>(resp->inverse(static_cast<float>(255.0 * s.x2)));
      const double p1 = static_cast<double>(resp->forward(static_cast<float>(s.k * g2))) / 255.0;
      const double p2 = static_cast<double>(resp->forward(static_cast<float>(g1 / s.k))) / 255.0;
      r[2 * i] = s.x1 - p1;
      r[2 * i + 1] = s.x2 - p2;
    }
    return true;
  };
  std::vector<double> c(ncs, 0.0);
  std::vector<double> r;
  if (!residuals(c, r)) {
    return usageError("response estimation: the EMoR mean curve is not a valid response");
  }
  std::vector<double> w(2 * n, 1.0);
  std::vector<double> scratch;
  const auto cost = [&](const std::vector<double>& res) {
    double sum = 0.0;
    for (std::size_t i = 0; i < res.size(); ++i) {
      sum += w[i] * res[i] * res[i];
    }
    return sum;
  };
  std::vector<double> rp;
  std::vector<double> trial(ncs);
  Eigen::MatrixXd J(static_cast<Eigen::Index>(2 * n), nc);
  double lambda = 1e-3;
  constexpr double kStep = 1e-4;
  for (int it = 0; it < options.forward_iterations; ++it) {
    huberWeights(r, options.huber_k, scratch, w);
    const double c0 = cost(r);
    for (std::size_t j = 0; j < ncs; ++j) {
      std::vector<double> cj = c;
      cj[j] += kStep;
      if (!residuals(cj, rp)) {
        cj[j] = c[j] - kStep;
        if (!residuals(cj, rp)) {
          return inputError("response estimation: EMoR fit at the edge of the valid curves");
        }
        for (std::size_t i = 0; i < 2 * n; ++i) {
          J(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) = (r[i] - rp[i]) / kStep;
        }
        continue;
      }
      for (std::size_t i = 0; i < 2 * n; ++i) {
        J(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) = (rp[i] - r[i]) / kStep;
      }
    }
    const Eigen::Map<const Eigen::VectorXd> wv(w.data(), static_cast<Eigen::Index>(2 * n));
    const Eigen::Map<const Eigen::VectorXd> rv(r.data(), static_cast<Eigen::Index>(2 * n));
    const Eigen::MatrixXd H = J.transpose() * wv.asDiagonal() * J;
    const Eigen::VectorXd grad = J.transpose() * (wv.asDiagonal() * rv);
    bool accepted = false;
    for (int tries = 0; tries < 8 && !accepted; ++tries) {
      Eigen::MatrixXd A = H;
      A.diagonal() += lambda * H.diagonal() + Eigen::VectorXd::Constant(nc, 1e-12);
      const Eigen::VectorXd step = A.ldlt().solve(-grad);
      for (std::size_t j = 0; j < ncs; ++j) {
        trial[j] = c[j] + step[static_cast<Eigen::Index>(j)];
      }
      if (residuals(trial, rp) && cost(rp) < c0) {
        c = trial;
        r.swap(rp);
        lambda = std::max(lambda * 0.3, 1e-7);
        accepted = true;
      } else {
        lambda *= 10.0;
      }
    }
    if (!accepted) {
      break;  // converged (or no better valid curve nearby)
    }
  }
  auto response = Response::fromEmor(model, c);
  if (!response) {
    return tl::unexpected(response.error());
  }
  ResponseFit fit{*response, ResponseModelKind::Emor, c, n, rms(r)};
  return fit;
}

double responseRmse(const Response& a, const Response& b) {
  double s = 0.0;
  for (std::size_t m = 0; m < 256; ++m) {
    const double e =
        static_cast<double>(a.inverseTable()[m]) - static_cast<double>(b.inverseTable()[m]);
    s += e * e;
  }
  return std::sqrt(s / 256.0);
}

}  // namespace lumaslam::photometric
