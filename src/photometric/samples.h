#pragma once
// The data the photometric estimators consume (DESIGN.md §4): intensity samples of one scene
// point seen in two frames, grouped by frame pair.
//
// A feature correspondence contributes one PixelPair per pixel of a small patch around the
// keypoint (OSPC samples patches, not just the keypoint pixel), all sharing the pair's exposure
// ratio. Pixel values are the raw 8-bit values the camera delivered (0..255, as float so that a
// sub-pixel sample may be interpolated), radii are normalised as in vignette.h (R = 1 at the
// image corner).
//
// Why plain structs in spans: the estimators are pure functions tested on synthetic samples;
// the inline calibrator fills preallocated arrays of these and hands out spans, so neither side
// allocates per frame.
//
// Thread-safety: plain values.

#include <cmath>
#include <cstdint>
#include <limits>
#include <span>

namespace lumaslam::photometric {

struct PixelPair {
  float m1 = 0.0F;  // pixel value in frame 1
  float m2 = 0.0F;  // pixel value of the same scene point in frame 2
  float r1 = 0.0F;  // normalised radius in frame 1
  float r2 = 0.0F;  // normalised radius in frame 2
};

// All samples of one frame pair. k = e1 / e2 (exposure times x analogue gains of the two
// frames) from the metadata, or NaN when at least one of the two exposures is unknown.
struct PairSet {
  std::uint64_t frame1 = 0;  // sequence numbers, for reports
  std::uint64_t frame2 = 0;
  double k = std::numeric_limits<double>::quiet_NaN();
  std::span<const PixelPair> pairs;

  [[nodiscard]] bool hasRatio() const { return std::isfinite(k) && k > 0.0; }
};

}  // namespace lumaslam::photometric
