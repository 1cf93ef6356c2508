#pragma once
// The simulated camera's photometric chain (DESIGN.md §4, the paper's eq. 1), per pixel:
//   electrons  n = Poisson(L(x) * V(x) * e * k * full_well) + N(0, read_noise^2)
//   irradiance E = n * gain / full_well                    (saturates at 1)
//   pixel      M = round(f(E)) in 0..255
// with L the linear scene radiance, V the vignette, e the exposure time [ms], k the sensor's
// sensitivity [1/(radiance ms)], f the response. The noise is the usual heteroscedastic
// Gaussian approximation of Poisson-Gaussian noise (variance a E + b), clipped at zero, drawn
// from a 64k-entry inverse-CDF table (tails truncated at ~4.3 sigma) for speed.
// Without noise, inverting M with the written pcalib/vignette/exposure recovers
// L * e * k * gain to within half a step of the inverse response.
//
// Exposure: fixed, scheduled (a smooth sweep over a range, for calibration), an auto-exposure
// controller: the exposure of frame n aims at a target mean grey level using the mean measured
// `lag` frames earlier, moving a fraction `smoothing` of the way (in log), clamped to
// [min_ms, max_ms]; or external: whatever setExternal() last asked (a camera under lumaslam's
// exposure control, pipeline/exposure_control.h), clamped to [min_ms, the frame period], the
// longest exposure the frame rate allows (max_ms is the camera's own auto-exposure's limit).
//
// Thread-safety: thread-bound (the controller has state; the noise table is immutable).

#include <cstdint>
#include <nlohmann/json_fwd.hpp>
#include <vector>

#include "core/image.h"
#include "photometric/response.h"

namespace lumaslam::sim {

struct SensorConfig {
  double full_well_e = 6000.0;  // electrons at E = 1 with gain 1
  double read_noise_e = 3.0;
  double gain = 1.0;                // analogue gain (constant per sequence)
  double sensitivity = 1.0 / 20.0;  // k
  bool noise = true;
};

struct ExposureConfig {
  enum class Mode { Fixed, Schedule, Auto, External };
  Mode mode = Mode::Auto;
  double fixed_ms = 0.0;       // Fixed: 0 = whatever brings frame 0 to the target mean
  double target_mean = 105.0;  // grey level the auto-exposure aims at
  int lag_frames = 2;
  double smoothing = 0.35;
  double min_ms = 0.05;
  double max_ms = 30.0;
  double schedule_octaves = 3.0;   // Schedule: sweep range (log2 of max/min around the start)
  double schedule_period_s = 4.0;  // Schedule: sweep period
};

const char* exposureModeName(ExposureConfig::Mode mode);

class ExposureController {
 public:
  ExposureController(const ExposureConfig& config, double fps, double initial_ms,
                     const photometric::Response& response);
  // Exposure for frame n (frames must be requested in order, with observe() after each).
  double exposureFor(int n);
  // The mean grey level of frame n as rendered.
  void observe(int n, double mean_grey);
  // External mode: the exposure of the frames from the next one on (<= 0: the initial one).
  void setExternal(double ms) { external_ms_ = ms; }

 private:
  ExposureConfig config_;
  double fps_;
  double initial_ms_;
  const photometric::Response& response_;
  double external_ms_ = 0.0;
  std::vector<double> exposures_;
  std::vector<double> means_;
};

class Sensor {
 public:
  Sensor(const SensorConfig& config, const photometric::Response& response, ImageF32 vignette);

  // radiance -> 8-bit image; returns the mean grey level. `noise_seed` makes the noise of each
  // frame reproducible independently of the others.
  double expose(const ImageF32& radiance, double exposure_ms, std::uint64_t noise_seed,
                ImageU8& out) const;
  // Normalised irradiance E for radiance L at pixel (x, y) without noise.
  [[nodiscard]] double irradiance(double radiance, int x, int y, double exposure_ms) const;
  [[nodiscard]] const ImageF32& vignette() const { return vignette_; }
  [[nodiscard]] const SensorConfig& config() const { return config_; }

 private:
  SensorConfig config_;
  const photometric::Response& response_;
  ImageF32 vignette_;
  std::vector<float> normal_table_;  // 65536 standard normal quantiles
};

}  // namespace lumaslam::sim
