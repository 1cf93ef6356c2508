#pragma once
// Trajectory error metrics (definitions with equations in docs/EVAL.md).
//
//   ATE    absolute trajectory error: ||p_gt_i - T_gt_est p_est_i|| over the associated pairs,
//          after the chosen alignment (alignment.h); TUM's evaluate_ate.py and evo's APE
//          (translation part) compute the same.
//   RPE    relative pose error over a fixed delta, exactly as TUM's evaluate_rpe.py with
//          --fixed_delta: pairs (i, j) of estimate poses, j the pose closest to index_i + delta,
//          GT poses looked up by closest stamp, error = (E_j^-1 E_i)^-1 (G_j^-1 G_i). On the
//          unaligned trajectories (relative motion needs no alignment); the estimate's relative
//          translations can be multiplied by a scale (evaluate_rpe.py's --scale).
//   monoVO the drift metrics of Engel, Usenko, Cremers 2016 (TUM monoVO benchmark): Sim(3)
//          alignments T_s, T_e of the estimate to the GT start and end segments, drift
//          T_e T_s^-1 -> e_t, e_r, e_s, and the alignment error e_align.
//
// Thread-safety: free functions, reentrant.

#include <cstddef>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include "core/error.h"
#include "core/sim3.h"
#include "eval/alignment.h"
#include "eval/association.h"
#include "io/trajectory.h"

namespace lumaslam::eval {

struct ErrorStats {
  std::size_t count = 0;
  double rmse = 0.0;
  double mean = 0.0;
  double median = 0.0;  // mean of the two middle values for an even count (numpy.median)
  double min = 0.0;
  double max = 0.0;
  double std = 0.0;  // population standard deviation (numpy.std, ddof = 0)
};

// Empty input gives count 0 and zeros; callers report count 0 as "not computed", never the zeros.
ErrorStats errorStats(std::span<const double> values);

// Sum of the distances between consecutive positions.
double pathLength(std::span<const Eigen::Vector3d> positions);

// ---- ATE ---------------------------------------------------------------------------------------

struct AteResult {
  AlignMode align = AlignMode::Se3;
  Sim3d T_gt_est;               // the alignment applied to the estimate
  ErrorStats stats;             // metres (GT units)
  std::vector<double> errors;   // one per pair, in pair order
  double gt_path_length = 0.0;  // along the associated GT positions
  // 100 * rmse / gt_path_length; empty when the GT does not move.
  std::optional<double> rmse_rel_path_pct;
};

// pairs from associate(); at least 1 (3 for se3/sim3), else an Input error.
Result<AteResult> computeAte(const io::Trajectory& gt, const io::Trajectory& est,
                             std::span<const IndexPair> pairs, AlignMode align);

// ---- tracked fraction --------------------------------------------------------------------------

struct TrackedFraction {
  // associated estimate poses / GT poses
  double associated = 0.0;
  // estimate poses with a stamp inside [first GT stamp, last GT stamp] / GT poses (can exceed 1
  // when the estimate is sampled faster than the GT)
  double in_gt_range = 0.0;
  std::size_t est_in_gt_range = 0;
};

// gt must not be empty.
TrackedFraction trackedFraction(const io::Trajectory& gt, const io::Trajectory& est,
                                std::size_t associated_pairs);

// ---- RPE ---------------------------------------------------------------------------------------

enum class RpeUnit { Seconds, Metres, Frames };

// "s", "m", "frames".
std::optional<RpeUnit> parseRpeUnit(std::string_view s);
std::string_view toString(RpeUnit unit);

struct RpeOptions {
  double delta = 1.0;  // > 0, in `unit`
  RpeUnit unit = RpeUnit::Seconds;
  // Multiplies the translation of every relative estimate motion (1: metric estimate).
  double est_scale = 1.0;
};

struct RpeResult {
  RpeOptions options;
  std::size_t candidate_pairs = 0;        // (i, j) pairs before the GT-gap check
  double gt_max_time_difference_s = 0.0;  // 2 x median GT interval
  ErrorStats trans;                       // metres
  ErrorStats rot_deg;                     // degrees
};

// Input error when either trajectory has fewer than 2 poses or no pair survives.
Result<RpeResult> computeRpe(const io::Trajectory& gt, const io::Trajectory& est,
                             const RpeOptions& options);

// ---- TUM monoVO drift --------------------------------------------------------------------------

struct MonoVoOptions {
  double segment_s = 10.0;  // > 0; capped to a quarter of the GT time span
};

struct MonoVoResult {
  double segment_s = 0.0;  // the length used (after the cap)
  std::size_t start_pairs = 0;
  std::size_t end_pairs = 0;
  std::size_t positions = 0;  // n in e_align: every estimate pose
  Sim3d T_start;              // T_gt_est fitted on the start segment (T_s)
  Sim3d T_end;                // ... on the end segment (T_e)
  Sim3d T_drift;              // T_e T_s^-1
  double e_t = 0.0;           // |translation of T_drift|, GT units
  double e_r_deg = 0.0;       // rotation angle of T_drift
  double e_s = 1.0;           // max(s, 1/s), s the scale of T_drift
  double e_align = 0.0;       // sqrt(1/n sum ||T_s p_i - T_e p_i||^2)
  double rmse_start = 0.0;    // Sim(3) alignment RMSE on the start segment alone
  double rmse_end = 0.0;      // ... on the end segment alone
};

// Input error when a segment holds fewer than 3 associated poses or cannot be aligned.
Result<MonoVoResult> computeMonoVoDrift(const io::Trajectory& gt, const io::Trajectory& est,
                                        std::span<const IndexPair> pairs,
                                        const MonoVoOptions& options);

}  // namespace lumaslam::eval
