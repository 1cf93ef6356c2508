#pragma once
// lumaslam's own exposure control, for cameras that take an exposure per frame (the V4L2
// request path, a GPIO pulse-width trigger, the closed-loop simulated camera): an auto-exposure
// that holds the mean grey level at a target and, while the photometric calibration is still
// estimating, a sweep on top of it, so that the response is observed over the whole range of
// grey levels and not only the band an auto-exposure holds (docs/CALIBRATION.md, "What an
// exposure sweep gives": within 1 % where the passive auto-exposure gave 0.8-6.9 %).
//
// Per delivered frame the source thread calls next() with that frame's exposure and mean grey
// level and whether the calibration wants the sweep; it returns the exposure to request for a
// later frame (`latency_frames` after this one).
//
// Auto-exposure. The exposure that would have put the observed frame n at the target mean T is
// e_n (T / mu_n)^(1 / gamma), with gamma = d ln mu / d ln e the camera's response slope at the
// mean. The base exposure b moves a fraction `smoothing` of the way there (in log). The slope
// is not known (the response is what is being calibrated): it is estimated from the frames,
// with the sweep as the instrument (an instrumental-variable regression of the frame-to-frame
// changes of ln mu on those of ln e, both against the changes of the sweep's ln s over the
// three frames around the one the request was for, which the scene's own brightness changes
// do not correlate with), shrunk toward `initial_slope` while the sweep has said little. Why it
// matters: with a wrong slope the auto-exposure reads part of the sweep as a scene change and
// partly undoes it (slope too high) or amplifies it (too low).
//
// Sweep. s = 2^(octaves/2 sin(phi)), phi advancing 2 pi / (period fps) per request and held in
// `sweep_steps` steps per period (a staircase; 0: smooth); the request is clamp(b s, min_us,
// max_us) (max_us 0: the frame period, the longest exposure the frame rate allows). When the
// calibration stops asking (validated), the sweep runs on to its next zero crossing, so that the
// exposure does not jump back by up to octaves/2; asked again (re-opened), it starts from zero
// phase.
//
// Frames without an exposure value or with a mean of 0 are skipped (the last request repeats).
//
// Thread-safety: thread-bound (the source thread). No allocation after construction.

#include <array>
#include <cstddef>
#include <cstdint>

#include "core/image.h"

namespace lumaslam::pipeline {

struct ExposureControlConfig {
  double target_mean = 105.0;  // grey level the auto-exposure holds
  double smoothing = 0.35;     // fraction of the way to the ideal exposure per frame (log)
  double min_us = 50.0;
  double max_us = 0.0;  // 0: the frame period, 1e6 / fps
  double fps = 30.0;
  int latency_frames = 1;       // a request applies to the frame this many frames later (1-12)
  double sweep_octaves = 3.0;   // the sweep's full span, log2(max/min); 0 = no sweep
  double sweep_period_s = 8.0;  // the sweep's period
  // 0: a smooth sine; N (>= 4): the sine sampled at N phases, each held period / N (a
  // staircase). Why steps: the vignette pairs (frames ~1 s apart) then mostly share their
  // exposure, and pairs of very different exposure made worse vignette samples (measured,
  // docs/CALIBRATION.md); the response pairs come from the steps.
  int sweep_steps = 8;
  double initial_slope = 0.45;  // d ln mu / d ln e before it is measured: a gamma-2.2 camera
  // The prior's weight, in the units of the sums (d ln e * d ln s; the default staircase adds
  // ~2.5 per period, so one step already outweighs it).
  double slope_prior_weight = 0.02;
};

struct ExposureControlStats {
  std::uint64_t frames = 0;        // observations used
  std::uint64_t skipped = 0;       // frames without exposure or with mean 0
  std::uint64_t sweep_frames = 0;  // requests with the sweep on (s != 1)
  std::uint64_t clamped = 0;       // requests clamped to [min_us, max_us]
  double min_requested_us = 0.0;
  double max_requested_us = 0.0;
};

class ExposureControl {
 public:
  // `initial_us`: the exposure the camera starts with (the first base).
  ExposureControl(const ExposureControlConfig& config, double initial_us);

  // The frame just delivered (its exposure in µs, its mean grey level) and whether the
  // calibration wants the sweep. Returns the exposure (µs) to request.
  double next(double exposure_us, double mean_grey, bool sweep);

  [[nodiscard]] double base() const { return base_us_; }
  [[nodiscard]] double slope() const;
  // Sweep factor s of the last request.
  [[nodiscard]] double sweepFactor() const;
  [[nodiscard]] bool sweeping() const { return phase_ != 0.0; }
  [[nodiscard]] double maxUs() const { return max_us_; }
  [[nodiscard]] const ExposureControlStats& stats() const { return stats_; }

 private:
  static constexpr std::size_t kLatencyRing = 16;

  ExposureControlConfig config_;
  double max_us_ = 0.0;
  double base_us_ = 0.0;
  double phase_ = 0.0;   // sweep phase of the last request, 0 = off
  double dphase_ = 0.0;  // per request
  // ln s of the last requests, so that an observation finds the s it was taken with.
  std::array<double, kLatencyRing> planned_log_s_{};
  std::uint64_t requests_ = 0;
  // Slope estimate: exponentially weighted sums of d ln mu * d ln s and d ln e * d ln s.
  double decay_ = 0.0;
  double s_mu_z_ = 0.0;
  double s_e_z_ = 0.0;
  bool have_prev_ = false;
  double prev_log_mu_ = 0.0;
  double prev_log_e_ = 0.0;
  ExposureControlStats stats_;
};

// Mean grey level of an 8-bit plane sampled every `step` pixels in x and y (the auto-exposure's
// measure; step 4 reads 1/16 of a frame). Allocation-free.
double sampledMean(ImageView<const std::uint8_t> image, int step);

}  // namespace lumaslam::pipeline
