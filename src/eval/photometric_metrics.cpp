#include "eval/photometric_metrics.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <string>

#include <fmt/format.h>

namespace lumaslam::eval {
namespace {

Result<void> checkCurve(const io::InverseResponse& g, const char* which) {
  const auto lo = static_cast<double>(g.front());
  const auto hi = static_cast<double>(g.back());
  if (!(hi > 0.0) || !(hi > lo) || !std::isfinite(lo) || !std::isfinite(hi)) {
    return inputError(fmt::format(
        "{} inverse response: g(0) = {}, g(255) = {}; needs g(255) > 0 and g(255) > g(0)", which,
        lo, hi));
  }
  return ok();
}

}  // namespace

Result<ResponseErrors> responseErrors(const io::InverseResponse& est,
                                      const io::InverseResponse& truth, int observed_lo,
                                      int observed_hi) {
  if (auto r = checkCurve(est, "estimated"); !r) {
    return tl::unexpected(r.error());
  }
  if (auto r = checkCurve(truth, "true"); !r) {
    return tl::unexpected(r.error());
  }
  const auto e0 = static_cast<double>(est.front());
  const auto e255 = static_cast<double>(est.back());
  const auto t0 = static_cast<double>(truth.front());
  const auto t255 = static_cast<double>(truth.back());
  double sq_scale = 0.0;
  double sq_affine = 0.0;
  for (std::size_t k = 0; k < est.size(); ++k) {
    const auto e = static_cast<double>(est[k]);
    const auto t = static_cast<double>(truth[k]);
    const double d_scale = e / e255 - t / t255;
    const double d_affine = (e - e0) / (e255 - e0) - (t - t0) / (t255 - t0);
    sq_scale += d_scale * d_scale;
    sq_affine += d_affine * d_affine;
  }
  const auto n = static_cast<double>(est.size());
  // The scale-normalised true curve spans (g(255) - g(0)) / g(255): 1 when g(0) = 0.
  const double range = (t255 - t0) / t255;
  ResponseErrors r;
  r.rmse_pct = 100.0 * std::sqrt(sq_scale / n) / range;
  r.rmse_affine_pct = 100.0 * std::sqrt(sq_affine / n);
  if (observed_lo >= 0) {
    const int last = static_cast<int>(est.size()) - 1;
    if (observed_hi <= observed_lo || observed_hi > last) {
      return inputError(fmt::format("observed levels [{}, {}]: need 0 <= lo < hi <= {}",
                                    observed_lo, observed_hi, last));
    }
    // Best s for s e/e255 ~ t/t255 over [lo, hi] (closed-form least squares).
    double et = 0.0;
    double ee = 0.0;
    for (int m = observed_lo; m <= observed_hi; ++m) {
      const double e = static_cast<double>(est[static_cast<std::size_t>(m)]) / e255;
      const double t = static_cast<double>(truth[static_cast<std::size_t>(m)]) / t255;
      et += e * t;
      ee += e * e;
    }
    const double s = ee > 0.0 ? et / ee : 1.0;
    double sq = 0.0;
    for (int m = observed_lo; m <= observed_hi; ++m) {
      const double d = s * static_cast<double>(est[static_cast<std::size_t>(m)]) / e255 -
                       static_cast<double>(truth[static_cast<std::size_t>(m)]) / t255;
      sq += d * d;
    }
    // In % of what the true curve spans over those levels (not of its whole range, which
    // would make a short observed range look accurate by its shortness).
    const double span = static_cast<double>(truth[static_cast<std::size_t>(observed_hi)] -
                                            truth[static_cast<std::size_t>(observed_lo)]) /
                        t255;
    if (!(span > 0.0)) {
      return inputError(fmt::format("observed levels [{}, {}]: the true curve is flat there",
                                    observed_lo, observed_hi));
    }
    r.rmse_observed_pct =
        100.0 * std::sqrt(sq / static_cast<double>(observed_hi - observed_lo + 1)) / span;
    r.observed_lo = observed_lo;
    r.observed_hi = observed_hi;
  }
  return r;
}

namespace {

// RMSE in % over every pixel, or over those within max_radius (R as photometric/vignette.h
// defines it: 1 at the corner pixels' centres; eval does not depend on the photometric library).
Result<double> vignetteRmse(ImageView<const float> est, ImageView<const float> truth,
                            std::optional<double> max_radius) {
  if (est.empty() || truth.empty()) {
    return inputError("vignette: empty image");
  }
  if (est.width() != truth.width() || est.height() != truth.height()) {
    return inputError(fmt::format("vignette: the estimate is {}x{} but the truth is {}x{}",
                                  est.width(), est.height(), truth.width(), truth.height()));
  }
  if (max_radius && !(*max_radius > 0.0 && *max_radius <= 1.0)) {
    return inputError(fmt::format("vignette: observed radius {} is not in (0, 1]", *max_radius));
  }
  const double cx = 0.5 * (est.width() - 1);
  const double cy = 0.5 * (est.height() - 1);
  const double corner = std::hypot(cx, cy);
  const double limit = max_radius ? *max_radius * (corner > 0.0 ? corner : 1.0) : 0.0;
  double sq = 0.0;
  std::size_t n = 0;
  for (int y = 0; y < est.height(); ++y) {
    for (int x = 0; x < est.width(); ++x) {
      if (max_radius && std::hypot(x - cx, y - cy) > limit) {
        continue;
      }
      const double d = static_cast<double>(est(x, y)) - static_cast<double>(truth(x, y));
      sq += d * d;
      ++n;
    }
  }
  return n > 0 ? 100.0 * std::sqrt(sq / static_cast<double>(n)) : 0.0;
}

}  // namespace

Result<double> vignetteRmsePct(ImageView<const float> est, ImageView<const float> truth) {
  return vignetteRmse(est, truth, std::nullopt);
}

Result<double> vignetteRmseWithinPct(ImageView<const float> est, ImageView<const float> truth,
                                     double max_radius) {
  return vignetteRmse(est, truth, max_radius);
}

Result<ExposureErrors> exposureErrors(std::span<const double> est_ms,
                                      std::span<const double> truth_ms) {
  if (est_ms.empty() || est_ms.size() != truth_ms.size()) {
    return inputError(fmt::format("exposures: {} estimated and {} true values to compare",
                                  est_ms.size(), truth_ms.size()));
  }
  double log_sum = 0.0;
  for (std::size_t i = 0; i < est_ms.size(); ++i) {
    if (!(est_ms[i] > 0.0) || !(truth_ms[i] > 0.0) || !std::isfinite(est_ms[i]) ||
        !std::isfinite(truth_ms[i])) {
      return inputError(fmt::format(
          "exposures: frame {} has estimated {} ms and true {} ms; both must be positive", i,
          est_ms[i], truth_ms[i]));
    }
    log_sum += std::log(truth_ms[i] / est_ms[i]);
  }
  const auto n = static_cast<double>(est_ms.size());
  ExposureErrors r;
  r.count = est_ms.size();
  r.scale = std::exp(log_sum / n);
  double sq = 0.0;
  for (std::size_t i = 0; i < est_ms.size(); ++i) {
    const double d = r.scale * est_ms[i] / truth_ms[i] - 1.0;
    sq += d * d;
    r.max_pct = std::max(r.max_pct, 100.0 * std::abs(d));
  }
  r.rmse_pct = 100.0 * std::sqrt(sq / n);
  return r;
}

}  // namespace lumaslam::eval
