#include "photometric/detail/level_coverage.h"

#include <algorithm>
#include <cmath>

namespace lumaslam::photometric::detail {

LevelBins levelBins(std::span<const PixelPair> pairs) {
  LevelBins bins{};
  const auto bin = [](float m) {
    return static_cast<std::size_t>(std::clamp(static_cast<int>(m) / 16, 0, 15));
  };
  for (const PixelPair& p : pairs) {
    ++bins[bin(p.m1)];
    ++bins[bin(p.m2)];
  }
  return bins;
}

std::size_t leastCoveringSet(std::span<const LevelBins> sets, const LevelBins& total,
                             std::size_t oldest) {
  std::size_t best = oldest % sets.size();
  double best_loss = 0.0;
  for (std::size_t i = 0; i < sets.size(); ++i) {
    const std::size_t s = (oldest + i) % sets.size();
    double loss = 0.0;
    for (std::size_t b = 0; b < kCoverageBins; ++b) {
      const std::uint32_t n = sets[s][b];
      if (n > 0) {
        const std::uint32_t left = total[b] >= n ? total[b] - n : 0;
        loss += std::log1p(static_cast<double>(total[b])) - std::log1p(static_cast<double>(left));
      }
    }
    if (i == 0 || loss < best_loss) {
      best = s;
      best_loss = loss;
    }
  }
  return best;
}

}  // namespace lumaslam::photometric::detail
