#pragma once
// The sliding window of the direct part (DESIGN.md §5, issue 6 item 4): up to kMaxWindow
// keyframes (pose T_cw, affine brightness a, b), the active points they host (inverse depth),
// and windowed Levenberg-Marquardt over all of them on the photometric residuals, with
// marginalisation of a keyframe that leaves.
//
// Residual of point p (host h, pattern pixel q, inverse depth rho) in target keyframe t:
//   r = I_t(pi(R_th K^-1 q / rho + t_th)) - (e^(a_t - a_h) (I_h(q) - b_h) + b_t)
// (residual.h computes it with the relative affine ar = a_t - a_h, br = b_t - e^ar b_h and its
// derivatives in the relative pose; they are mapped onto the two keyframes' parameters here:
// d xi_th = d xi_t - Adj(T_th) d xi_h for left perturbations T <- exp(xi) T of T_cw.)
// Robust weight: Huber times the gradient weight c^2/(c^2+|grad|^2) of the host pixel, as in the
// tracker. A (point, target) residual whose pattern energy at a linearisation exceeds
// outlier_energy per pixel, or that leaves the image, is dropped for good; a point left without
// residuals is removed.
//
// Solve: points are eliminated per point (a 1x1 block each) by the Schur complement, the reduced
// system over the keyframes (8 parameters each: xi (v, w), a, b) is solved by LDLT, the points
// are back-substituted. Gauge: the first keyframe of the run is fixed (pose and brightness)
// until it is marginalised; from then on the marginalisation prior holds the window in place.
// Scale is the one free direction left (monocular); LM damping keeps it where it was.
//
// Marginalisation of keyframe m (DSO's scheme, our implementation): the points m hosts are
// eliminated with all their residuals (their information stays, as a prior on the keyframes
// they linked), residuals of other points into m are dropped, then m's own parameters are
// eliminated by the Schur complement (marginalization.h explains why this keeps exactly what
// the measurements said about the rest). The prior is linear around a linearisation point x0
// per keyframe, fixed when the keyframe first enters the prior (first estimates): later priors
// linearised at the current estimate are re-expressed at x0 (b' = b - H (x_c - x0)).
// Not done (named in docs/DIRECT.md): DSO also evaluates the residuals of keyframes in the
// prior at their first estimates (full FEJ); here only the prior is kept at x0.
//
// Memory: configure() allocates everything (keyframe pyramids, point stores, fixed-size
// 64x64 systems); nothing afterwards.
//
// Thread-safety: thread-bound (the mapping side).

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "core/error.h"
#include "core/se3.h"
#include "slam/direct/direct_tracker.h"
#include "slam/direct/gradient_pyramid.h"
#include "slam/direct/pattern.h"
#include "slam/direct/pinhole.h"
#include "slam/direct/residual.h"

namespace lumaslam::direct {

inline constexpr int kMaxWindow = 8;
inline constexpr int kFrameDims = 8;  // xi (6), a, b
inline constexpr int kWindowDims = kMaxWindow * kFrameDims;

struct WindowConfig {
  int max_keyframes = 7;  // <= kMaxWindow
  int max_points = 4000;  // active points over the window
  int levels = 5;         // pyramid levels of the keyframe images (only level 0 is used here)
  float huber = 9.0F;
  float gradient_weight_c = 50.0F;
  // A residual (all pattern pixels) with more Huber energy than this per pixel is dropped.
  float outlier_energy = 12.0F * 12.0F;
  // Affine brightness prior per residual towards a = b = 0 (calibrated, exposure-normalised
  // frames); 0: free (raw frames).
  double affine_prior_a = 0.0;
  double affine_prior_b = 0.0;
  int iterations = 6;
  float min_idepth = 1e-4F;
};

struct WindowPoint {
  std::uint8_t host = 0xFF;  // keyframe slot (0xFF: none)
  float u = 0.0F;            // level-0 pixel in the host
  float v = 0.0F;
  float idepth = 0.0F;
  std::array<float, kPatternSize> intensity{};
  std::array<float, kPatternSize> weight{};
  // Per target slot: 1 the residual is active, 0 none (host, dropped, or never created).
  std::array<std::uint8_t, kMaxWindow> active{};
  float energy = 0.0F;  // last linearisation, all residuals
};

struct WindowKeyframeState {
  bool used = false;
  std::int64_t id = -1;  // the caller's keyframe id
  SE3d T_cw;             // world to camera
  AffineBrightness affine;
};

struct OptimizeStats {
  int iterations = 0;
  int accepted = 0;
  double energy_before = 0.0;
  double energy_after = 0.0;
  int residuals = 0;          // active (point, target) residuals after the last linearisation
  int dropped_residuals = 0;  // outliers or out of view
  int removed_points = 0;
  [[nodiscard]] double rmseAfter() const;  // per pattern pixel, sqrt(energy / n)
};

// Where a marginalised or removed point goes (the global map): world position and host
// intensity at the pattern centre.
struct MapPoint {
  float x = 0.0F;
  float y = 0.0F;
  float z = 0.0F;
  float intensity = 0.0F;
};

class Window {  // NOLINT(clang-analyzer-optin.performance.Padding)
 public:
  Result<void> configure(const WindowConfig& config, const Pinhole& camera, int width, int height);
  void reset();

  [[nodiscard]] int keyframes() const { return count_; }
  [[nodiscard]] int maxKeyframes() const { return config_.max_keyframes; }
  [[nodiscard]] bool full() const { return count_ >= config_.max_keyframes; }
  // Adds a keyframe; its image goes into pyramid(slot) (the caller swaps its frame's
  // gradient pyramid in). Returns the slot, or -1 when the window is full.
  int addKeyframe(std::int64_t id, const SE3d& T_cw, const AffineBrightness& affine);
  GradientPyramid& pyramid(int slot) { return pyramids_[static_cast<std::size_t>(slot)]; }
  [[nodiscard]] const GradientPyramid& pyramid(int slot) const {
    return pyramids_[static_cast<std::size_t>(slot)];
  }
  [[nodiscard]] const WindowKeyframeState& keyframe(int slot) const {
    return frames_[static_cast<std::size_t>(slot)];
  }
  // Slot of the newest keyframe (-1 when empty).
  [[nodiscard]] int newest() const { return newest_; }
  // Slots in order of addition, oldest first.
  [[nodiscard]] std::span<const int> order() const {
    return {order_.data(), static_cast<std::size_t>(count_)};
  }

  // Activates a point hosted in `slot` at level-0 pixel (u, v): residuals into every other
  // keyframe of the window. False when the store is full or the pattern leaves the image.
  bool addPoint(int slot, float u, float v, float idepth);
  [[nodiscard]] int points() const { return static_cast<int>(num_points_); }
  [[nodiscard]] std::span<const WindowPoint> pointStore() const {
    return {points_.data(), num_points_};
  }
  // Points hosted in `slot` with an active residual into `target`.
  [[nodiscard]] int pointsSeenIn(int slot, int target) const;

  OptimizeStats optimize(int iterations);

  // All active points expressed in keyframe `slot` (pixel + inverse depth there), for the
  // tracker; returns how many were written into `out`.
  int projectInto(int slot, std::span<ReferencePoint> out) const;

  // Marginalises keyframe `slot` (see the header comment); the points it hosted are written to
  // `map` (up to its size); returns how many were written.
  int marginalize(int slot, std::span<MapPoint> map);

  // World position of a point.
  [[nodiscard]] MapPoint worldPoint(const WindowPoint& p) const;

  void setAffinePrior(double weight_a, double weight_b) {
    config_.affine_prior_a = weight_a;
    config_.affine_prior_b = weight_b;
  }
  [[nodiscard]] bool hasPrior() const { return prior_active_; }
  // The prior's Hessian over the stacked (xi, a, b) of the slots (tests).
  [[nodiscard]] const Eigen::Matrix<double, kWindowDims, kWindowDims>& priorHessian() const {
    return prior_hessian_;
  }
  [[nodiscard]] const Eigen::Matrix<double, kWindowDims, 1>& priorGradient() const {
    return prior_b_;
  }

  // The keyframe image of `slot` was replaced (re-corrected with new photometric tables,
  // pyramid(slot) rebuilt by the caller): the intensities and gradient weights of the points it
  // hosts are sampled again.
  void refreshHost(int slot);
  // Every keyframe image was re-corrected: the affine brightness estimated against the old
  // images means nothing now. Each keyframe's (a, b) restarts at 0, and the prior forgets them
  // (their dimensions are marginalised out of it: its information on the poses stays, reduced
  // by what it owed to the brightness). Allocation-free.
  void forgetBrightness();

 private:
  struct Linearization {
    double energy = 0.0;
    int residuals = 0;
    int pixels = 0;
  };
  // Relative quantities of a (host, target) pair, precomputed per linearisation.
  struct Pair {
    SE3d T_th;
    Eigen::Matrix3f R;
    Eigen::Vector3f t;
    float exp_a = 1.0F;
    float b = 0.0F;    // br = b_t - e^ar b_h
    float b_h = 0.0F;  // host b (the host intensity offset)
    Eigen::Matrix<double, 6, 6> adj;
    Eigen::Matrix3f K_rki;  // K R K^-1
    Eigen::Vector3f Kt;
    Eigen::Matrix<double, 8, 8> A_t;  // d(xi_th, ar, br) / d(target's xi, a, b)
    Eigen::Matrix<double, 8, 8> A_h;  // ... / d(host's xi, a, b)
  };

  void computePairs();
  // Evaluates (and with `build` linearises into H_, b_ and the per-point Schur terms) all active
  // residuals at the current state. `drop`: residuals above the outlier energy or out of view
  // are dropped.
  Linearization linearize(bool build, bool drop, bool only_host = false, int host_slot = -1);
  double priorEnergy() const;
  void addPriorToSystem();
  Eigen::Matrix<double, kFrameDims, 1> frameDelta(int slot) const;  // x (-) x0 of the prior
  void removeDeadPoints(OptimizeStats& stats);
  // Subtracts point i's Schur term (with its H_pp taken as `hpp`) from H and b.
  void eliminatePoint(std::size_t i, double hpp, Eigen::Matrix<double, kWindowDims, kWindowDims>& H,
                      Eigen::Matrix<double, kWindowDims, 1>& b) const;
  // frameDelta() of every keyframe, stacked by slot.
  [[nodiscard]] Eigen::Matrix<double, kWindowDims, 1> stackedDelta() const;
  void backupSystem();  // H_, b_ and the per-point Schur terms
  void restoreSystem();
  [[nodiscard]] bool isFixed(int slot) const { return slot == fixed_slot_; }
  void samplePattern(WindowPoint& p) const;  // intensity and weight from the host's level 0

  WindowConfig config_;
  Pinhole camera_;
  int width_ = 0;
  int height_ = 0;
  std::array<GradientPyramid, kMaxWindow> pyramids_;
  std::array<WindowKeyframeState, kMaxWindow> frames_;
  std::array<WindowKeyframeState, kMaxWindow> backup_frames_;
  std::array<int, kMaxWindow> order_{};
  int count_ = 0;
  int newest_ = -1;
  int fixed_slot_ = -1;
  bool ever_had_keyframe_ = false;

  std::vector<WindowPoint> points_;
  std::size_t num_points_ = 0;
  std::vector<float> backup_idepth_;
  // Per-point Schur terms of the last build: H_pp, b_p, and H_fp over the window's dims.
  std::vector<double> hpp_;
  std::vector<double> bp_;
  std::vector<Eigen::Matrix<double, kWindowDims, 1>> hfp_;
  std::vector<std::uint8_t> touched_;  // per point: bit i = slot i has a block in hfp
  std::vector<double> point_energy_;   // per point, the last linearisation
  Eigen::Matrix<double, kWindowDims, kWindowDims> backup_hessian_;
  Eigen::Matrix<double, kWindowDims, 1> backup_b_;
  std::vector<double> backup_hpp_;
  std::vector<double> backup_bp_;
  std::vector<Eigen::Matrix<double, kWindowDims, 1>> backup_hfp_;
  std::vector<std::uint8_t> backup_touched_;

  std::array<std::array<Pair, kMaxWindow>, kMaxWindow> pairs_;
  // Per (host, target): the relative system summed over the pair's residuals.
  std::array<std::array<Eigen::Matrix<double, 8, 8>, kMaxWindow>, kMaxWindow> pair_hessian_;
  std::array<std::array<Eigen::Matrix<double, 8, 1>, kMaxWindow>, kMaxWindow> pair_b_;

  Eigen::Matrix<double, kWindowDims, kWindowDims> H_;  // full (frames + points Schur'd)
  Eigen::Matrix<double, kWindowDims, 1> b_;
  Eigen::Matrix<double, kWindowDims, kWindowDims> A_;  // damped, reduced
  Eigen::Matrix<double, kWindowDims, 1> delta_;
  Eigen::LDLT<Eigen::Matrix<double, kWindowDims, kWindowDims>> ldlt_;

  // Marginalisation prior over slots (8 dims each), linear around x0.
  bool prior_active_ = false;
  Eigen::Matrix<double, kWindowDims, kWindowDims> prior_hessian_;
  Eigen::Matrix<double, kWindowDims, 1> prior_b_;
  std::array<bool, kMaxWindow> prior_has_x0_{};
  std::array<WindowKeyframeState, kMaxWindow> prior_x0_;
  Eigen::LDLT<Eigen::Matrix<double, kFrameDims, kFrameDims>> ldlt_m_;
  Eigen::LDLT<Eigen::Matrix<double, 2 * kMaxWindow, 2 * kMaxWindow>> ldlt_a_;
};

}  // namespace lumaslam::direct
