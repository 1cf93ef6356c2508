#pragma once
// Camera response (inverse response g = f^-1) from frame pairs of different exposure
// (DESIGN.md §4, the paper's eq. 1): for pairs with k = e1/e2 <= 0.92 or >= 1.08 whose samples
// barely move radially (the vignette cancels), g(M1) = k g(M2).
//
// Two models, both monotone on [0, 1] by construction of the fit:
//   - Quadratic: the published one, g(m) = c1 m + c2 m^2 (m = M / 255, c0 = 0, c1 + c2 = 1),
//     closed-form least squares in the single unknown c2, clamped to |c2| < 1 (g' > 0).
//   - Emor: g = g0 + sum_{n<N} c_n hinv_n (invemor.txt, N configurable), a robust (Huber IRLS)
//     least-squares fit with g' >= eps enforced on all 1024 basis samples by a log-barrier QP,
//     plus a small ridge towards the mean curve g0 so that unobserved ranges stay plausible.
// Residual forms (weights from the current estimate, IRLS):
//   Absolute:      g(M1) - k g(M2), the paper's;
//   Relative:      the same divided by (g(M1) + k g(M2)) / 2, ~ the log-domain error;
//   NoiseWeighted: the same divided by its standard deviation under equal pixel noise,
//                  sqrt(g'(M1)^2 + k^2 g'(M2)^2) (maximum likelihood for Gaussian pixel noise;
//                  makes the residuals homoscedastic, which the Huber scale (MAD) needs).
//
// Default: Emor with N = 5 and Absolute residuals, chosen by measurement on simulated samples
// (tests/unit/photometric/response_estimation_test.cpp, ModelComparison: 8-bit quantisation,
// 0.7 grey-level noise, 40 pairs x 400 samples, vignette -0.3 R^2 with |dR| <= 0.01; 8 random
// EMoR truths + the 4 ShutTUM gamma.txt curves). RMSE of g over the 256 levels, % of range,
// mean (max):
//   Quadratic/Absolute 4.46 (11.9)   Quadratic/Relative 4.37 (11.9)
//   Emor-3/Absolute    1.76 (2.54)   Emor-4/Absolute    1.88 (4.52)   Emor-5/Absolute 1.40 (2.97)
//   Emor-5/Relative    8.98 (14.9)   Emor-5/NoiseWeighted 5.73 (11.9)
// DESIGN.md's 1 % bar is not met yet. Relative over-weights the noisy dark samples;
// NoiseWeighted (with its bias correction) helps on some curves and hurts on others.
//
// Thread-safety: pure functions.

#include <cstddef>
#include <span>
#include <vector>

#include "core/error.h"
#include "photometric/response.h"
#include "photometric/samples.h"
#include "photometric/vignette.h"

namespace lumaslam::photometric {

enum class ResponseModelKind { Quadratic, Emor };
enum class ResidualForm { Absolute, Relative, NoiseWeighted };

struct ResponseEstimationOptions {
  ResponseModelKind model = ResponseModelKind::Emor;
  ResidualForm residual = ResidualForm::Absolute;
  int emor_coefficients = 5;              // N, 1..hinv.size()
  double max_ratio_below_one = 0.92;      // pairs with k <= this ...
  double min_ratio_above_one = 1.08;      // ... or k >= this are used
  double max_radial_displacement = 0.02;  // |r1 - r2| of a usable sample
  float min_value = 3.0F;                 // samples with M1 or M2 outside [min, max] are dropped
  float max_value = 252.0F;               //   (black / saturated)
  float order_margin = 3.0F;  // drop samples with k > 1 but M1 < M2 - margin (and vice versa)
  // A whole pair is dropped when its samples do not say that the brighter-exposed frame is
  // the brighter one (orderAgreement below): metadata that does not match its picture (an
  // exposure applied a frame late, a camera at its shutter limit) is no pair at all, and its
  // samples would pull g towards g(M) = k g(M). Two frames of one exposure score 0 +- 1/sqrt(n);
  // a genuine pair with a small k on dark, noisy samples ~0.4 (0.5 dropped such pairs in
  // photometric_ospc_probe: autoexp seed 4 response 1.83 -> 2.61 %; 0.2 drops none there).
  // Negative: off.
  double min_order_agreement = 0.2;
  std::size_t min_decisive_samples = 20;  // fewer -> the pair is dropped too (mostly ties)
  double huber_k = 1.345;                 // Huber threshold in robust sigmas (MAD)
  int irls_iterations = 12;
  double ridge = 1e-6;            // EMoR: weight of |c|^2 relative to the mean data term
  double min_slope = 0.005;       // g' >= min_slope (g' of the identity is 1)
  std::size_t min_samples = 100;  // fewer usable samples -> error
  // The current vignette estimate: each sample's ratio becomes k V(R1) / V(R2), so that the
  // small radial motion a response pair has left does not bias the fit (identity: none).
  VignetteModel vignette;
  // Forward-EMoR fit (estimateForwardEmorResponse): samples used at most (an even subsample of
  // the rest), Levenberg-Marquardt iterations.
  std::size_t max_forward_samples = 40000;
  int forward_iterations = 30;
};

struct ResponseFit {
  Response response;
  ResponseModelKind model = ResponseModelKind::Emor;
  std::vector<double> coefficients;  // Quadratic: {c0, c1, c2}; Emor: c_0..c_{N-1}
  std::size_t samples_used = 0;
  double rms_residual = 0.0;  // final weighted residual (in the chosen form)
};

// The sign test behind min_order_agreement, response-free (g only has to be increasing): over
// the samples inside [min_value, max_value], `agree` counts those strictly ordered as k says
// (k > 1: M1 > M2), `contra` the opposite, `ties` the equal ones; score = (agree - contra) /
// (agree + contra), 1 for a consistent pair, ~0 for two frames of the same exposure, < 0 for
// swapped exposures.
struct OrderAgreement {
  std::size_t agree = 0;
  std::size_t contra = 0;
  std::size_t ties = 0;
  [[nodiscard]] double score() const {
    const std::size_t d = agree + contra;
    return d == 0 ? 0.0
                  : (static_cast<double>(agree) - static_cast<double>(contra)) /
                        static_cast<double>(d);
  }
};
OrderAgreement orderAgreement(const PairSet& set, const ResponseEstimationOptions& options = {});
// usable k and (min_order_agreement < 0, or at least min_decisive_samples decisive samples
// with score() >= min_order_agreement).
bool usableResponseSet(const PairSet& set, const ResponseEstimationOptions& options = {});
// Pairs with a usable k that the sign test drops.
std::size_t countOrderRejectedSets(std::span<const PairSet> sets,
                                   const ResponseEstimationOptions& options = {});

// Samples (from pairs with a usable k that pass the sign test) that qualify for the fit.
std::size_t countResponseSamples(std::span<const PairSet> sets,
                                 const ResponseEstimationOptions& options = {});

// The range of levels the response pairs observe: ratio pairs fix g only up to a common
// scale, and only where samples lie, so the curve outside [lo, hi] is the model's
// extrapolation (in `autoexp` nothing between M ~ 170-190 and the clip: g(255), which the
// g(255) = 1 normalisation and so the RMSE figure rest on, is extrapolated; docs/CALIBRATION.md).
// Over the samples countResponseSamples counts (both values of each), lo / hi are the levels
// below / above which at most tail_fraction of the values lie; {-1, -1, 0} without samples.
// No allocation (a 256-bin histogram on the stack).
struct ObservedLevels {
  int lo = -1;
  int hi = -1;
  std::size_t values = 0;  // sample values counted (2 per usable sample)
  [[nodiscard]] bool known() const { return lo >= 0 && hi >= lo; }
};
ObservedLevels observedResponseLevels(std::span<const PairSet> sets,
                                      const ResponseEstimationOptions& options = {},
                                      double tail_fraction = 0.001);

// Dispatches on options.model; `basis` is required for Emor (else a usage error).
Result<ResponseFit> estimateResponse(std::span<const PairSet> sets,
                                     const ResponseEstimationOptions& options = {},
                                     const InvEmorModel* basis = nullptr);
Result<ResponseFit> estimateQuadraticResponse(std::span<const PairSet> sets,
                                              const ResponseEstimationOptions& options = {});
Result<ResponseFit> estimateEmorResponse(std::span<const PairSet> sets, const InvEmorModel& basis,
                                         const ResponseEstimationOptions& options = {});

// The forward EMoR model (emor.txt): f = f0 + sum_{n<N} c_n h_n, N = options.emor_coefficients,
// fitted in the pixel domain with symmetric residuals, for a sample (M1, M2, k)
//   M1 - 255 f(k g(M2))   and   M2 - 255 f(g(M1) / k)   (g = f^-1, numerically),
// by Huber-IRLS Levenberg-Marquardt from the mean curve (c = 0). Unlike the inverse models, the
// scale is fixed by f(1) = 1 and the curve above the brightest observed value follows from the
// fitted coefficients (a scene without bright unsaturated surfaces leaves that range unobserved;
// the inverse fits then extrapolate it arbitrarily — see docs/CALIBRATION.md). Monotone: steps
// that make f non-increasing are rejected.
Result<ResponseFit> estimateForwardEmorResponse(std::span<const PairSet> sets,
                                                const EmorModel& model,
                                                const ResponseEstimationOptions& options = {});

// RMSE between two responses' g over the 256 levels (in units of the [0, 1] range).
double responseRmse(const Response& a, const Response& b);

}  // namespace lumaslam::photometric
