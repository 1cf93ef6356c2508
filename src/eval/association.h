#pragma once
// Pairing two trajectories (or any two lists of stamps) by timestamp.
//
// associateStamps() has the semantics of TUM RGB-D's associate.py: every pair (i, j) with
// |t_gt[i] - t_est[j]| < max_dt is a candidate; candidates are accepted in order of increasing
// difference (ties: earlier GT stamp, then earlier estimate stamp, as Python's tuple sort does),
// each stamp at most once; the result is sorted by time. Stamps are integer nanoseconds, so the
// differences are exact; associate.py subtracts doubles, which carry ~0.2 us at 1.3e9 s, so only
// ties decided by that rounding can come out differently.
//
// closestIndex() is evaluate_rpe.py's find_closest_index: a bisection over a sorted list that
// keeps the element closest to `value` among those it visits. Both neighbours of the insertion
// point are always visited, so the result is the closest element; between two equally close ones
// the first visited wins (the script's tie rule, which the RPE pairing depends on).
//
// Thread-safety: free functions, reentrant.

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "io/trajectory.h"

namespace lumaslam::eval {

struct IndexPair {
  std::size_t gt = 0;   // index into the ground truth
  std::size_t est = 0;  // index into the estimate
};

// Both lists sorted ascending (the io readers guarantee strictly increasing stamps).
// max_dt_ns <= 0 gives no pairs.
std::vector<IndexPair> associateStamps(std::span<const std::int64_t> gt_ns,
                                       std::span<const std::int64_t> est_ns,
                                       std::int64_t max_dt_ns);

std::vector<IndexPair> associate(const io::Trajectory& gt, const io::Trajectory& est,
                                 std::int64_t max_dt_ns);

std::vector<std::int64_t> stampsOf(const io::Trajectory& poses);

// `sorted` ascending and not empty (an empty list returns 0).
template <typename T>
std::size_t closestIndex(std::span<const T> sorted, T value) {
  if (sorted.empty()) {
    return 0;
  }
  const auto distance = [value](T x) { return x > value ? x - value : value - x; };
  std::size_t begin = 0;
  std::size_t end = sorted.size();
  std::size_t best = 0;
  T best_distance = distance(sorted[0]);
  while (begin < end) {
    const std::size_t middle = (begin + end) / 2;
    const T d = distance(sorted[middle]);
    if (d < best_distance) {
      best_distance = d;
      best = middle;
    }
    if (sorted[middle] == value) {
      return middle;
    }
    if (sorted[middle] > value) {
      end = middle;
    } else {
      begin = middle + 1;
    }
  }
  return best;
}

}  // namespace lumaslam::eval
