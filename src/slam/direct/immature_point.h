#pragma once
// A candidate point whose inverse depth is not known yet (DESIGN.md §5, issue 6 item 4): it
// lives in its host keyframe as an interval [idepth_min, idepth_max] and is traced along the
// epipolar line in each new frame, which narrows the interval, until mapping activates it.
//
// One trace (Engel et al., DSO, sec. 3.2 and LSD-SLAM's stereo search describe the method; this
// is our implementation):
//   1. the interval's ends project to a segment of the epipolar line in the target frame (the
//      far end at idepth_min, the near end at idepth_max or, while unbounded, a search length);
//   2. the pattern is compared at one-pixel steps along it (Huber SSD with the affine brightness
//      applied); best and second-best minima (the second at least 2 px away) give a quality ratio;
//   3. Gauss-Newton along the line refines the best position to sub-pixel;
//   4. the pixel uncertainty grows when the image gradient is perpendicular to the line:
//      err = 0.2 + 0.2 (a + b) / a with a = sum (g . l)^2, b = sum (g . l_perp)^2 over the pattern,
//      and the interval becomes the inverse depths of best -/+ err along the line.
// A trace that finds nothing better than `max_energy` per pixel marks an outlier; a segment
// shorter than `min_search_px` is skipped (the interval is already as tight as one pixel can make
// it, or there is no parallax: a pure rotation or a camera at rest tells nothing about depth).
//
// Thread-safety: a value; trace() reads the images only.

#include <array>
#include <cstdint>
#include <limits>

#include "core/se3.h"
#include "slam/direct/gradient_pyramid.h"
#include "slam/direct/pattern.h"
#include "slam/direct/pinhole.h"
#include "slam/direct/residual.h"

namespace lumaslam::direct {

struct TraceConfig {
  float max_search_px = 30.0F;  // segment length while the interval is unbounded (level 0)
  float min_search_px = 1.5F;   // shorter segments are skipped
  float huber = 9.0F;
  float max_energy = 12.0F * 12.0F;  // per pattern pixel, at the best position
  int gn_iterations = 3;
  float min_idepth = 1e-3F;        // the far end of an unbounded search (1 km)
  float max_idepth_start = 10.0F;  // the near end (0.1 m)
  float max_pixel_error = 8.0F;    // above: the line runs along an edge (bad condition)
};

enum class TraceStatus : std::uint8_t {
  Good = 0,
  Skipped,       // segment shorter than min_search_px: nothing to learn (or no parallax)
  OutOfBounds,   // the search segment leaves the image
  Outlier,       // best energy above max_energy
  BadCondition,  // gradient perpendicular to the line: position along it unknown
};

class ImmaturePoint {
 public:
  // Reads the pattern around level-0 pixel (u, v) of the host; false when it is too close to
  // the border.
  bool init(const GradientPyramid& host, float u, float v, float gradient_weight_c = 50.0F);

  // The host image was replaced (re-corrected with new photometric tables): its intensities,
  // weights and gradients are sampled again; the depth interval stays.
  void resample(const GradientPyramid& host, float gradient_weight_c = 50.0F);

  TraceStatus trace(const GradientPyramid& target, const Pinhole& camera, const SE3d& T_target_host,
                    const AffineBrightness& affine, const TraceConfig& config);

  [[nodiscard]] float u() const { return u_; }
  [[nodiscard]] float v() const { return v_; }
  [[nodiscard]] float idepthMin() const { return idepth_min_; }
  [[nodiscard]] float idepthMax() const { return idepth_max_; }  // infinity while unbounded
  [[nodiscard]] bool bounded() const { return idepth_max_ < std::numeric_limits<float>::max(); }
  [[nodiscard]] float idepth() const { return 0.5F * (idepth_min_ + idepth_max_); }
  [[nodiscard]] float quality() const { return quality_; }  // second-best / best energy
  [[nodiscard]] float lastEnergy() const { return last_energy_; }
  [[nodiscard]] float lastPixelError() const { return last_pixel_error_; }
  // How far along the epipolar line in the last traced frame the interval reaches, in pixels:
  // the segment's length when skipped (or badly conditioned), 2 x the pixel error when good.
  // Small means the depth's uncertainty hardly moves the point's projection there (DSO's
  // lastTracePixelInterval), whether or not the interval is tight in inverse depth.
  [[nodiscard]] float lastPixelInterval() const { return last_pixel_interval_; }
  [[nodiscard]] TraceStatus lastStatus() const { return last_status_; }
  [[nodiscard]] const std::array<float, kPatternSize>& hostIntensities() const { return host_; }

 private:
  float u_ = 0.0F;
  float v_ = 0.0F;
  std::array<float, kPatternSize> host_{};
  std::array<float, kPatternSize> weight_{};
  std::array<std::array<float, 2>, kPatternSize> grad_{};  // host gradient per pattern pixel
  float idepth_min_ = 0.0F;
  float idepth_max_ = std::numeric_limits<float>::infinity();
  float quality_ = 0.0F;
  float last_energy_ = 0.0F;
  float last_pixel_error_ = 0.0F;
  float last_pixel_interval_ = std::numeric_limits<float>::infinity();
  TraceStatus last_status_ = TraceStatus::Skipped;
};

}  // namespace lumaslam::direct
