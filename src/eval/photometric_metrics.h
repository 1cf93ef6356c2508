#pragma once
// Photometric calibration errors: an estimated inverse response, vignette and exposure times
// against the truth (definitions with equations in docs/EVAL.md).
//
// The photometric model I = g(M) / (e V(x)) fixes g, e and V only up to one common scale each
// (g·k with e·k, V·k with g·k), so each comparison first removes what cannot be observed:
//   response  both curves scaled so that g(255) = 1; RMSE over the 256 values in % of the true
//             curve's range. Also after an affine normalisation (g - g(0)) / (g(255) - g(0)),
//             which also forgives an offset (a black level). And, when the estimate says
//             which levels its fit observed ([lo, hi], calibration.json), over those levels
//             alone after the best least-squares scale, in % of what the true curve spans
//             there: what the data determined. Ratio pairs fix g only up to a scale, and the
//             g(255) = 1 normalisation rests on the extrapolated top when nothing bright but
//             the clip was seen.
//   vignette  both scaled to a maximum of 1 (io::readVignette does that); RMSE over all pixels
//             in % (of the maximum, 1); and over the pixels within the radius the estimate's
//             samples reached, when it says (features seldom sit in the corners).
//   exposure  the best global scale k, fitted in the log domain (mean of log(e_true / e_est)),
//             then the RMSE of the ratio k e_est / e_true - 1 in %.
//
// Thread-safety: free functions, reentrant.

#include <cstddef>
#include <limits>
#include <span>

#include "core/error.h"
#include "core/image.h"
#include "io/photometric_files.h"

namespace lumaslam::eval {

struct ResponseErrors {
  double rmse_pct = 0.0;         // after g/g(255), in % of the true normalised range
  double rmse_affine_pct = 0.0;  // after (g - g(0))/(g(255) - g(0)), in %
  // Over the observed levels [lo, hi] only, after g/g(255) and the best scale, in % of what
  // the true normalised curve spans over [lo, hi]; NaN when no range was given.
  double rmse_observed_pct = std::numeric_limits<double>::quiet_NaN();
  int observed_lo = -1;
  int observed_hi = -1;
};

// Input error when a curve has g(255) <= 0 or g(255) == g(0), or a given range is not within
// 0..255 with lo < hi. observed_lo < 0: no range, rmse_observed_pct stays NaN.
Result<ResponseErrors> responseErrors(const io::InverseResponse& est,
                                      const io::InverseResponse& truth, int observed_lo = -1,
                                      int observed_hi = -1);

// RMSE in %. Input error when the sizes differ or an image is empty.
Result<double> vignetteRmsePct(ImageView<const float> est, ImageView<const float> truth);
// The same over the pixels within max_radius of the centre (R = 1 at the corner pixels'
// centres, photometric/vignette.h): the radius an estimate's samples reached (calibration.json
// vignette.observed_radius). Input error as above, or when max_radius is not in (0, 1].
Result<double> vignetteRmseWithinPct(ImageView<const float> est, ImageView<const float> truth,
                                     double max_radius);

struct ExposureErrors {
  std::size_t count = 0;
  double scale = 1.0;     // k: e_true ~ k e_est
  double rmse_pct = 0.0;  // RMSE of k e_est / e_true - 1, in %
  double max_pct = 0.0;   // largest |k e_est / e_true - 1|, in %
};

// est_ms[i] and truth_ms[i] belong to the same frame. Input error when empty, of different
// lengths, or an exposure is not a positive finite number.
Result<ExposureErrors> exposureErrors(std::span<const double> est_ms,
                                      std::span<const double> truth_ms);

}  // namespace lumaslam::eval
