#pragma once
// Descriptor matching between two feature sets: windowed (by predicted position, through a grid
// index of the second set) and brute force, with ORB-SLAM's filters written anew:
// - absolute Hamming threshold (max_distance; ORB-SLAM's TH_LOW is 50),
// - ratio test best < ratio * second best (over candidates of the window),
// - one-to-one: a feature of the second set claimed by several of the first keeps the claim with
//   the smallest distance (ties: the first claim),
// - rotation consistency: a 30-bin histogram of angle differences; matches outside the three
//   fullest bins (and in the 2nd/3rd only if they hold >= 10 % of the fullest) are dropped.
//
// The "query" set is generic: the tracker passes its tracks, the hybrid tracker will pass map
// points projected into the frame (predicted positions + descriptors + predicted level).
//
// Memory: configure() sizes the grid and the match buffers for `capacity` features per set;
// matching allocates nothing. The returned span points into the matcher and stays valid until
// its next call.
//
// Thread-safety: thread-bound (owns scratch buffers).

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "core/error.h"
#include "slam/features/features.h"

namespace lumaslam::features {

struct Match {
  std::int32_t query = 0;  // index into the first set (previous frame / tracks / map points)
  std::int32_t train = 0;  // index into the second set (current frame)
  std::int32_t distance = 0;
};

struct MatchConfig {
  int max_distance = 50;  // Hamming, inclusive
  float ratio = 0.8F;     // best < ratio * second best; >= 1 disables
  bool one_to_one = true;
  bool check_rotation = true;  // 30-bin histogram of angle differences, keep the 3 fullest
  // Windowed only: pyramid levels of the pair may differ by at most this much (< 0: any).
  int max_level_difference = 1;
  // Windowed only: the search radius (level-0 px) is radius * scale of the query's level.
  bool scale_radius_by_level = true;
};

Result<void> validate(const MatchConfig& config);

class Matcher {
 public:
  static constexpr int kRotationBins = 30;

  // Sizes the grid index for width x height (level-0) frames and buffers for `capacity`
  // features per set; grid_cell is the index's cell size in pixels.
  Result<void> configure(int width, int height, int capacity, int grid_cell = 16);

  // Each query i is searched for in `train` within `radius` of predicted[i] (or of its own
  // position when `predicted` is empty). Query indices in the result are into `query`.
  std::span<const Match> matchWindowed(std::span<const Feature> query,
                                       std::span<const Feature> train, float radius,
                                       const MatchConfig& config,
                                       std::span<const Point2f> predicted = {});

  // Every query against every train feature (for small sets: tests, relocalisation).
  std::span<const Match> matchAll(std::span<const Feature> query, std::span<const Feature> train,
                                  const MatchConfig& config);

  [[nodiscard]] std::span<const Match> matches() const { return {matches_.data(), count_}; }
  // Filter counts of the last call (for tuning and stats).
  struct Stats {
    int candidates = 0;  // queries with at least one train feature in reach
    int rejected_distance = 0;
    int rejected_ratio = 0;
    int rejected_one_to_one = 0;
    int rejected_rotation = 0;
  };
  [[nodiscard]] const Stats& stats() const { return stats_; }
  [[nodiscard]] int capacity() const { return capacity_; }

 private:
  void buildGrid(std::span<const Feature> train);
  void claim(int query, int train, int distance);
  void finish(std::span<const Feature> query, std::span<const Feature> train,
              const MatchConfig& config);

  int width_ = 0;
  int height_ = 0;
  int capacity_ = 0;
  int cell_ = 16;
  int cells_x_ = 0;
  int cells_y_ = 0;
  std::vector<std::int32_t> cell_begin_;  // cells + 1
  std::vector<std::int32_t> cell_fill_;   // counting-sort cursor
  std::vector<std::int32_t> sorted_;      // train indices grouped by cell
  std::vector<std::int32_t> owner_;       // per train feature: slot in claims_ or -1
  std::vector<Match> claims_;
  std::vector<Match> matches_;
  std::size_t claim_count_ = 0;
  std::size_t count_ = 0;
  std::array<std::int32_t, kRotationBins> hist_{};
  Stats stats_;
};

// Angle difference b - a wrapped to [0, 2 pi), and its bin of kRotationBins.
int rotationBin(float angle_a, float angle_b);

// The rotation-consistency rule on a histogram of rotationBin()s: the three fullest bins, the
// 2nd and 3rd only when they hold >= 10 % of the fullest (ORB-SLAM's rule).
std::array<bool, Matcher::kRotationBins> rotationBinsToKeep(
    const std::array<std::int32_t, Matcher::kRotationBins>& hist);

}  // namespace lumaslam::features
