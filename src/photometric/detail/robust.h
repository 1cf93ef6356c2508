#pragma once
// Internal: small robust statistics shared by the photometric estimators (median, MAD sigma,
// trimmed mean). They reorder a caller-provided scratch copy, never the input.
//
// Thread-safety: pure functions.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <span>
#include <vector>

namespace lumaslam::photometric::detail {

// Median of v; v is reordered. NaN for an empty span.
inline double medianInPlace(std::span<double> v) {
  if (v.empty()) {
    return std::nan("");
  }
  const std::size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid), v.end());
  const double hi = v[mid];
  if (v.size() % 2 == 1) {
    return hi;
  }
  const double lo = *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid));
  return 0.5 * (lo + hi);
}

// 1.4826 x median absolute deviation from the median (a Gaussian's sigma); scratch is resized.
inline double madSigma(std::span<const double> v, std::vector<double>& scratch) {
  scratch.assign(v.begin(), v.end());
  const double med = medianInPlace(scratch);
  for (double& x : scratch) {
    x = std::abs(x - med);
  }
  return 1.4826 * medianInPlace(scratch);
}

// Mean of v after dropping the lowest and highest `trim` fraction (0 <= trim < 0.5); v is sorted.
inline double trimmedMeanInPlace(std::span<double> v, double trim) {
  if (v.empty()) {
    return std::nan("");
  }
  std::sort(v.begin(), v.end());
  const auto drop =
      static_cast<std::size_t>(std::clamp(trim, 0.0, 0.49) * static_cast<double>(v.size()));
  double s = 0.0;
  for (std::size_t i = drop; i < v.size() - drop; ++i) {
    s += v[i];
  }
  return s / static_cast<double>(v.size() - 2 * drop);
}

}  // namespace lumaslam::photometric::detail
