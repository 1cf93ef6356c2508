#pragma once
// Procedural textures for the simulator, stored as periodic mip-mapped albedo maps.
//
// Anti-aliasing: a renderer picks the mip level from the pixel's footprint on the surface
// (trilinear filtering), so texture detail finer than a pixel is averaged as a lens and pixel
// would average it, instead of aliasing into invented corners and flicker.
//
// Kinds (all periodic, so a surface can repeat them seamlessly):
//   DeadLeaves  occluding discs with a power-law size distribution (r^-3): the classic model of
//               natural-image statistics (scale invariance, sharp edges).
//   Noise       multi-octave value noise (1/f spectrum, soft).
//   Bricks      brick courses with mortar, per-brick albedo, fine noise.
//   Tiles       square floor tiles with grout.
//   Poster      rectangles and text-like bars at high contrast.
//   Plain       nearly textureless paint: constant albedo with a ~1 % low-frequency variation.
//
// Thread-safety: immutable after construction; sample() may be called concurrently.

#include <cmath>
#include <cstdint>
#include <string_view>
#include <vector>

#include "core/image.h"

namespace lumaslam::sim {

enum class TextureKind { DeadLeaves, Noise, Bricks, Tiles, Poster, Plain };

std::string_view textureKindName(TextureKind kind);

class MipTexture {
 public:
  // level0: square, power-of-two size >= 4; treated as periodic.
  explicit MipTexture(ImageF32 level0);

  [[nodiscard]] int size() const { return size_; }
  [[nodiscard]] int levels() const { return static_cast<int>(levels_.size()); }
  // Texel (x, y) of level l as albedo.
  [[nodiscard]] float texel(int l, int x, int y) const {
    const Level& lv = levels_[static_cast<std::size_t>(l)];
    return static_cast<float>(lv.texels[static_cast<std::size_t>(y) * (lv.mask + 1) +
                                        static_cast<std::size_t>(x)]) *
           (1.0F / 65535.0F);
  }

  // Trilinear sample at (u, v) in level-0 texels (texel centres at integers + 0.5),
  // `lod` = log2 of the footprint in level-0 texels (<= 0: bilinear on level 0).
  [[nodiscard]] float sample(float u, float v, float lod) const {
    if (lod <= 0.0F) {
      return bilinear(0, u, v);
    }
    const float max_lod = static_cast<float>(levels_.size() - 1);
    if (lod >= max_lod) {
      return bilinear(static_cast<int>(levels_.size()) - 1, u, v);
    }
    const int l = static_cast<int>(lod);
    const float w = lod - static_cast<float>(l);
    const float a = bilinear(l, u, v);
    const float b = bilinear(l + 1, u, v);
    return a + w * (b - a);
  }

 private:
  [[nodiscard]] float bilinear(int l, float u, float v) const {
    const Level& lv = levels_[static_cast<std::size_t>(l)];
    // Texture coordinates are non-negative in the scene (surface coordinates plus offsets);
    // adding a multiple of the period keeps x, y positive so truncation is floor.
    const float x = u * lv.scale + lv.bias;
    const float y = v * lv.scale + lv.bias;
    const auto ix = static_cast<std::uint32_t>(x);
    const auto iy = static_cast<std::uint32_t>(y);
    const float wx = x - static_cast<float>(ix);
    const float wy = y - static_cast<float>(iy);
    const std::uint32_t mask = lv.mask;
    const std::uint32_t x0 = ix & mask;
    const std::uint32_t y0 = iy & mask;
    const std::uint32_t x1 = (x0 + 1) & mask;
    const std::uint32_t y1 = (y0 + 1) & mask;
    const std::uint32_t stride = mask + 1;
    const std::uint16_t* d = lv.texels.data();
    const auto p00 = static_cast<float>(d[y0 * stride + x0]);
    const auto p01 = static_cast<float>(d[y0 * stride + x1]);
    const auto p10 = static_cast<float>(d[y1 * stride + x0]);
    const auto p11 = static_cast<float>(d[y1 * stride + x1]);
    const float top = p00 + wx * (p01 - p00);
    const float bottom = p10 + wx * (p11 - p10);
    return (top + wy * (bottom - top)) * (1.0F / 65535.0F);
  }

  // Texels are stored as 16-bit albedo (x 65535): half the memory traffic of float, and far
  // finer than any albedo difference the sensor could resolve.
  struct Level {
    std::vector<std::uint16_t> texels;
    std::uint32_t mask = 0;
    float scale = 1.0F;  // level-0 texels -> this level's texels
    float bias = 0.0F;   // -0.5 (texel centres) + 4 periods (keeps coordinates positive)
  };

  int size_ = 0;
  std::vector<Level> levels_;
};

// Albedo map in [0.03, 0.95] of the given kind; deterministic in (kind, size, seed).
// texel_m: the physical texel size the texture is designed for (sets brick and tile sizes).
ImageF32 generateTexture(TextureKind kind, int size, double texel_m, std::uint64_t seed);

}  // namespace lumaslam::sim
