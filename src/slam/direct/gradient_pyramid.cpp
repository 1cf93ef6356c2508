#include "slam/direct/gradient_pyramid.h"

#include <algorithm>

namespace lumaslam::direct {

void GradientPyramid::allocate(int width, int height, int levels) {
  PyramidF32 shape;
  shape.allocate(width, height, levels);
  levels_ = shape.levels();
  for (int l = 0; l < levels_; ++l) {
    texels_[l].resize(shape.level(l).width(), shape.level(l).height());
  }
}

void GradientPyramid::build(const PyramidF32& pyramid) {
  const int n = std::min(levels_, pyramid.levels());
  for (int l = 0; l < n; ++l) {
    const ImageView<const float> src = pyramid.level(l);
    const ImageView<Texel> dst = texels_[l].view();
    const int w = dst.width();
    const int h = dst.height();
    for (int y = 0; y < h; ++y) {
      const float* r = src.row(y);
      Texel* out = dst.row(y);
      if (y == 0 || y == h - 1) {
        for (int x = 0; x < w; ++x) {
          out[x] = {r[x], 0.0F, 0.0F};
        }
        continue;
      }
      const float* up = src.row(y - 1);
      const float* down = src.row(y + 1);
      out[0] = {r[0], 0.0F, 0.0F};
      for (int x = 1; x < w - 1; ++x) {
        out[x] = {r[x], 0.5F * (r[x + 1] - r[x - 1]), 0.5F * (down[x] - up[x])};
      }
      out[w - 1] = {r[w - 1], 0.0F, 0.0F};
    }
  }
}

void GradientPyramid::copyFrom(const GradientPyramid& other) {
  for (int l = 0; l < std::min(levels_, other.levels_); ++l) {
    copyPixels(other.texels_[l].view(), texels_[l].view());
  }
}

}  // namespace lumaslam::direct
