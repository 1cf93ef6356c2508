#pragma once
// Vignette V(R) = 1 + v1 R^2 + v2 R^4 + v3 R^6 from frame pairs with large radial displacement
// (DESIGN.md §4, the paper's eq. 2): g(M1) / g(M2) = k V(R1) / V(R2) with g the current response
// estimate. Multiplied out, g1 V(R2) - k g2 V(R1) = 0 is linear in (v1, v2, v3); each residual is
// divided by its standard deviation for a grey level of noise in M1 and in M2 (weight_by_noise;
// otherwise by (g1 + k g2) / 2, a relative error), and the fit is L1 by IRLS (weights
// 1 / max(|r|, eps)), robust to the mismatches and specularities that survive filtering.
//
// The returned model is always physical (VignetteModel::physical(): positive, non-increasing on
// [0, 1]): every IRLS step is a QP with V'(R) <= 0 on a dense grid of R and V(1) >= min_corner as
// linear constraints (log barrier, strictly feasible iterates), and a final check pulls the
// result towards a strictly physical model should the grid miss a violation between its points.
//
// The R^6 term is fitted only when the samples reach the corners (observed_radius >= the
// option full_model_radius); otherwise v3 = 0 and the QP is over (v1, v2) alone. Where the samples
// stop short (tracked features rarely sit in the corners: 99 % of them within R = 0.70-0.84 on
// `autoexp`), the third term is decided by noise and extrapolates wildly beyond the samples; the
// two-term model gives up the exactness of a three-term truth for an extrapolation with one
// degree of freedom less (beyond the samples 0.3-4.7 % RMS off instead of 2.5-16.5 %, seeds
// 1-10). Measured in docs/CALIBRATION.md ("Vignette model order").
//
// Thread-safety: pure function.

#include <cstddef>
#include <span>

#include "core/error.h"
#include "photometric/response.h"
#include "photometric/samples.h"
#include "photometric/vignette.h"

namespace lumaslam::photometric {

struct VignetteEstimationOptions {
  double min_radial_displacement = 0.05;  // |r1 - r2| of a usable sample
  float min_value = 3.0F;                 // samples with M1 or M2 outside [min, max] dropped
  float max_value = 252.0F;
  int irls_iterations = 15;
  double l1_epsilon = 1e-4;  // IRLS weight floor: 1 / max(|r|, eps)
  double min_corner = 0.02;  // V(1) >= this
  int grid_points = 256;     // R^2 grid for the monotonicity constraints
  std::size_t min_samples = 100;
  // Fit v3 only when observed_radius >= this; 0 always fits all three terms, > 1 never does.
  double full_model_radius = 0.9;
  // Weigh each sample by its expected noise: a grey level of noise in M moves g(M) by g'(M),
  // which relative to g is largest in the dark (the residual is divided by its standard
  // deviation for one grey level of noise in each of M1 and M2 instead of by (g1 + k g2) / 2).
  // Off: every sample counts as a relative error. Measured in docs/CALIBRATION.md.
  bool weight_by_noise = true;
};

struct VignetteFit {
  VignetteModel model;
  std::size_t samples_used = 0;
  double mean_abs_residual = 0.0;  // relative units (|r| / ((g1 + k g2) / 2)), either weighting
  // The radius (R = 1 at the corners) that 99 % of the usable samples' larger radius stays
  // within (to 0.005): beyond it V is the polynomial's extrapolation. Features rarely sit in
  // the corners (on `autoexp` seeds 1-10: 0.70-0.84), where V falls most.
  double observed_radius = 0.0;
  int terms = 3;  // 3, or 2 when the samples did not reach full_model_radius (v3 = 0)
};

// Uses PairSets with a known ratio (hasRatio()); NaN-ratio sets are skipped.
Result<VignetteFit> estimateVignette(std::span<const PairSet> sets, const Response& response,
                                     const VignetteEstimationOptions& options = {});

// RMSE of V between two models over R in [0, max_radius] (uniform in R, 1001 points).
double vignetteRmse(const VignetteModel& a, const VignetteModel& b, double max_radius = 1.0);

}  // namespace lumaslam::photometric
