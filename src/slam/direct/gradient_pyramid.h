#pragma once
// Intensity and its gradient at every pixel of every pyramid level, interleaved (one 12-byte
// texel), the form the direct residuals sample: one bilinear lookup gives I, dI/dx and dI/dy.
// Gradients are central differences (zero on the one-pixel border). Built once per frame into
// buffers allocated by allocate().
//
// Thread-safety: thread-bound while build() runs; read-only afterwards.

#include <array>

#include "core/image.h"
#include "core/pyramid.h"

namespace lumaslam::direct {

struct Texel {
  float i = 0.0F;
  float dx = 0.0F;
  float dy = 0.0F;
};

// DSO's gradient-dependent residual weight c^2 / (c^2 + |grad I|^2) (c2 = c^2): sharp edges are
// the least reliable under blur and sub-pixel error.
inline float gradientWeight(const Texel& t, float c2) {
  return c2 / (c2 + t.dx * t.dx + t.dy * t.dy);
}

// Bilinear interpolation of a texel image at (x, y); the caller keeps (x, y) inside
// [0, w - 1) x [0, h - 1).
inline Texel sampleBilinear(const ImageView<const Texel>& img, float x, float y) {
  const int ix = static_cast<int>(x);
  const int iy = static_cast<int>(y);
  const float fx = x - static_cast<float>(ix);
  const float fy = y - static_cast<float>(iy);
  const Texel* r0 = img.row(iy) + ix;
  const Texel* r1 = r0 + img.stride();
  const float w00 = (1.0F - fx) * (1.0F - fy);
  const float w10 = fx * (1.0F - fy);
  const float w01 = (1.0F - fx) * fy;
  const float w11 = fx * fy;
  return {w00 * r0[0].i + w10 * r0[1].i + w01 * r1[0].i + w11 * r1[1].i,
          w00 * r0[0].dx + w10 * r0[1].dx + w01 * r1[0].dx + w11 * r1[1].dx,
          w00 * r0[0].dy + w10 * r0[1].dy + w01 * r1[0].dy + w11 * r1[1].dy};
}

class GradientPyramid {
 public:
  static constexpr int kMaxLevels = ImagePyramid<float>::kMaxLevels;

  // Allocates `levels` levels sized like an ImagePyramid of the same base (start-up).
  void allocate(int width, int height, int levels);
  // From the pyramid's levels (same sizes as allocated; at most levels() of them are used).
  void build(const PyramidF32& pyramid);
  // The texels of `other` (allocated with the same sizes), without allocating.
  void copyFrom(const GradientPyramid& other);

  [[nodiscard]] int levels() const { return levels_; }
  [[nodiscard]] ImageView<const Texel> level(int l) const { return texels_[l].view(); }

 private:
  std::array<Image<Texel>, kMaxLevels> texels_;
  int levels_ = 0;
};

}  // namespace lumaslam::direct
