#include "eval/trajectory_metrics.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include <Eigen/Eigenvalues>
#include <fmt/format.h>

#include "core/se3.h"

namespace lumaslam::eval {
namespace {

constexpr double kNsPerSecond = 1e9;
// Below this ratio of the second to the largest principal spread, a segment counts as collinear.
constexpr double kMinSpreadRatio = 1e-2;

double radToDeg(double rad) {
  return rad * 180.0 / std::numbers::pi;
}

// evaluate_rpe.py's compute_angle: arccos of the clamped (trace - 1)/2. Kept, although it loses
// digits below ~1e-7 rad, because reproducing the script is the point.
double traceAngle(const Eigen::Matrix3d& R) {
  return std::acos(std::clamp((R.trace() - 1.0) / 2.0, -1.0, 1.0));
}

SE3d se3Of(const io::StampedPose& p) {
  return {p.q, p.t};
}

// Splits the pairs into the associated positions (estimate, GT).
void pairedPositions(const io::Trajectory& gt, const io::Trajectory& est,
                     std::span<const IndexPair> pairs, std::vector<Eigen::Vector3d>& est_p,
                     std::vector<Eigen::Vector3d>& gt_p) {
  est_p.clear();
  gt_p.clear();
  est_p.reserve(pairs.size());
  gt_p.reserve(pairs.size());
  for (const IndexPair& pr : pairs) {
    est_p.push_back(est[pr.est].t);
    gt_p.push_back(gt[pr.gt].t);
  }
}

// sqrt(second / largest eigenvalue) of the scatter of `p`: 0 for collinear points.
double spreadRatio(std::span<const Eigen::Vector3d> p) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& x : p) {
    mean += x;
  }
  mean /= static_cast<double>(p.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const auto& x : p) {
    scatter += (x - mean) * (x - mean).transpose();
  }
  const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(scatter).eigenvalues();
  return ev[2] > 0.0 ? std::sqrt(std::max(ev[1], 0.0) / ev[2]) : 0.0;
}

double alignedRmse(const Sim3d& T, std::span<const Eigen::Vector3d> est_p,
                   std::span<const Eigen::Vector3d> gt_p) {
  double sq = 0.0;
  for (std::size_t i = 0; i < est_p.size(); ++i) {
    sq += (gt_p[i] - T * est_p[i]).squaredNorm();
  }
  return std::sqrt(sq / static_cast<double>(est_p.size()));
}

}  // namespace

ErrorStats errorStats(std::span<const double> values) {
  ErrorStats s;
  s.count = values.size();
  if (values.empty()) {
    return s;
  }
  const auto n = static_cast<double>(values.size());
  double sum = 0.0;
  double sq = 0.0;
  s.min = values[0];
  s.max = values[0];
  for (const double v : values) {
    sum += v;
    sq += v * v;
    s.min = std::min(s.min, v);
    s.max = std::max(s.max, v);
  }
  s.mean = sum / n;
  s.rmse = std::sqrt(sq / n);
  double var = 0.0;
  for (const double v : values) {
    var += (v - s.mean) * (v - s.mean);
  }
  s.std = std::sqrt(var / n);
  std::vector<double> sorted(values.begin(), values.end());
  std::sort(sorted.begin(), sorted.end());
  const std::size_t mid = sorted.size() / 2;
  s.median = sorted.size() % 2 == 1 ? sorted[mid] : 0.5 * (sorted[mid - 1] + sorted[mid]);
  return s;
}

double pathLength(std::span<const Eigen::Vector3d> positions) {
  double length = 0.0;
  for (std::size_t i = 1; i < positions.size(); ++i) {
    length += (positions[i] - positions[i - 1]).norm();
  }
  return length;
}

// ---- ATE ---------------------------------------------------------------------------------------

Result<AteResult> computeAte(const io::Trajectory& gt, const io::Trajectory& est,
                             std::span<const IndexPair> pairs, AlignMode align) {
  if (pairs.empty()) {
    return inputError("ATE: no associated poses");
  }
  std::vector<Eigen::Vector3d> est_p;
  std::vector<Eigen::Vector3d> gt_p;
  pairedPositions(gt, est, pairs, est_p, gt_p);
  auto T = alignUmeyama(est_p, gt_p, align);
  if (!T) {
    return tl::unexpected(T.error());
  }
  AteResult r;
  r.align = align;
  r.T_gt_est = *T;
  r.errors.reserve(pairs.size());
  for (std::size_t i = 0; i < est_p.size(); ++i) {
    r.errors.push_back((gt_p[i] - *T * est_p[i]).norm());
  }
  r.stats = errorStats(r.errors);
  r.gt_path_length = pathLength(gt_p);
  if (r.gt_path_length > 0.0) {
    r.rmse_rel_path_pct = 100.0 * r.stats.rmse / r.gt_path_length;
  }
  return r;
}

// ---- tracked fraction --------------------------------------------------------------------------

TrackedFraction trackedFraction(const io::Trajectory& gt, const io::Trajectory& est,
                                std::size_t associated_pairs) {
  TrackedFraction f;
  if (gt.empty()) {
    return f;
  }
  const std::int64_t t0 = gt.front().t_ns;
  const std::int64_t t1 = gt.back().t_ns;
  for (const auto& p : est) {
    if (p.t_ns >= t0 && p.t_ns <= t1) {
      ++f.est_in_gt_range;
    }
  }
  const auto n = static_cast<double>(gt.size());
  f.associated = static_cast<double>(associated_pairs) / n;
  f.in_gt_range = static_cast<double>(f.est_in_gt_range) / n;
  return f;
}

// ---- RPE ---------------------------------------------------------------------------------------

std::optional<RpeUnit> parseRpeUnit(std::string_view s) {
  if (s == "s") {
    return RpeUnit::Seconds;
  }
  if (s == "m") {
    return RpeUnit::Metres;
  }
  if (s == "frames") {
    return RpeUnit::Frames;
  }
  return std::nullopt;
}

std::string_view toString(RpeUnit unit) {
  switch (unit) {
    case RpeUnit::Seconds:
      return "s";
    case RpeUnit::Metres:
      return "m";
    case RpeUnit::Frames:
      return "frames";
  }
  return "s";
}

Result<RpeResult> computeRpe(const io::Trajectory& gt, const io::Trajectory& est,
                             const RpeOptions& options) {
  if (gt.size() < 2 || est.size() < 2) {
    return inputError(
        fmt::format("RPE needs at least 2 poses in each trajectory (GT {}, estimate {})", gt.size(),
                    est.size()));
  }
  if (!(options.delta > 0.0) || !std::isfinite(options.delta)) {
    return usageError(fmt::format("RPE delta must be a positive number, got {}", options.delta));
  }
  const std::vector<std::int64_t> gt_t = stampsOf(gt);
  const std::vector<std::int64_t> est_t = stampsOf(est);
  const std::size_t n = est.size();

  // Pose pairs (i, j): j is the estimate pose whose index value (time, distance travelled or
  // frame number) is closest to index_i + delta; a pair whose j is the last pose is dropped, as
  // the script does (it cannot tell "delta reached" from "ran out of trajectory" there).
  std::vector<IndexPair> ij;  // gt = i, est = j (both estimate indices here)
  if (options.unit == RpeUnit::Seconds) {
    const auto delta_ns = static_cast<std::int64_t>(std::llround(options.delta * kNsPerSecond));
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t j = closestIndex<std::int64_t>(est_t, est_t[i] + delta_ns);
      if (j != n - 1) {
        ij.push_back({i, j});
      }
    }
  } else {
    std::vector<double> index(n, 0.0);
    for (std::size_t i = 1; i < n; ++i) {
      index[i] = options.unit == RpeUnit::Frames ? static_cast<double>(i)
                                                 : index[i - 1] + (est[i].t - est[i - 1].t).norm();
    }
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t j = closestIndex<double>(index, index[i] + options.delta);
      if (j != n - 1) {
        ij.push_back({i, j});
      }
    }
  }

  // A GT pose farther than twice the median GT interval from the estimate stamp is a gap.
  std::vector<std::int64_t> intervals;
  intervals.reserve(gt_t.size() - 1);
  for (std::size_t k = 1; k < gt_t.size(); ++k) {
    intervals.push_back(gt_t[k] - gt_t[k - 1]);
  }
  std::sort(intervals.begin(), intervals.end());
  const std::size_t mid = intervals.size() / 2;
  const double median_ns = intervals.size() % 2 == 1
                               ? static_cast<double>(intervals[mid])
                               : 0.5 * static_cast<double>(intervals[mid - 1] + intervals[mid]);
  const double max_diff_ns = 2.0 * median_ns;

  std::vector<double> trans;
  std::vector<double> rot;
  for (const IndexPair& p : ij) {
    const std::size_t i = p.gt;
    const std::size_t j = p.est;
    const std::size_t gi = closestIndex<std::int64_t>(gt_t, est_t[i]);
    const std::size_t gj = closestIndex<std::int64_t>(gt_t, est_t[j]);
    if (std::abs(static_cast<double>(gt_t[gi] - est_t[i])) > max_diff_ns ||
        std::abs(static_cast<double>(gt_t[gj] - est_t[j])) > max_diff_ns) {
      continue;
    }
    SE3d rel_est = se3Of(est[j]).inverse() * se3Of(est[i]);
    rel_est.translation() *= options.est_scale;
    const SE3d rel_gt = se3Of(gt[gj]).inverse() * se3Of(gt[gi]);
    const SE3d error = rel_est.inverse() * rel_gt;
    trans.push_back(error.translation().norm());
    rot.push_back(radToDeg(traceAngle(error.rotationMatrix())));
  }
  if (trans.empty()) {
    return inputError(fmt::format(
        "RPE: none of the {} pose pairs {} {} apart has ground truth within {:.6g} s of both ends",
        ij.size(), options.delta, toString(options.unit), max_diff_ns / kNsPerSecond));
  }
  RpeResult r;
  r.options = options;
  r.candidate_pairs = ij.size();
  r.gt_max_time_difference_s = max_diff_ns / kNsPerSecond;
  r.trans = errorStats(trans);
  r.rot_deg = errorStats(rot);
  return r;
}

// ---- TUM monoVO drift --------------------------------------------------------------------------

Result<MonoVoResult> computeMonoVoDrift(const io::Trajectory& gt, const io::Trajectory& est,
                                        std::span<const IndexPair> pairs,
                                        const MonoVoOptions& options) {
  if (!(options.segment_s > 0.0) || !std::isfinite(options.segment_s)) {
    return usageError(
        fmt::format("monoVO segment length must be a positive number, got {}", options.segment_s));
  }
  if (gt.size() < 2 || pairs.empty()) {
    return inputError(
        "monoVO drift: needs a ground truth of at least 2 poses and associated poses");
  }
  const std::int64_t t0 = gt.front().t_ns;
  const std::int64_t t1 = gt.back().t_ns;
  const double span_s = static_cast<double>(t1 - t0) / kNsPerSecond;
  MonoVoResult r;
  r.segment_s = std::min(options.segment_s, span_s / 4.0);
  const auto seg_ns = static_cast<std::int64_t>(std::llround(r.segment_s * kNsPerSecond));

  // Segments by the estimate's stamps, as the benchmark's efficientEvalDrift.m selects them.
  std::vector<Eigen::Vector3d> est_s;
  std::vector<Eigen::Vector3d> gt_s;
  std::vector<Eigen::Vector3d> est_e;
  std::vector<Eigen::Vector3d> gt_e;
  for (const IndexPair& p : pairs) {
    const std::int64_t t = est[p.est].t_ns;
    if (t >= t0 && t <= t0 + seg_ns) {
      est_s.push_back(est[p.est].t);
      gt_s.push_back(gt[p.gt].t);
    }
    if (t >= t1 - seg_ns && t <= t1) {
      est_e.push_back(est[p.est].t);
      gt_e.push_back(gt[p.gt].t);
    }
  }
  r.start_pairs = est_s.size();
  r.end_pairs = est_e.size();
  if (est_s.size() < 3 || est_e.size() < 3) {
    return inputError(fmt::format(
        "monoVO drift: {} associated poses in the first {:.3g} s and {} in the last {:.3g} s of "
        "the ground truth; each segment needs at least 3",
        est_s.size(), r.segment_s, est_e.size(), r.segment_s));
  }
  // On (nearly) collinear positions the rotation about their line is undetermined and the
  // Sim(3) fit returns an arbitrary one (e.g. a car on a straight road sampled at 1 Hz): the
  // drift would be a made-up number. The benchmark's hand-held segments never are.
  for (const auto& [segment, name] : {std::pair{&gt_s, "start"}, std::pair{&gt_e, "end"}}) {
    const double ratio = spreadRatio(*segment);
    if (ratio < kMinSpreadRatio) {
      return inputError(fmt::format(
          "monoVO drift: the ground truth of the {} segment is nearly a straight line (spread "
          "across it {:.2g} of the spread along it, below {}), so its rotation is undetermined",
          name, ratio, kMinSpreadRatio));
    }
  }
  auto T_s = alignUmeyama(est_s, gt_s, AlignMode::Sim3);
  if (!T_s) {
    return inputError("monoVO drift, start segment: " + T_s.error().message);
  }
  auto T_e = alignUmeyama(est_e, gt_e, AlignMode::Sim3);
  if (!T_e) {
    return inputError("monoVO drift, end segment: " + T_e.error().message);
  }
  r.T_start = *T_s;
  r.T_end = *T_e;
  r.T_drift = r.T_end * r.T_start.inverse();
  r.e_t = r.T_drift.translation().norm();
  r.e_r_deg = radToDeg(r.T_drift.so3().log().norm());
  const double s = r.T_drift.scale();
  r.e_s = std::max(s, 1.0 / s);
  double sq = 0.0;
  for (const auto& p : est) {
    sq += (r.T_start * p.t - r.T_end * p.t).squaredNorm();
  }
  r.positions = est.size();
  r.e_align = std::sqrt(sq / static_cast<double>(est.size()));
  r.rmse_start = alignedRmse(r.T_start, est_s, gt_s);
  r.rmse_end = alignedRmse(r.T_end, est_e, gt_e);
  return r;
}

}  // namespace lumaslam::eval
