#pragma once
// One evaluation of an estimate against the ground truth: every metric of this module in one
// struct, and the short human table `lumaslam eval` prints. A metric that cannot be computed is
// an empty optional with the reason beside it, never a made-up number.
//
// Thread-safety: free functions, reentrant.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/error.h"
#include "eval/alignment.h"
#include "eval/association.h"
#include "eval/inputs.h"
#include "eval/photometric_metrics.h"
#include "eval/trajectory_metrics.h"

namespace lumaslam::eval {

struct EvalOptions {
  AlignMode align = AlignMode::Se3;
  double max_dt_s = 0.02;  // association tolerance (strict: |dt| < max_dt)
  // delta/unit of the RPE; its est_scale is set by evaluateTrajectories (1, or the Sim(3) scale).
  RpeOptions rpe;
  MonoVoOptions monovo;
};

// 1 ms for a TUM monoVO / sim folder (per-frame truth, same clock), 20 ms otherwise (TUM RGB-D
// tools' default; KITTI poses without times have t = index s, so they pair by index).
double defaultMaxDtSeconds(const LoadedTrajectory& gt);

struct PhotometricReport {
  std::optional<ResponseErrors> response;
  std::string response_unavailable;
  std::optional<double> vignette_rmse_pct;
  std::optional<double> vignette_rmse_observed_pct;  // within the estimate's observed radius
  double vignette_observed_radius = -1.0;
  std::string vignette_unavailable;
  std::optional<ExposureErrors> exposure;
  std::string exposure_unavailable;
};

struct EvalReport {
  EvalOptions options;
  std::size_t gt_poses = 0;
  std::size_t est_poses = 0;
  std::vector<IndexPair> pairs;
  TrackedFraction tracked;
  AteResult ate;
  std::optional<RpeResult> rpe;
  std::string rpe_unavailable;
  std::optional<MonoVoResult> monovo;
  std::string monovo_unavailable;
  std::optional<PhotometricReport> photometric;
};

// Input error when nothing associates or the ATE alignment is impossible; RPE and the monoVO
// drift are left empty (with the reason) when they alone cannot be computed.
// With AlignMode::Sim3 the RPE multiplies the estimate's relative translations by the fitted
// scale (a monocular estimate has none of its own); otherwise by 1.
Result<EvalReport> evaluateTrajectories(const io::Trajectory& gt, const io::Trajectory& est,
                                        const EvalOptions& options);

// Compares what both folders have; exposures are matched by timestamp within max_dt_ns.
// Input error when the vignettes differ in size.
Result<PhotometricReport> evaluatePhotometric(const PhotometricFolder& est,
                                              const PhotometricFolder& truth,
                                              std::int64_t max_dt_ns);

// A few aligned lines: inputs, association, alignment, then one metric per line.
std::string formatTable(const EvalReport& report, const LoadedTrajectory& gt,
                        const LoadedTrajectory& est);

}  // namespace lumaslam::eval
