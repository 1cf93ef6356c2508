#pragma once
// The ORB feature record shared by the front end's consumers: the online photometric calibration
// (correspondences by track id, DESIGN.md §4) and, later, the indirect half of H-SLAM (map
// points carry the same descriptor, "descriptor sharing", DESIGN.md §5).
//
// Coordinates follow the project's pixel convention (pixel (0,0) is the centre of the top-left
// pixel) and are always given at level 0, whatever pyramid level the corner was found on; the
// level and its scale are kept for search windows and scale checks.
//
// Thread-safety: plain values, reentrant.

#include <array>
#include <bit>
#include <cstdint>

namespace lumaslam::features {

// 256-bit rBRIEF descriptor: bit i (word i / 64, bit i % 64) is test i of the pattern.
using Descriptor = std::array<std::uint64_t, 4>;

inline int hammingDistance(const Descriptor& a, const Descriptor& b) {
  return std::popcount(a[0] ^ b[0]) + std::popcount(a[1] ^ b[1]) + std::popcount(a[2] ^ b[2]) +
         std::popcount(a[3] ^ b[3]);
}

struct Feature {
  float x = 0.0F;  // level-0 pixel coordinates
  float y = 0.0F;
  float angle = 0.0F;     // orientation (intensity centroid), radians in (-pi, pi], image axes
  float response = 0.0F;  // FAST score (summed excess over fast_min_threshold on the circle)
  float scale = 1.0F;     // level-0 pixels per pixel of its level (scale_factor^level)
  std::int32_t level = 0;
  Descriptor descriptor{};
};

// A track's position in one frame (what is handed between pipeline stages).
struct TrackPoint {
  std::uint32_t track_id = 0;
  float x = 0.0F;  // level-0 pixel
  float y = 0.0F;
};

struct Point2f {
  float x = 0.0F;
  float y = 0.0F;
};

}  // namespace lumaslam::features
