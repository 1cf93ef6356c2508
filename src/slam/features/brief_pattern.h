#pragma once
// The rBRIEF test pattern: 256 point pairs inside a disc, and its steered copies.
//
// Our own pattern (not ORB's learned bit_pattern_31 table): both points of each pair are drawn
// from an isotropic Gaussian (sigma = patch diameter / 5, i.e. BRIEF's "G II" layout) and
// redrawn until they fall inside the disc, with a fixed-seed SplitMix64 generator, so the
// pattern — and therefore every descriptor — is identical on every target and standard library.
// Points are clipped to a disc rather than a square so that rotating them keeps them inside the
// same disc: the extractor's border margin covers every orientation.
//
// Steering: orientation is quantised to kAngleBins bins of 12 degrees; for each bin the pattern
// is rotated once and rounded to integer pixel offsets at construction.
//
// Thread-safety: immutable after construction; const methods may be called concurrently.

#include <array>
#include <cstddef>
#include <cstdint>

namespace lumaslam::features {

class BriefPattern {
 public:
  static constexpr int kBits = 256;
  static constexpr int kAngleBins = 30;  // 12 degrees each
  static constexpr int kRadius = 15;     // disc the (rotated) points stay in
  static constexpr std::uint64_t kDefaultSeed = 0x6C756D61736C616DULL;  // "lumaslam"

  struct Offset {
    std::int8_t dx = 0;
    std::int8_t dy = 0;
  };
  // Pair i is points [2i] and [2i+1]; bit i = I(p) < I(q).
  static constexpr std::size_t kPoints = 512;  // 2 * kBits
  using Table = std::array<Offset, kPoints>;

  explicit BriefPattern(std::uint64_t seed = kDefaultSeed);

  // Unrotated pattern (bin 0) and the copy steered for `bin`.
  [[nodiscard]] const Table& base() const { return steered_[0]; }
  [[nodiscard]] const Table& steered(int bin) const { return steered_[bin]; }
  // The bin of an angle in radians (any range): round(angle / 12 deg) modulo kAngleBins.
  [[nodiscard]] static int binOf(float angle);
  // Unrounded base coordinates (for tests of the sampling distribution).
  [[nodiscard]] const std::array<float, 2 * kPoints>& continuous() const { return continuous_; }

 private:
  std::array<float, 2 * kPoints> continuous_{};  // x0 y0 x1 y1 per pair
  std::array<Table, kAngleBins> steered_{};
};

}  // namespace lumaslam::features
