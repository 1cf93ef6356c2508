#pragma once
// Aligning an estimated trajectory to the ground truth before absolute errors are measured.
//
// Umeyama (1991), "Least-squares estimation of transformation parameters between two point
// patterns", through Eigen::umeyama: finds T_gt_est = (s, R, t) minimising
// sum_i ||p_gt_i - (s R p_est_i + t)||^2 over the associated positions. Se3 fixes s = 1 (Horn's
// closed form, what TUM's evaluate_ate.py and evo's default do); Sim3 also fits s (monocular
// estimates have an arbitrary scale); None is the identity.
//
// Thread-safety: free functions, reentrant.

#include <optional>
#include <span>
#include <string_view>

#include <Eigen/Core>

#include "core/error.h"
#include "core/sim3.h"

namespace lumaslam::eval {

enum class AlignMode { None, Se3, Sim3 };

// "none", "se3", "sim3".
std::optional<AlignMode> parseAlignMode(std::string_view s);
std::string_view toString(AlignMode mode);

// est[i] and gt[i] are associated positions. Se3/Sim3 need at least 3 pairs (Input error
// otherwise) and, for Sim3, estimate positions that are not all the same point.
Result<Sim3d> alignUmeyama(std::span<const Eigen::Vector3d> est,
                           std::span<const Eigen::Vector3d> gt, AlignMode mode);

}  // namespace lumaslam::eval
