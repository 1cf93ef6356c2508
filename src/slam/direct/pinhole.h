#pragma once
// Pinhole intrinsics of the rectified frames the direct part works on, and their value at a
// pyramid level. Level l is the 2x2 box mean of level l-1 (core/pyramid.h), so pixel centres map
// as x_l = (x_0 + 0.5) / 2^l - 0.5: f scales by 2^-l and c moves with the half-pixel shift.
//
// Thread-safety: a value.

#include <Eigen/Core>

namespace lumaslam::direct {

struct Pinhole {
  double fx = 0.0;
  double fy = 0.0;
  double cx = 0.0;
  double cy = 0.0;

  [[nodiscard]] Pinhole atLevel(int level) const {
    const double s = 1.0 / static_cast<double>(1 << level);
    return {fx * s, fy * s, (cx + 0.5) * s - 0.5, (cy + 0.5) * s - 0.5};
  }
  // Level-0 pixel -> level-l pixel (the same mapping for coordinates).
  [[nodiscard]] static double toLevel(double x0, int level) {
    return (x0 + 0.5) / static_cast<double>(1 << level) - 0.5;
  }
  // Bearing (x, y, 1) of pixel (u, v).
  [[nodiscard]] Eigen::Vector3d unproject(double u, double v) const {
    return {(u - cx) / fx, (v - cy) / fy, 1.0};
  }
};

}  // namespace lumaslam::direct
