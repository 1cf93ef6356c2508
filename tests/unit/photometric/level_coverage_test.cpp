// The response store's replacement choice (photometric/detail/level_coverage.h): the set whose
// removal loses the least coverage sum_b log(1 + n_b), checked against a brute-force
// recomputation, and the two behaviours it exists for.
#include "photometric/detail/level_coverage.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace lumaslam::photometric::detail {
namespace {

LevelBins sum(const std::vector<LevelBins>& sets) {
  LevelBins t{};
  for (const LevelBins& s : sets) {
    for (std::size_t b = 0; b < kCoverageBins; ++b) {
      t[b] += s[b];
    }
  }
  return t;
}

double coverage(const LevelBins& bins) {
  double c = 0.0;
  for (const std::uint32_t n : bins) {
    c += std::log1p(static_cast<double>(n));
  }
  return c;
}

LevelBins onBins(std::size_t from, std::size_t to, std::uint32_t n) {
  LevelBins b{};
  for (std::size_t i = from; i <= to; ++i) {
    b[i] = n;
  }
  return b;
}

TEST(LevelCoverage, BinsBothValuesOfEveryPairBySixteenLevels) {
  const std::vector<PixelPair> pairs = {
      {0.0F, 255.0F, 0.1F, 0.1F}, {17.0F, 31.9F, 0.2F, 0.2F}, {260.0F, -1.0F, 0.3F, 0.3F}};
  const LevelBins b = levelBins(pairs);
  EXPECT_EQ(b[0], 2U);   // 0 and the out-of-range -1
  EXPECT_EQ(b[1], 2U);   // 17 and 31.9
  EXPECT_EQ(b[15], 2U);  // 255 and the out-of-range 260
  EXPECT_EQ(sum({b})[2], 0U);
}

// A small set that alone reaches the bright levels stays, though it is the oldest and the
// smallest; one of the dark sets, which the others duplicate, goes instead.
TEST(LevelCoverage, KeepsTheOnlySetThatReachesALevelRange) {
  std::vector<LevelBins> sets = {onBins(10, 12, 10), onBins(2, 5, 100), onBins(2, 5, 120),
                                 onBins(2, 6, 90)};
  const std::size_t chosen = leastCoveringSet(sets, sum(sets), 0);
  EXPECT_NE(chosen, 0U);
  EXPECT_NE(chosen, 3U);  // the only one in bin 6
}

// With nothing to choose between, the store is first in, first out.
TEST(LevelCoverage, EqualSetsGoOldestFirst) {
  const std::vector<LevelBins> sets(5, onBins(3, 8, 50));
  for (std::size_t oldest = 0; oldest < sets.size(); ++oldest) {
    EXPECT_EQ(leastCoveringSet(sets, sum(sets), oldest), oldest);
  }
}

// The choice is the minimiser of the coverage lost, recomputed from scratch for every set.
TEST(LevelCoverage, ChoosesTheSetWhoseRemovalLosesTheLeastCoverage) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 200; ++trial) {
    std::vector<LevelBins> sets(1 + rng() % 12);
    for (LevelBins& s : sets) {
      const std::size_t lo = rng() % kCoverageBins;
      const std::size_t hi = lo + rng() % (kCoverageBins - lo);
      for (std::size_t b = lo; b <= hi; ++b) {
        s[b] = static_cast<std::uint32_t>(rng() % 300);
      }
    }
    const LevelBins total = sum(sets);
    const std::size_t oldest = rng() % sets.size();
    const std::size_t chosen = leastCoveringSet(sets, total, oldest);
    ASSERT_LT(chosen, sets.size());
    double best = 1e300;
    for (std::size_t i = 0; i < sets.size(); ++i) {
      std::vector<LevelBins> rest = sets;
      rest.erase(rest.begin() + static_cast<std::ptrdiff_t>(i));
      best = std::min(best, coverage(total) - coverage(sum(rest)));
    }
    std::vector<LevelBins> rest = sets;
    rest.erase(rest.begin() + static_cast<std::ptrdiff_t>(chosen));
    EXPECT_NEAR(coverage(total) - coverage(sum(rest)), best, 1e-9) << "trial " << trial;
  }
}

}  // namespace
}  // namespace lumaslam::photometric::detail
