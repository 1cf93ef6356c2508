#pragma once
// Two-view geometry for monocular initialisation: from point correspondences between two
// frames (normalised image coordinates), the relative pose T_2_1 up to scale (|t| = 1) and the
// triangulated inliers, or a refusal with a reason. Deterministic. TwoViewEstimator holds the
// workspace: configure() allocates it once, estimate() then allocates nothing (the per-frame path
// may call it while initialising); estimateTwoView() is the allocating convenience.
//
// Method (the idea of ORB-SLAM's initialiser, Mur-Artal et al. 2015, sec. IV; our code):
//   1. RANSAC with one sample stream for two models: every iteration draws 8 distinct
//      correspondences (own splitmix64 generator, seeded by the config); an essential matrix
//      comes from all 8 (normalised 8-point, Hartley 1997: Hartley normalisation, null vector,
//      then the closest matrix with singular values (s, s, 0)), a homography from the first 4
//      (normalised DLT, Hartley & Zisserman alg. 4.2). Null vectors: the column-pivoted QR of A^T
//      for the 8 rows of a sample, the SVD of A's triangular factor for a refit on many points.
//      A hypothesis stops being scored once it can no longer beat the best (each point adds at
//      most 2 t^2 to a score below), which changes no pick.
//   2. Both are scored MSAC-style (Torr & Zisserman 2000) with the threshold t = inlier_px:
//      E by the Sampson distance d (2 max(0, t^2 - d^2) per point), H by the symmetric transfer
//      distances d1 = |x2 - H x1|, d2 = |x1 - H^-1 x2|, which carry the noise of both images in
//      two dimensions (four times the variance of d), so they are held against 2t:
//      (max(0, 4t^2 - d1^2) + max(0, 4t^2 - d2^2)) / 4. A correct model then earns the same
//      expected score under either hypothesis (at most 2 t^2 a point), which the ratio rule
//      assumes; an inlier needs every term positive. Distances are in pixels (normalised times
//      focal_px).
//   3. The homography is chosen when S_H / (S_H + S_E) > homography_ratio (0.45), the essential
//      matrix otherwise; so a planar scene, which E also explains (it is degenerate for E), goes
//      to H. The chosen model is refitted linearly on all its inliers, then by Levenberg-
//      Marquardt (analytic Jacobians) on their geometric errors (Sampson distances on the
//      essential manifold, or the transfer distances) under a Geman-McClure loss of scale t (2t
//      for H), twice (the second time on the new inliers); E's first refinement also starts from
//      2 x 24 spread translation directions, since at a small baseline its cost is flat and has
//      several minima along the translation direction: every start gets 3 iterations, the 3
//      lowest are refined to convergence. Each step is kept only when the MSAC score does not
//      drop.
//   4. Decomposition into motion candidates: E into its 4 (R, t) (Hartley & Zisserman 9.6.2),
//      H into up to 8 (Faugeras & Lustman 1988, the SVD method).
//   5. Every inlier is triangulated for every candidate (linear DLT in normalised coordinates,
//      the null vector by the 4x4 self-adjoint eigensolver); it is good when it lies in front of
//      both cameras, reprojects within t in both images and its triangulation angle is at least
//      min_point_parallax_deg. The
//      candidate with the most good points wins (ties: the most points in front, which still
//      finds the right rotation when no point has parallax). Refusals, in this order: fewer than
//      max(min_inliers, min_good_fraction * inliers) good points ("no parallax" when the median
//      triangulation angle of the candidate with the most points in front is below
//      min_parallax_deg, "too few good points" otherwise); the median triangulation angle of the
//      inliers below min_parallax_deg ("no parallax": a pure rotation or a camera at rest never
//      gives a map); a second-best candidate (other than near-duplicates of the best) with more
//      than ambiguity_ratio times the best one's good points ("ambiguous").
//
// Deterministic: a given input, config and seed give the same bits with a given build (no
// threads, no global state); other compilers or CPUs (FMA contraction on aarch64) may differ in
// the last bits and so, rarely, in a RANSAC pick.
// Cost for 400 correspondences (20 % outliers) on one x86 core of the development VM
// (RelWithDebInfo, the other core busy): about 7-9 ms when E is chosen (about 40 % the screened
// refinement starts), 6 ms for H or a refused pure rotation (mostly the triangulation of every
// inlier for 8 candidates); RANSAC is ransac_iterations x (two minimal solves of 2 us + up to 2 n
// scores), about 2 ms.
//
// Allocation: TwoViewEstimator::configure() sizes every buffer for max_correspondences; estimate()
// uses fixed-size Eigen types and those buffers only, so it allocates nothing for
// n <= max_correspondences (tests/unit/slam/two_view_alloc_test.cpp counts). The building blocks
// below allocate nothing either. Thread-safety: an estimator is one workspace (one per thread);
// the free functions are pure.

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "core/se3.h"

namespace lumaslam::direct {

struct TwoViewConfig {
  int ransac_iterations = 256;
  double inlier_px = 2.0;  // threshold on the symmetric transfer / Sampson error, in pixels
  int min_inliers = 40;
  double min_parallax_deg = 1.0;   // median triangulation angle of the inliers below: refuse
  double min_good_fraction = 0.9;  // of the inliers, the fraction that must triangulate well
  std::uint64_t seed = 1;          // RANSAC is deterministic for a given seed
  double homography_ratio = 0.45;  // S_H / (S_H + S_E) above: the homography
  double ambiguity_ratio = 0.7;    // second-best candidate's good count above this times the best
  double min_point_parallax_deg = 0.25;  // a point triangulated at a smaller angle is not good
};

enum class TwoViewModel : std::uint8_t { None, Essential, Homography };

struct TwoViewResult {
  bool ok = false;
  // Why not ok (static strings), "" when ok: "size mismatch", "bad focal length", "bad config",
  // "too few correspondences", "non-finite correspondence", "no model", "too few inliers",
  // "no parallax", "too few good points", "ambiguous".
  const char* reason = "";
  TwoViewModel model = TwoViewModel::None;
  SE3d T_2_1;       // maps points of camera 1 into camera 2; |t| = 1
  int inliers = 0;  // correspondences flagged in `inlier`
  double median_parallax_deg = 0.0;
  std::vector<std::uint8_t> inlier;       // per correspondence: 1 inlier with a good triangulation
  std::vector<Eigen::Vector3d> points_1;  // per correspondence: point in camera 1 (NaN if not)
  // Diagnostics, also filled on most refusals.
  int model_inliers = 0;  // inliers of the chosen model (before the triangulation checks)
  double score_homography = 0.0;
  double score_essential = 0.0;
  int best_good = 0;    // good points of the chosen candidate
  int second_good = 0;  // good points of the runner-up
};

// The estimator with its workspace. configure() allocates everything once; estimate() then
// allocates nothing for up to max_correspondences correspondences (it refuses more with "too many
// correspondences"), so it may run on the per-frame path. Not thread-safe (one workspace); one
// estimator per thread.
class TwoViewEstimator {
 public:
  // Sizes the workspace for up to max_correspondences correspondences per call and keeps the
  // config. False when max_correspondences < 0 or the config is invalid (ransac_iterations < 1 or
  // inlier_px <= 0); estimate() then refuses ("too many correspondences" / "bad config").
  bool configure(int max_correspondences, const TwoViewConfig& config);

  // x1[i], x2[i]: normalised image coordinates (X/Z, Y/Z) of the same point in camera 1 and 2.
  // focal_px: the focal length in pixels, to express thresholds in pixels. The result, its
  // `inlier` and `points_1` (x1.size() entries; empty on "too many correspondences") are this
  // estimator's storage: valid until the next estimate() or configure().
  const TwoViewResult& estimate(std::span<const Eigen::Vector2d> x1,
                                std::span<const Eigen::Vector2d> x2, double focal_px);

  [[nodiscard]] int maxCorrespondences() const { return max_correspondences_; }
  [[nodiscard]] const TwoViewConfig& config() const { return config_; }

 private:
  const TwoViewResult& refuse(const char* reason);

  TwoViewConfig config_;
  int max_correspondences_ = 0;
  TwoViewResult result_;
  // Scratch, max_correspondences entries each (per correspondence, or per inlier of the model).
  std::vector<std::uint8_t> model_inlier_;
  std::vector<std::uint8_t> other_inlier_;
  std::vector<int> idx_;
  std::vector<Eigen::Vector2d> fit_1_;
  std::vector<Eigen::Vector2d> fit_2_;
  std::array<std::vector<double>, 8> parallax_;  // per motion candidate
  std::vector<double> median_scratch_;
  std::vector<std::uint8_t> good_;
  std::vector<Eigen::Vector3d> points_;
};

// Convenience: a TwoViewEstimator configured for x1.size() correspondences, and a copy of its
// result. Allocates (the workspace and the result); not for the per-frame path.
TwoViewResult estimateTwoView(std::span<const Eigen::Vector2d> x1,
                              std::span<const Eigen::Vector2d> x2, double focal_px,
                              const TwoViewConfig& config);

// The building blocks, exposed for the tests.

// Normalised 8-point over all given correspondences (at least 8): E with x2^T E x1 = 0 and
// singular values (1, 1, 0) (|E|_F = sqrt(2)); nullopt when fewer than 8 or degenerate.
std::optional<Eigen::Matrix3d> essentialEightPoint(std::span<const Eigen::Vector2d> x1,
                                                   std::span<const Eigen::Vector2d> x2);
// Normalised DLT over all given correspondences (at least 4): x2 ~ H x1, |H|_F = 1; nullopt when
// fewer than 4 or degenerate.
std::optional<Eigen::Matrix3d> homographyDlt(std::span<const Eigen::Vector2d> x1,
                                             std::span<const Eigen::Vector2d> x2);
// The 4 motions (R, t), |t| = 1, with E ~ [t]x R.
std::array<SE3d, 4> decomposeEssential(const Eigen::Matrix3d& E);
// The motions (R, t/|t|) with H ~ R + t n^T / d; returns how many were written (8, or 0 when the
// singular values are (nearly) repeated: a rotation-only or degenerate homography).
int decomposeHomography(const Eigen::Matrix3d& H, std::array<SE3d, 8>& motions);
// Linear (DLT) triangulation in normalised coordinates; nullopt when the point is at infinity.
std::optional<Eigen::Vector3d> triangulateDlt(const SE3d& T_2_1, const Eigen::Vector2d& x1,
                                              const Eigen::Vector2d& x2);

}  // namespace lumaslam::direct
