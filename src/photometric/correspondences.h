#pragma once
// From a frame pair's feature matches to photometric samples (DESIGN.md §4, as OSPC does):
//   1. drop matches whose patch leaves either image (border);
//   2. drop displacement outliers, |d| > mean + sigma_factor x sigma over the pair's matches;
//   3. keep the dominant motion per image block: per block (of frame 1), a histogram of
//      displacement angles; matches further than angle_tolerance from the block's modal
//      direction are dropped (blocks with too few moving matches, and matches that barely move,
//      are left alone: their direction is noise);
//   3b. (refine) align frame 2's position to frame 1's patch by Lucas-Kanade (see the options);
//   4. sample around both keypoints (bilinear at the sub-pixel positions), one of two ways:
//      Patch: the (2 patch_radius + 1)^2 patch centred on the keypoint; a patch with any pixel
//        <= black_level or >= saturation_level in either image is dropped;
//      Flat (default): the flat_samples pixels of the refinement window whose intensity
//        gradient (in both images) is smallest and at most flat_max_gradient; a keypoint sits on
//        the strongest gradients of its neighbourhood, where a position error of a tenth of a
//        pixel changes the sample by several grey levels, while on a flat pixel next to it the
//        same error changes nothing. Clipped pixels are skipped one by one; a match with fewer
//        than flat_min_samples usable pixels is dropped (not_flat); optionally their mean is
//        written as one sample (flat_average);
//   5. a match whose mean sample intensity order contradicts the exposure ratio (k > 1 but
//      M1 < M2 - order_noise, or the reverse) is dropped, only where the vignette cannot
//      explain it (|R1 - R2| <= order_max_radial_change) and k differs from 1 by more than
//      order_min_ratio_step;
//   6. one PixelPair per sampled pixel, radii from the RadiusMap, into the caller's span.
//
// Thread-safety: pure function; the workspace belongs to the caller.

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "core/image.h"
#include "photometric/samples.h"
#include "photometric/vignette.h"

namespace lumaslam::photometric {

// One feature match: keypoint (x1, y1) in frame 1, (x2, y2) in frame 2, in pixels.
struct KeypointMatch {
  float x1 = 0.0F;
  float y1 = 0.0F;
  float x2 = 0.0F;
  float y2 = 0.0F;
};

enum class SampleMode { Patch, Flat };

struct CorrespondenceOptions {
  SampleMode sample = SampleMode::Flat;
  int patch_radius = 1;  // Patch: (2r + 1)^2 pixels, 1 -> 3x3, 2 -> 5x5
  // Flat: pixels per match, chosen in the (2 refine_radius + 1)^2 window (refine_radius <= 8).
  int flat_samples = 9;
  int flat_min_samples = 3;
  double flat_max_gradient = 4.0;  // grey levels per pixel (central differences, both images)
  // Flat: write one PixelPair per match, the mean of its flat samples within flat_spread grey
  // levels of their median M1 (one flat region), instead of every sample. Less noise per
  // sample, but measured worse on autoexp seed 1 (response 8.2 % vs 3.5 %: 10x fewer samples,
  // and the brighter flat regions, noisier in grey levels, fail the spread test); off.
  bool flat_average = false;
  double flat_spread = 4.0;
  double sigma_factor = 2.0;  // displacement outliers beyond mean + factor x sigma
  int blocks_x = 4;           // block grid for the motion-direction test
  int blocks_y = 4;
  int angle_bins = 36;
  double angle_tolerance_deg = 30.0;
  double min_motion_px = 1.0;             // slower matches skip the direction test
  std::size_t min_block_matches = 4;      // moving matches a block needs for the direction test
  int black_level = 3;                    // pixel <= this is black
  int saturation_level = 252;             // pixel >= this is saturated
  double order_noise = 2.0;               // grey levels of slack for the intensity-order test
  double order_min_ratio_step = 0.02;     // test only when |k - 1| exceeds this
  double order_max_radial_change = 0.05;  // ... and the vignette nearly cancels
  // Sub-pixel refinement of the frame-2 position before sampling: a feature is located to about
  // a pixel of its pyramid level only, and a patch sampled a fraction of a pixel off on a corner's
  // gradients differs by tens of grey levels. Lucas-Kanade on a (2 refine_radius + 1)^2 window,
  // translation + affine brightness (a M1 + b: the exposure change), refine_iterations
  // Gauss-Newton steps; matches that move more than refine_max_shift px or whose aligned window
  // keeps an RMS residual above refine_max_residual grey levels are dropped (refine_failures).
  bool refine = true;
  int refine_radius = 4;
  int refine_iterations = 10;
  double refine_max_shift = 3.0;
  double refine_max_residual = 4.0;
  // Refine a similarity (shift, scale, rotation about the keypoint) instead of a shift, and
  // sample frame 2 through it: a feature the camera approached is magnified in frame 2.
  bool refine_similarity = false;
};

// Counts per outcome; input == accepted + the rejections (refine_failures included).
struct CorrespondenceStats {
  std::size_t input = 0;
  std::size_t border = 0;
  std::size_t displacement_outliers = 0;
  std::size_t direction_outliers = 0;
  std::size_t black_or_saturated = 0;
  std::size_t order_contradictions = 0;
  std::size_t refine_failures = 0;
  std::size_t not_flat = 0;         // Flat: too few flat, unclipped pixels near the keypoint
  std::size_t out_of_capacity = 0;  // accepted but no room left in the output span
  std::size_t accepted = 0;         // matches whose patch was written
  std::size_t pairs_written = 0;    // PixelPairs written (<= accepted x samplesPerMatch)

  CorrespondenceStats& operator+=(const CorrespondenceStats& o);
};

// The most PixelPairs one match writes (size the output span with it).
std::size_t samplesPerMatch(const CorrespondenceOptions& options);

// Scratch reused across calls (grows to the largest match count, then no allocation).
struct CorrespondenceWorkspace {
  // Room for up to max_matches matches with these options: filterCorrespondences then does not
  // allocate (the calibrator reserves once, in configure()).
  void reserve(std::size_t max_matches, const CorrespondenceOptions& options);

  std::vector<std::uint8_t> state;
  std::vector<float> displacement;
  std::vector<float> angle;
  std::vector<std::size_t> histogram;
  std::vector<double> modal;
};

// k = e1 / e2 or NaN (then the order test is skipped). Writes into out[0, pairs_written).
CorrespondenceStats filterCorrespondences(std::span<const KeypointMatch> matches,
                                          ImageView<const std::uint8_t> image1,
                                          ImageView<const std::uint8_t> image2, double k,
                                          std::span<PixelPair> out,
                                          const CorrespondenceOptions& options = {},
                                          CorrespondenceWorkspace* workspace = nullptr);

}  // namespace lumaslam::photometric
