#include "photometric/exposure_estimation.h"

#include <cmath>

#include <fmt/format.h>

#include "photometric/detail/robust.h"

namespace lumaslam::photometric {

Result<RatioEstimate> estimateExposureRatio(std::span<const PixelPair> pairs,
                                            const Response& response, const VignetteModel& vignette,
                                            const RatioOptions& options,
                                            std::vector<double>* workspace) {
  if (!(options.min_value < options.max_value) || !(options.trim >= 0.0 && options.trim < 0.5)) {
    return usageError("exposure ratio: bad options (value range or trim fraction)");
  }
  std::vector<double> local;
  std::vector<double>& logs = workspace != nullptr ? *workspace : local;
  logs.clear();
  // g(M) may be 0 for dark values of a steep curve: such samples carry no ratio and are skipped.
  for (const PixelPair& p : pairs) {
    if (p.m1 < options.min_value || p.m1 > options.max_value || p.m2 < options.min_value ||
        p.m2 > options.max_value || !(static_cast<double>(p.r1) <= options.max_radius) ||
        !(static_cast<double>(p.r2) <= options.max_radius)) {
      continue;
    }
    const auto g1 = static_cast<double>(response.inverse(p.m1));
    const auto g2 = static_cast<double>(response.inverse(p.m2));
    const double v1 = vignette(static_cast<double>(p.r1));
    const double v2 = vignette(static_cast<double>(p.r2));
    if (!(g1 > 0.0 && g2 > 0.0 && v1 > 0.0 && v2 > 0.0)) {
      continue;
    }
    logs.push_back(std::log(g1 * v2 / (g2 * v1)));
  }
  const std::size_t n = logs.size();
  if (n < std::max<std::size_t>(options.min_samples, 1)) {
    return inputError(fmt::format(
        "exposure ratio: {} usable samples (need {}) within radius {} and values [{}, {}]", n,
        options.min_samples, options.max_radius, options.min_value, options.max_value));
  }
  RatioEstimate out;
  out.samples_used = n;
  double mean_ratio = 0.0;
  for (const double l : logs) {
    mean_ratio += std::exp(l);
  }
  mean_ratio /= static_cast<double>(n);
  switch (options.average) {
    case RatioAverage::TrimmedLogMean:
      out.k = std::exp(detail::trimmedMeanInPlace(logs, options.trim));
      break;
    case RatioAverage::Median:
      out.k = std::exp(detail::medianInPlace(logs));
      break;
    case RatioAverage::Mean:
      out.k = mean_ratio;
      break;
  }
  // MAD last: it overwrites the log ratios with their absolute deviations.
  const double med = detail::medianInPlace(logs);
  for (double& l : logs) {
    l = std::abs(l - med);
  }
  out.log_spread = 1.4826 * detail::medianInPlace(logs);
  out.relative_standard_error = out.log_spread / std::sqrt(static_cast<double>(n));
  return out;
}

}  // namespace lumaslam::photometric
