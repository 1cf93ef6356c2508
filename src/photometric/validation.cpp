#include "photometric/validation.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "photometric/detail/robust.h"

namespace lumaslam::photometric {

RatioOptions validationRatioOptions() {
  RatioOptions o;
  o.max_radius = std::numeric_limits<double>::infinity();
  o.average = RatioAverage::TrimmedLogMean;
  o.trim = 0.1;
  return o;
}

Result<double> exposureRatioError(const PairSet& set, const Response& response,
                                  const VignetteModel& vignette, const RatioOptions& options,
                                  std::vector<double>* workspace) {
  if (!set.hasRatio()) {
    return inputError("validation: the pair has no exposure ratio from metadata");
  }
  auto predicted = estimateExposureRatio(set.pairs, response, vignette, options, workspace);
  if (!predicted) {
    return tl::unexpected(predicted.error());
  }
  return std::abs(predicted->k / set.k - 1.0);
}

Validator::Validator(const ValidatorConfig& config)
    : config_(config),
      ring_(std::max({config.window, config.required_consecutive, std::size_t{1}})),
      scratch_(ring_.size()) {
  config_.window = ring_.size();
}

ValidationState Validator::push(double error) {
  const double e = std::isfinite(error) ? std::abs(error) : std::numeric_limits<double>::infinity();
  ring_[next_] = e;
  next_ = (next_ + 1) % ring_.size();
  count_ = std::min(count_ + 1, ring_.size());
  // The last min(count, required_consecutive) errors, newest first, are ring_[next_ - 1 - i].
  const std::size_t span = std::min(count_, config_.required_consecutive);
  std::size_t good = 0;
  for (std::size_t i = 0; i < span; ++i) {
    const std::size_t at = (next_ + ring_.size() - 1 - i) % ring_.size();
    good += ring_[at] < config_.threshold ? 1 : 0;
  }
  consecutive_good_ = e < config_.threshold ? consecutive_good_ + 1 : 0;
  if (state_ == ValidationState::Failed) {
    return state_;
  }
  if (count_ == ring_.size() && medianError() > config_.failure_median) {
    state_ = ValidationState::Failed;
  } else if (span == config_.required_consecutive &&
             good + config_.allowed_misses >= config_.required_consecutive) {
    state_ = ValidationState::Validated;
  }
  return state_;
}

void Validator::reset() {
  next_ = 0;
  count_ = 0;
  consecutive_good_ = 0;
  state_ = ValidationState::Collecting;
}

double Validator::medianError() const {
  if (count_ == 0) {
    return std::numeric_limits<double>::quiet_NaN();
  }
  std::copy_n(ring_.begin(), count_, scratch_.begin());
  return detail::medianInPlace(std::span<double>(scratch_.data(), count_));
}

}  // namespace lumaslam::photometric
