#pragma once
// Validation of the photometric estimate (DESIGN.md §4, the paper's eq. 3): with the current
// response g and vignette V, re-predict each frame pair's exposure ratio,
//   k^ = robust mean of g(M1) V(R2) / (g(M2) V(R1)),
// and compare it with the metadata ratio k: error = |k^ / k - 1|. The Validator turns the stream
// of per-pair errors into the decisions the calibrator acts on: freeze (validated) and re-open
// (failed persistently).
//
// Thread-safety: the free functions are pure; a Validator is thread-bound (the calibration
// thread owns it). It allocates only in its constructor.

#include <cstddef>
#include <vector>

#include "core/error.h"
#include "photometric/exposure_estimation.h"
#include "photometric/response.h"
#include "photometric/samples.h"
#include "photometric/vignette.h"

namespace lumaslam::photometric {

// Options for the re-prediction: all radii by default (the vignette is part of what is checked).
RatioOptions validationRatioOptions();

// |k^ / k - 1| for one PairSet; an input error when the set has no metadata ratio or too few
// usable samples.
Result<double> exposureRatioError(const PairSet& set, const Response& response,
                                  const VignetteModel& vignette,
                                  const RatioOptions& options = validationRatioOptions(),
                                  std::vector<double>* workspace = nullptr);

struct ValidatorConfig {
  double threshold = 0.01;                // per-pair error below this counts as good
  std::size_t required_consecutive = 30;  // pairs in a run that validates (good but for misses)
  // Of those, this many may be at or above the threshold: validated when the last
  // required_consecutive pairs hold at most allowed_misses bad ones (0: strictly in a row).
  // A right model's per-pair errors have a tail (noise, a pair with few samples), and one pair
  // of 30 over 1 % should not restart the count; a wrong model's are over it more often than not.
  std::size_t allowed_misses = 2;
  std::size_t window = 60;       // recent errors kept (>= required_consecutive)
  double failure_median = 0.03;  // median over a full window above this -> failed
};

enum class ValidationState {
  Collecting,  // not (yet) validated
  Validated,   // latched once the run of good pairs was long enough; the caller freezes
  Failed,      // latched: the window's median error exceeded failure_median; re-open
};

class Validator {
 public:
  explicit Validator(const ValidatorConfig& config = {});

  // Adds one pair's error (NaN or infinity, e.g. a failed prediction, counts as bad) and returns
  // the state after it. Failed takes precedence over Validated. No allocation.
  ValidationState push(double error);
  // Back to Collecting with an empty window (after re-opening the calibration).
  void reset();

  [[nodiscard]] ValidationState state() const { return state_; }
  [[nodiscard]] std::size_t consecutiveGood() const { return consecutive_good_; }
  [[nodiscard]] std::size_t size() const { return count_; }
  // Median of the errors in the window (NaN when empty). No allocation.
  [[nodiscard]] double medianError() const;
  [[nodiscard]] const ValidatorConfig& config() const { return config_; }

 private:
  ValidatorConfig config_;
  std::vector<double> ring_;             // capacity config_.window, allocated once
  mutable std::vector<double> scratch_;  // for the median, allocated once
  std::size_t next_ = 0;
  std::size_t count_ = 0;
  std::size_t consecutive_good_ = 0;
  ValidationState state_ = ValidationState::Collecting;
};

}  // namespace lumaslam::photometric
