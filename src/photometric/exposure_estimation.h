#pragma once
// Exposure ratio k = e1 / e2 of a frame pair from its correspondences, for cameras without
// exposure metadata (DESIGN.md §4): a robust mean of g(M1) V(R2) / (g(M2) V(R1)) (the paper's
// eq. 3) over near-centre samples, where an imperfect vignette estimate matters least, with a
// spread and a standard error so that the caller can flag a weak estimate. The same statistic,
// over all radii, is the validation's re-prediction (validation.h).
//
// Averages: the trimmed mean of the log ratios (default: symmetric in frames 1 and 2, immune to
// a few mismatches), their median, or eq. 3's plain mean of the ratios.
//
// Thread-safety: pure functions (the optional workspace belongs to the caller).

#include <cstddef>
#include <limits>
#include <span>
#include <vector>

#include "core/error.h"
#include "photometric/response.h"
#include "photometric/samples.h"
#include "photometric/vignette.h"

namespace lumaslam::photometric {

enum class RatioAverage { TrimmedLogMean, Median, Mean };

struct RatioOptions {
  double max_radius = 0.5;  // samples with r1 or r2 above this are skipped
  float min_value = 3.0F;   // samples with M1 or M2 outside [min, max] are skipped
  float max_value = 252.0F;
  RatioAverage average = RatioAverage::TrimmedLogMean;
  double trim = 0.2;  // fraction dropped at each end (TrimmedLogMean)
  std::size_t min_samples = 20;
};

struct RatioEstimate {
  double k = std::numeric_limits<double>::quiet_NaN();
  double log_spread = 0.0;               // robust sigma (MAD) of log ratios: per-sample scatter
  double relative_standard_error = 0.0;  // ~ log_spread / sqrt(n): uncertainty of k, relative
  std::size_t samples_used = 0;
};

// Fails (input error) with fewer than min_samples usable samples. `workspace`, when given, is
// reused for the per-sample ratios (no allocation once it has grown).
Result<RatioEstimate> estimateExposureRatio(std::span<const PixelPair> pairs,
                                            const Response& response, const VignetteModel& vignette,
                                            const RatioOptions& options = {},
                                            std::vector<double>* workspace = nullptr);

}  // namespace lumaslam::photometric
