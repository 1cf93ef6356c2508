#pragma once
// Coarse-to-fine direct image alignment of a frame against a reference keyframe's points
// (DESIGN.md §5, issue 6 item 3): SE3 plus affine brightness (a, b), Huber-robust residuals over
// the 8-pixel pattern, Levenberg-Marquardt per pyramid level from the coarsest, several motion
// hypotheses when the first fails, and an explicit "lost" verdict.
//
// Reference: setReference() takes level-0 points (pixel + inverse depth) of the keyframe and,
// per level, averages the inverse depths that fall on one level pixel (a coarse level has
// fewer, denser points), then stores each point's pattern intensities from the keyframe's
// pyramid. Weighting: Huber at `huber` grey levels times c^2 / (c^2 + |grad|^2) (DSO's
// gradient-dependent weight: sharp edges are the least reliable under blur and sub-pixel error).
// Pixels above `outlier_cutoff` are outliers (they add cutoff^2 to the energy so that a pose
// cannot win by making points outliers); when more than 60 % are outliers at a level's start the
// cutoff doubles (up to three times), which lets a bad initial guess still converge.
//
// Brightness prior: calibrated frames normalised by their exposure (the photometric stage does
// that) have a = b = 0 between frames, so the prior pulls (a, b) to the given values with a
// weight per residual; with raw frames (--photometric off) the weights are 0 and (a, b) are free.
//
// Memory: configure() allocates everything (per-level point stores sized from max_points);
// setReference() and track() allocate nothing.
//
// Thread-safety: thread-bound (the tracking thread).

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "core/error.h"
#include "core/se3.h"
#include "slam/direct/frame_track.h"
#include "slam/direct/gradient_pyramid.h"
#include "slam/direct/pattern.h"
#include "slam/direct/pinhole.h"
#include "slam/direct/residual.h"

namespace lumaslam::direct {

struct DirectTrackerConfig {
  int levels = 5;                // pyramid levels used (<= those of the frames), but ...
  int max_points = 4000;         // reference points at level 0 (store size)
  float huber = 9.0F;            // grey levels
  float outlier_cutoff = 20.0F;  // grey levels
  float gradient_weight_c = 50.0F;
  // ... levels with fewer pixels than this are left out: the coarsest is then 40x30 at 640x480
  // (5 levels) and at 320x240 (4). A 20x15 level holds some 70 averaged points, where a step
  // that pushes a third of them out of view can still look like a gain (docs/DIRECT.md: the
  // qemu-aarch64 async run-off). DSO stops at about 5000 px.
  int min_coarsest_pixels = 1200;
  // LM iterations per level, index 0 = finest.
  std::array<int, GradientPyramid::kMaxLevels> iterations = {10, 20, 50, 50, 50, 50, 50, 50};
  // Lost: final RMSE above this (grey levels), or inliers (|r| <= outlier_cutoff) below the
  // fraction, or fewer than min_points usable at the finest level. Measured on `const` at
  // 320x240 with true depths (slam_direct_tracker_test): converged poses 3.3-3.8 RMSE and
  // >= 99.7 % inliers; a wrong pose or another place 10.9-11.0 and 61-63 %.
  float lost_rmse = 12.0F;
  float min_inlier_fraction = 0.8F;
  int min_points = 30;
  // Hypotheses tried at the coarsest level before the best is refined; the second and third
  // best are refined when the first ends lost.
  int refine_hypotheses = 3;
  // true: the 8-pixel pattern per point; false: its centre pixel only, as DSO's frame tracker
  // does (8x cheaper; the window optimisation keeps the pattern). The coarse levels' averaged
  // points are dense enough that one pixel each constrains the pose.
  bool full_pattern = true;
};

struct ReferencePoint {
  float u = 0.0F;  // level-0 pixel
  float v = 0.0F;
  float idepth = 0.0F;  // > 0
};

struct AffinePrior {
  AffineBrightness mean;  // pulled towards
  double weight_a = 0.0;  // per residual; 0: free
  double weight_b = 0.0;
};

class DirectTracker {
 public:
  Result<void> configure(const DirectTrackerConfig& config, const Pinhole& camera, int width,
                         int height);

  // The keyframe: its gradient pyramid (same size as configured) and its points. Copies what it
  // needs; `ref` may change afterwards. Points beyond max_points are ignored.
  void setReference(const GradientPyramid& ref, std::span<const ReferencePoint> points);
  [[nodiscard]] int referencePoints(int level) const {
    return static_cast<int>(levels_[static_cast<std::size_t>(level)].count);
  }

  // Aligns `target` to the reference. `guesses` (at least one): initial T_target_ref, tried in
  // order at the coarsest level.
  TrackResult track(const GradientPyramid& target, std::span<const SE3d> guesses,
                    const AffineBrightness& affine_guess, const AffinePrior& prior);
  // Every guess refined to the finest level, the converged one with the lowest RMSE kept (not
  // the first good one): for frames off the per-frame path, where a plausible but wrong
  // minimum costs more than the extra refinements.
  TrackResult trackBest(const GradientPyramid& target, std::span<const SE3d> guesses,
                        const AffineBrightness& affine_guess, const AffinePrior& prior);

  // A brightness guess for `target` at pose T: (a, b) with b = 0 and e^a the ratio of the
  // mean intensities of the coarsest level's points in view to the keyframe's (for a frame whose
  // photometric correction just changed, which moves brightness by more than the LM basin).
  [[nodiscard]] AffineBrightness estimateAffine(const GradientPyramid& target, const SE3d& T) const;

  [[nodiscard]] int levels() const { return num_levels_; }

 private:
  struct LevelPoint {
    float u = 0.0F;  // level pixel (integer positions)
    float v = 0.0F;
    float idepth = 0.0F;
    std::array<float, kPatternSize> host{};    // pattern intensities in the keyframe
    std::array<float, kPatternSize> weight{};  // gradient-dependent weights
  };
  struct Level {
    std::vector<LevelPoint> points;  // capacity fixed at configure()
    std::size_t count = 0;
    std::vector<float> sum;  // idepth accumulation grid (w x h)
    std::vector<float> n;
    Pinhole k;
    int width = 0;
    int height = 0;
  };
  struct Evaluation {
    double energy = 0.0;
    Eigen::Matrix<double, 8, 8> H;
    Eigen::Matrix<double, 8, 1> g;
    int residuals = 0;
    int inliers = 0;
    int outliers = 0;
    int points_in_view = 0;
    double inlier_sq = 0.0;
  };

  Evaluation evaluate(int level, const GradientPyramid& target, const SE3d& T,
                      const AffineBrightness& ab, const AffinePrior& prior, float cutoff,
                      bool jacobians) const;
  // LM at one level; updates T/ab; returns the last accepted evaluation.
  Evaluation optimizeLevel(int level, const GradientPyramid& target, SE3d& T, AffineBrightness& ab,
                           const AffinePrior& prior, float& cutoff, int& iterations) const;
  TrackResult refine(const GradientPyramid& target, const SE3d& guess, const AffineBrightness& ab,
                     const AffinePrior& prior) const;

  DirectTrackerConfig config_;
  std::array<Level, GradientPyramid::kMaxLevels> levels_;
  int num_levels_ = 0;
  // Per hypothesis ranking scratch.
  std::vector<std::pair<double, int>> ranking_;
};

}  // namespace lumaslam::direct
