// The rBRIEF pattern generation and steering (brief_pattern.h).
#include "slam/features/brief_pattern.h"

#include <cmath>
#include <numbers>

namespace lumaslam::features {
namespace {

std::uint64_t splitMix64(std::uint64_t& state) {
  std::uint64_t z = (state += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30U)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27U)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31U);
}

double uniform01(std::uint64_t& state) {
  return static_cast<double>(splitMix64(state) >> 11U) * 0x1.0p-53;
}

// One standard normal value (Box-Muller, cosine branch only: simple and deterministic).
double normal(std::uint64_t& state) {
  const double u1 = 1.0 - uniform01(state);  // (0, 1]
  const double u2 = uniform01(state);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

}  // namespace

BriefPattern::BriefPattern(std::uint64_t seed) {
  std::uint64_t state = seed;
  constexpr double kPatch = 2.0 * kRadius + 1.0;
  constexpr double kSigma = kPatch / 5.0;
  // Leave half a pixel for rounding after rotation: |round(R p)| <= kRadius.
  constexpr double kMaxR = kRadius - 0.5;
  auto draw_point = [&](float& x, float& y) {
    for (;;) {
      const double px = kSigma * normal(state);
      const double py = kSigma * normal(state);
      if (px * px + py * py <= kMaxR * kMaxR) {
        x = static_cast<float>(px);
        y = static_cast<float>(py);
        return;
      }
    }
  };
  for (int i = 0; i < kBits; ++i) {
    auto* c = &continuous_[4 * static_cast<std::size_t>(i)];
    // A pair of two (nearly) identical points would be a constant bit: redraw.
    do {
      draw_point(c[0], c[1]);
      draw_point(c[2], c[3]);
    } while (std::lround(c[0]) == std::lround(c[2]) && std::lround(c[1]) == std::lround(c[3]));
  }
  for (int b = 0; b < kAngleBins; ++b) {
    const double a = 2.0 * std::numbers::pi * b / kAngleBins;
    const double ca = std::cos(a);
    const double sa = std::sin(a);
    auto& table = steered_[static_cast<std::size_t>(b)];
    for (int p = 0; p < 2 * kBits; ++p) {
      const auto x = static_cast<double>(continuous_[2 * static_cast<std::size_t>(p)]);
      const auto y = static_cast<double>(continuous_[2 * static_cast<std::size_t>(p) + 1]);
      // Rotation by +a in image axes (x right, y down), the same sense as the centroid angle.
      table[static_cast<std::size_t>(p)].dx =
          static_cast<std::int8_t>(std::lround(ca * x - sa * y));
      table[static_cast<std::size_t>(p)].dy =
          static_cast<std::int8_t>(std::lround(sa * x + ca * y));
    }
  }
}

int BriefPattern::binOf(float angle) {
  constexpr double kBinWidth = 2.0 * std::numbers::pi / kAngleBins;
  const long b = std::lround(static_cast<double>(angle) / kBinWidth) % kAngleBins;
  return static_cast<int>(b < 0 ? b + kAngleBins : b);
}

}  // namespace lumaslam::features
