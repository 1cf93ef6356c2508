#include "sim/sensor.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "sim/rng.h"

namespace lumaslam::sim {
namespace {

// Standard normal quantile (Acklam's rational approximation, |error| < 1.2e-9).
double normalQuantile(double p) {
  static constexpr double kA[] = {-3.969683028665376e+01, 2.209460984245205e+02,
                                  -2.759285104469687e+02, 1.383577518672690e+02,
                                  -3.066479806614716e+01, 2.506628277459239e+00};
  static constexpr double kB[] = {-5.447609879822406e+01, 1.615858368580409e+02,
                                  -1.556989798598866e+02, 6.680131188771972e+01,
                                  -1.328068155288572e+01};
  static constexpr double kC[] = {-7.784894002430293e-03, -3.223964580411365e-01,
                                  -2.400758277161838e+00, -2.549732539343734e+00,
                                  4.374664141464968e+00,  2.938163982698783e+00};
  static constexpr double kD[] = {7.784695709041462e-03, 3.224671290700398e-01,
                                  2.445134137142996e+00, 3.754408661907416e+00};
  constexpr double kLow = 0.02425;
  if (p < kLow) {
    const double q = std::sqrt(-2 * std::log(p));
    return (((((kC[0] * q + kC[1]) * q + kC[2]) * q + kC[3]) * q + kC[4]) * q + kC[5]) /
           ((((kD[0] * q + kD[1]) * q + kD[2]) * q + kD[3]) * q + 1);
  }
  if (p > 1 - kLow) {
    return -normalQuantile(1 - p);
  }
  const double q = p - 0.5;
  const double r = q * q;
  return (((((kA[0] * r + kA[1]) * r + kA[2]) * r + kA[3]) * r + kA[4]) * r + kA[5]) * q /
         (((((kB[0] * r + kB[1]) * r + kB[2]) * r + kB[3]) * r + kB[4]) * r + 1);
}

}  // namespace

const char* exposureModeName(ExposureConfig::Mode mode) {
  switch (mode) {
    case ExposureConfig::Mode::Fixed:
      return "fixed";
    case ExposureConfig::Mode::Schedule:
      return "schedule";
    case ExposureConfig::Mode::Auto:
      return "auto";
    case ExposureConfig::Mode::External:
      return "external";
  }
  return "?";
}

ExposureController::ExposureController(const ExposureConfig& config, double fps, double initial_ms,
                                       const photometric::Response& response)
    : config_(config), fps_(fps), initial_ms_(initial_ms), response_(response) {}

double ExposureController::exposureFor(int n) {
  double e = 0.0;
  switch (config_.mode) {
    case ExposureConfig::Mode::Fixed:
      e = config_.fixed_ms > 0.0 ? config_.fixed_ms : initial_ms_;
      break;
    case ExposureConfig::Mode::Schedule: {
      const double phase = 2.0 * std::numbers::pi * n / (fps_ * config_.schedule_period_s);
      e = initial_ms_ * std::exp2(0.5 * config_.schedule_octaves * std::sin(phase));
      break;
    }
    case ExposureConfig::Mode::External:
      e = std::clamp(external_ms_ > 0.0 ? external_ms_ : initial_ms_, config_.min_ms,
                     1000.0 / fps_);
      exposures_.push_back(e);
      return e;
    case ExposureConfig::Mode::Auto: {
      if (n == 0) {
        e = initial_ms_;
        break;
      }
      const double prev = exposures_[static_cast<std::size_t>(n - 1)];
      const int m = n - std::max(config_.lag_frames, 1);
      if (m < 0) {
        e = prev;
        break;
      }
      // Linearise the measured mean with the response: the exposure that would have put
      // frame m at the target.
      const double measured =
          std::max(static_cast<double>(
                       response_.inverse(static_cast<float>(means_[static_cast<std::size_t>(m)]))),
                   1e-4);
      const double target = response_.inverse(static_cast<float>(config_.target_mean));
      const double ideal = exposures_[static_cast<std::size_t>(m)] * target / measured;
      e = prev * std::pow(ideal / prev, config_.smoothing);
      break;
    }
  }
  e = std::clamp(e, config_.min_ms, config_.max_ms);
  exposures_.push_back(e);
  return e;
}

void ExposureController::observe(int n, double mean_grey) {
  if (static_cast<int>(means_.size()) <= n) {
    means_.resize(static_cast<std::size_t>(n) + 1, config_.target_mean);
  }
  means_[static_cast<std::size_t>(n)] = mean_grey;
}

Sensor::Sensor(const SensorConfig& config, const photometric::Response& response, ImageF32 vignette)
    : config_(config), response_(response), vignette_(std::move(vignette)), normal_table_(65536) {
  for (std::size_t i = 0; i < normal_table_.size(); ++i) {
    normal_table_[i] = static_cast<float>(normalQuantile((static_cast<double>(i) + 0.5) / 65536.0));
  }
}

double Sensor::irradiance(double radiance, int x, int y, double exposure_ms) const {
  return radiance * static_cast<double>(vignette_.view()(x, y)) * exposure_ms *
         config_.sensitivity * config_.gain;
}

double Sensor::expose(const ImageF32& radiance, double exposure_ms, std::uint64_t noise_seed,
                      ImageU8& out) const {
  const int w = radiance.width();
  const int h = radiance.height();
  out.resize(w, h);
  Rng rng(noise_seed, 0x5E45);
  const auto scale = static_cast<float>(exposure_ms * config_.sensitivity);
  const auto full_well = static_cast<float>(config_.full_well_e);
  const auto to_e = static_cast<float>(config_.gain / config_.full_well_e);
  const auto read2 = static_cast<float>(config_.read_noise_e * config_.read_noise_e);
  const ImageView<const float> L = radiance.view();
  const ImageView<const float> V = vignette_.view();
  const ImageView<std::uint8_t> M = out.view();
  std::uint64_t sum = 0;
  std::uint64_t bits = 0;
  int avail = 0;
  for (int y = 0; y < h; ++y) {
    const float* lr = L.row(y);
    const float* vr = V.row(y);
    std::uint8_t* mr = M.row(y);
    for (int x = 0; x < w; ++x) {
      float electrons = lr[x] * vr[x] * scale * full_well;
      if (config_.noise) {
        if (avail == 0) {
          bits = rng.next();
          avail = 4;
        }
        const float z = normal_table_[bits & 0xFFFFU];
        bits >>= 16U;
        --avail;
        electrons += z * std::sqrt(std::max(electrons, 0.0F) + read2);
        electrons = std::max(electrons, 0.0F);
      }
      const float m = response_.forward(electrons * to_e);
      const auto q = static_cast<std::uint8_t>(std::min(255.0F, m + 0.5F));
      mr[x] = q;
      sum += q;
    }
  }
  return static_cast<double>(sum) / (static_cast<double>(w) * h);
}

}  // namespace lumaslam::sim
