#pragma once
// Image pyramid with all levels allocated once (allocate()), rebuilt per frame without
// allocation (build()). Level 0 is the full-resolution image; level l+1 is the 2x2 box mean
// of level l (odd trailing rows/columns are dropped, as DSO does: the level size is w/2, h/2).
//
// Thread-safety: thread-bound while build() runs; read-only afterwards.

#include <algorithm>
#include <array>
#include <cassert>
#include <type_traits>

#include "core/image.h"

namespace lumaslam {

template <typename T>
class ImagePyramid {
 public:
  static constexpr int kMaxLevels = 8;

  // Allocates `levels` levels for a width x height base. The number of levels is clamped so
  // that the coarsest level stays at least 8 pixels on its shorter side.
  void allocate(int width, int height, int levels) {
    levels = std::clamp(levels, 1, kMaxLevels);
    num_levels_ = 0;
    int w = width;
    int h = height;
    for (int l = 0; l < levels; ++l) {
      if (l > 0 && (w / 2 < 8 || h / 2 < 8)) {
        break;
      }
      if (l > 0) {
        w /= 2;
        h /= 2;
      }
      levels_[l].resize(w, h);
      ++num_levels_;
    }
  }

  // Copies src into level 0 and builds every coarser level. src must match level 0's size.
  void build(ImageView<const T> src) {
    assert(num_levels_ > 0 && src.width() == levels_[0].width() &&
           src.height() == levels_[0].height());
    ImageView<T> l0 = levels_[0].view();
    for (int y = 0; y < src.height(); ++y) {
      std::copy(src.row(y), src.row(y) + src.width(), l0.row(y));
    }
    buildFromLevel0();
  }

  // Builds the coarser levels from what is already in level 0 (when a stage wrote level 0
  // in place, e.g. the photometric rectification).
  void buildFromLevel0() {
    for (int l = 1; l < num_levels_; ++l) {
      downsample(levels_[l - 1].view(), levels_[l].view());
    }
  }

  // dst = the 2x2 box mean of src (dst no larger than half of src; integers rounded to
  // nearest). One pyramid step, for callers that need a single halved image.
  static void downsample(ImageView<const T> src, ImageView<T> dst) {
    assert(2 * dst.width() <= src.width() && 2 * dst.height() <= src.height());
    for (int y = 0; y < dst.height(); ++y) {
      const T* r0 = src.row(2 * y);
      const T* r1 = src.row(2 * y + 1);
      T* out = dst.row(y);
      for (int x = 0; x < dst.width(); ++x) {
        const int sx = 2 * x;
        if constexpr (std::is_integral_v<T>) {
          // Round to nearest: truncation would darken every level by ~3/8 of a grey level.
          out[x] = static_cast<T>((r0[sx] + r0[sx + 1] + r1[sx] + r1[sx + 1] + 2) / 4);
        } else {
          out[x] = static_cast<T>((r0[sx] + r0[sx + 1] + r1[sx] + r1[sx + 1]) * 0.25F);
        }
      }
    }
  }

  [[nodiscard]] int levels() const { return num_levels_; }
  [[nodiscard]] ImageView<T> level(int l) {
    assert(l >= 0 && l < num_levels_);
    return levels_[l].view();
  }
  [[nodiscard]] ImageView<const T> level(int l) const {
    assert(l >= 0 && l < num_levels_);
    return levels_[l].view();
  }

 private:
  std::array<Image<T>, kMaxLevels> levels_;
  int num_levels_ = 0;
};

using PyramidF32 = ImagePyramid<float>;

}  // namespace lumaslam
