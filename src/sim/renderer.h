#pragma once
// Ray-cast renderer of the simulated scene into a linear radiance image.
//
// One ray per pixel through the pixel centre (pixel (0,0) is the centre of the top-left pixel,
// the project's convention), with
// - trilinear mip-mapped texture filtering by the pixel's footprint on the surface,
// - 4x rotated-grid supersampling of pixels on region boundaries (object edges, window
//   frames) — together these keep the images free of aliasing,
// - optional motion blur: the exposure interval is split into K sub-frames (K chosen from the
//   image motion during the exposure, so that sub-frames are <= ~1.5 px apart, up to a limit),
//   each jittered by a stratified sub-pixel offset, and averaged,
// - optional rolling shutter: row r is exposed (r - (h - 1) / 2) * line_time after the centre.
// Per-tile culling (16 x 16 pixels) restricts the box tests to the boxes whose projection
// touches the tile.
//
// Thread-safety: thread-bound (owns scratch buffers).

#include <cstdint>
#include <vector>

#include "core/image.h"
#include "sim/path.h"
#include "sim/scene.h"

namespace lumaslam::sim {

struct Intrinsics {
  double fx = 0, fy = 0, cx = 0, cy = 0;
  int width = 0, height = 0;
};

struct RenderSettings {
  bool motion_blur = false;
  int max_blur_samples = 8;
  double line_time_s = 0.0;  // rolling shutter; 0: global shutter
  bool edge_supersampling = true;
};

class Renderer {
 public:
  Renderer(const Scene& scene, const Intrinsics& k, const RenderSettings& settings);

  // Radiance of the frame whose exposure [t - e/2, t + e/2] is centred at t, into `out`
  // (resized to the image size). Returns the number of sub-frames used.
  int render(const CameraPath& path, double t, double exposure_s, ImageF32& out);

  // The first surface hit through pixel (u, v) (fractional) at a pose: the scene point the pixel
  // sees, in world coordinates. For geometry tests.
  [[nodiscard]] Eigen::Vector3d pointAt(const SE3d& T_world_cam, double u, double v) const;

 private:
  void computeTileMasks(const SE3d& a, const SE3d& b);
  // One sub-frame into acc (added with weight w), pixel offset (jx, jy).
  // fixed_pose null: the per-row poses of a rolling shutter (row_poses_).
  void pass(const SE3d* fixed_pose, float jx, float jy, float w, bool record_regions,
            ImageF32& acc);
  float shadePixel(const SE3d& pose, float u, float v, std::uint64_t mask, int* region) const;

  const Scene& scene_;
  Intrinsics k_;
  RenderSettings settings_;
  int tiles_x_ = 0;
  int tiles_y_ = 0;
  std::vector<std::uint64_t> tile_masks_;
  std::vector<int> regions_;
  std::vector<SE3d> row_poses_;
};

}  // namespace lumaslam::sim
