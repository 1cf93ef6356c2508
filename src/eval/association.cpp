#include "eval/association.h"

#include <algorithm>
#include <tuple>

namespace lumaslam::eval {

std::vector<IndexPair> associateStamps(std::span<const std::int64_t> gt_ns,
                                       std::span<const std::int64_t> est_ns,
                                       std::int64_t max_dt_ns) {
  struct Candidate {
    std::int64_t diff;
    std::size_t gt;
    std::size_t est;
  };
  std::vector<Candidate> candidates;
  if (max_dt_ns <= 0) {
    return {};
  }
  // The estimate is sorted, so the candidates of one GT stamp are a contiguous window: the same
  // candidate set as associate.py's all-pairs product, without its O(n m) cost.
  std::size_t first = 0;
  for (std::size_t i = 0; i < gt_ns.size(); ++i) {
    const std::int64_t t = gt_ns[i];
    while (first < est_ns.size() && est_ns[first] <= t - max_dt_ns) {
      ++first;
    }
    for (std::size_t j = first; j < est_ns.size() && est_ns[j] < t + max_dt_ns; ++j) {
      const std::int64_t diff = est_ns[j] > t ? est_ns[j] - t : t - est_ns[j];
      candidates.push_back({diff, i, j});
    }
  }
  // Stamps are sorted, so ordering by index is ordering by stamp: (diff, t_gt, t_est).
  std::sort(candidates.begin(), candidates.end(), [](const Candidate& a, const Candidate& b) {
    return std::tie(a.diff, a.gt, a.est) < std::tie(b.diff, b.gt, b.est);
  });
  std::vector<bool> gt_used(gt_ns.size(), false);
  std::vector<bool> est_used(est_ns.size(), false);
  std::vector<IndexPair> pairs;
  for (const Candidate& c : candidates) {
    if (!gt_used[c.gt] && !est_used[c.est]) {
      gt_used[c.gt] = true;
      est_used[c.est] = true;
      pairs.push_back({c.gt, c.est});
    }
  }
  std::sort(pairs.begin(), pairs.end(), [](const IndexPair& a, const IndexPair& b) {
    return std::tie(a.gt, a.est) < std::tie(b.gt, b.est);
  });
  return pairs;
}

std::vector<std::int64_t> stampsOf(const io::Trajectory& poses) {
  std::vector<std::int64_t> t;
  t.reserve(poses.size());
  for (const auto& p : poses) {
    t.push_back(p.t_ns);
  }
  return t;
}

std::vector<IndexPair> associate(const io::Trajectory& gt, const io::Trajectory& est,
                                 std::int64_t max_dt_ns) {
  const std::vector<std::int64_t> a = stampsOf(gt);
  const std::vector<std::int64_t> b = stampsOf(est);
  return associateStamps(a, b, max_dt_ns);
}

}  // namespace lumaslam::eval
