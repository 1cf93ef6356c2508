#include "pipeline/exposure_control.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace lumaslam::pipeline {
namespace {

constexpr double kMinSlope = 0.15;
constexpr double kMaxSlope = 1.5;
constexpr double kMinMean = 0.5;

}  // namespace

ExposureControl::ExposureControl(const ExposureControlConfig& config, double initial_us)
    : config_(config) {
  config_.fps = config_.fps > 0.0 ? config_.fps : 30.0;
  config_.latency_frames =
      std::clamp(config_.latency_frames, 1, static_cast<int>(kLatencyRing) - 4);
  max_us_ = config_.max_us > 0.0 ? config_.max_us : 1e6 / config_.fps;
  config_.min_us = std::clamp(config_.min_us, 1.0, max_us_);
  base_us_ = std::clamp(initial_us > 0.0 ? initial_us : max_us_ / 4.0, config_.min_us, max_us_);
  const double period_frames = std::max(config_.sweep_period_s * config_.fps, 4.0);
  dphase_ = 2.0 * std::numbers::pi / period_frames;
  decay_ = 1.0 - 1.0 / period_frames;
  stats_.min_requested_us = base_us_;
  stats_.max_requested_us = base_us_;
}

double ExposureControl::slope() const {
  const double w = std::max(config_.slope_prior_weight, 1e-9);
  const double g = (s_mu_z_ + config_.initial_slope * w) / (s_e_z_ + w);
  return std::clamp(g, kMinSlope, kMaxSlope);
}

double ExposureControl::sweepFactor() const {
  return requests_ == 0 ? 1.0 : std::exp(planned_log_s_[(requests_ - 1) % kLatencyRing]);
}

double ExposureControl::next(double exposure_us, double mean_grey, bool sweep) {
  // Observe: the frame was taken with the sweep factor requested latency_frames requests ago.
  // The instrument is the sweep's change over the three requests around that one, so that a
  // latency off by one frame (a driver's queue is not always what it says) still lines up with
  // the change the frame shows.
  const auto planned = [&](std::int64_t r) {
    if (r < 0 || requests_ == 0) {
      return 0.0;
    }
    r = std::min(r, static_cast<std::int64_t>(requests_) - 1);
    return planned_log_s_[static_cast<std::size_t>(r) % kLatencyRing];
  };
  const std::int64_t at = static_cast<std::int64_t>(requests_) - config_.latency_frames;
  const double dz = planned(at + 1) - planned(at - 2);  // the instrument
  if (exposure_us <= 0.0 || !(mean_grey > 0.0)) {
    ++stats_.skipped;
    have_prev_ = false;
  } else {
    ++stats_.frames;
    const double log_mu = std::log(std::max(mean_grey, kMinMean));
    const double log_e = std::log(exposure_us);
    if (have_prev_) {
      s_mu_z_ = decay_ * s_mu_z_ + (log_mu - prev_log_mu_) * dz;
      s_e_z_ = decay_ * s_e_z_ + (log_e - prev_log_e_) * dz;
    }
    have_prev_ = true;
    prev_log_mu_ = log_mu;
    prev_log_e_ = log_e;
    const double ideal = log_e + (std::log(config_.target_mean) - log_mu) / slope();
    double log_b = std::log(base_us_);
    log_b += config_.smoothing * (ideal - log_b);
    base_us_ = std::clamp(std::exp(log_b), config_.min_us, max_us_);
  }

  // Plan: the sweep runs while asked, then on to its next zero crossing.
  if (config_.sweep_octaves > 0.0 && (sweep || phase_ != 0.0)) {
    const double next_phase = phase_ + dphase_;
    if (!sweep &&
        std::floor(next_phase / std::numbers::pi) != std::floor(phase_ / std::numbers::pi)) {
      phase_ = 0.0;
    } else {
      phase_ = std::fmod(next_phase, 2.0 * std::numbers::pi);
      if (phase_ == 0.0) {
        phase_ = dphase_ * 1e-6;  // still sweeping at an exact multiple of the period
      }
    }
  } else {
    phase_ = 0.0;
  }
  double shown = phase_;
  if (config_.sweep_steps >= 4) {
    const double step = 2.0 * std::numbers::pi / config_.sweep_steps;
    shown = std::floor(phase_ / step) * step;
  }
  const double log_s =
      phase_ == 0.0 ? 0.0 : 0.5 * config_.sweep_octaves * std::numbers::ln2 * std::sin(shown);
  planned_log_s_[requests_ % kLatencyRing] = log_s;
  ++requests_;
  const double wanted = base_us_ * std::exp(log_s);
  const double request = std::clamp(wanted, config_.min_us, max_us_);
  if (phase_ != 0.0) {
    ++stats_.sweep_frames;
  }
  if (request != wanted) {
    ++stats_.clamped;
  }
  stats_.min_requested_us = std::min(stats_.min_requested_us, request);
  stats_.max_requested_us = std::max(stats_.max_requested_us, request);
  return request;
}

double sampledMean(ImageView<const std::uint8_t> image, int step) {
  step = std::max(step, 1);
  std::uint64_t sum = 0;
  std::uint64_t n = 0;
  for (int y = step / 2; y < image.height(); y += step) {
    const std::uint8_t* row = image.row(y);
    for (int x = step / 2; x < image.width(); x += step) {
      sum += row[x];
      ++n;
    }
  }
  return n == 0 ? 0.0 : static_cast<double>(sum) / static_cast<double>(n);
}

}  // namespace lumaslam::pipeline
