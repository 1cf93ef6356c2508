#pragma once
// Radial vignette model (DESIGN.md §4, the paper's eq. 1):
//   V(R) = 1 + v1 R^2 + v2 R^4 + v3 R^6,
// with R the distance of a pixel from the image centre ((w - 1) / 2, (h - 1) / 2) divided by the
// distance of a corner pixel centre from it, so R = 1 at the corners and V = 1 at the centre.
// A physical vignette is positive and does not increase with R on [0, 1].
//
// Thread-safety: value types and free functions.

#include "core/image.h"

namespace lumaslam::photometric {

struct VignetteModel {
  double v1 = 0.0;
  double v2 = 0.0;
  double v3 = 0.0;

  [[nodiscard]] double operator()(double r) const {
    const double r2 = r * r;
    return 1.0 + r2 * (v1 + r2 * (v2 + r2 * v3));
  }
  // Positive and non-increasing on [0, 1] (checked on a dense grid and at the corner).
  [[nodiscard]] bool physical() const;
};

// Normalised radius of pixel (x, y) in a width x height image.
class RadiusMap {
 public:
  RadiusMap(int width, int height);
  [[nodiscard]] double operator()(double x, double y) const;

 private:
  double cx_;
  double cy_;
  double inv_corner_;
};

// V at every pixel centre of a width x height image (max 1, at the centre).
ImageF32 vignetteImage(const VignetteModel& v, int width, int height);

}  // namespace lumaslam::photometric
