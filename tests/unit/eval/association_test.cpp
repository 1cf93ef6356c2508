#include "eval/association.h"

#include <algorithm>
#include <cstdint>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "test_util.h"

namespace lumaslam::eval {
namespace {

constexpr std::int64_t kMs = 1'000'000;

std::vector<std::int64_t> frames(int n, std::int64_t dt_ns, std::int64_t t0 = 0) {
  std::vector<std::int64_t> t;
  t.reserve(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    t.push_back(t0 + i * dt_ns);
  }
  return t;
}

TEST(Associate, IdenticalStampsPairOneToOne) {
  const auto t = frames(50, 33 * kMs);
  const auto pairs = associateStamps(t, t, 1 * kMs);
  ASSERT_EQ(pairs.size(), t.size());
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    EXPECT_EQ(pairs[i].gt, i);
    EXPECT_EQ(pairs[i].est, i);
  }
}

TEST(Associate, JitteredStampsWithinTolerancePairWithTheirFrame) {
  const auto gt = frames(200, 33 * kMs);
  std::mt19937 rng(7);
  std::uniform_int_distribution<std::int64_t> jitter(-4 * kMs, 4 * kMs);
  std::vector<std::int64_t> est;
  est.reserve(gt.size());
  for (const auto t : gt) {
    est.push_back(t + jitter(rng));
  }
  const auto pairs = associateStamps(gt, est, 5 * kMs);
  ASSERT_EQ(pairs.size(), gt.size());
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    EXPECT_EQ(pairs[i].gt, i);
    EXPECT_EQ(pairs[i].est, i);
  }
  // A tolerance below the jitter loses exactly the frames whose jitter is too large.
  std::size_t expected = 0;
  for (std::size_t i = 0; i < gt.size(); ++i) {
    expected += std::abs(est[i] - gt[i]) < 2 * kMs ? 1 : 0;
  }
  EXPECT_EQ(associateStamps(gt, est, 2 * kMs).size(), expected);
  EXPECT_LT(expected, gt.size());
}

TEST(Associate, MissingEstimateFramesAreSkipped) {
  const auto gt = frames(100, 40 * kMs);
  std::vector<std::int64_t> est;
  std::vector<std::size_t> kept;
  for (std::size_t i = 0; i < gt.size(); ++i) {
    if (i % 7 != 3 && !(i >= 40 && i < 55)) {  // scattered drops and one 15-frame loss
      est.push_back(gt[i] + 1 * kMs);
      kept.push_back(i);
    }
  }
  const auto pairs = associateStamps(gt, est, 10 * kMs);
  ASSERT_EQ(pairs.size(), kept.size());
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    EXPECT_EQ(pairs[k].gt, kept[k]);
    EXPECT_EQ(pairs[k].est, k);
  }
}

TEST(Associate, EachStampIsUsedOnceAndTheClosestCandidateWins) {
  // Two estimate stamps near the same GT stamp (a duplicate): only the closer one pairs with it;
  // the other may take a neighbour only if that is within the tolerance.
  const std::vector<std::int64_t> gt = {0, 100 * kMs, 200 * kMs};
  const std::vector<std::int64_t> est = {99 * kMs, 102 * kMs};
  auto pairs = associateStamps(gt, est, 5 * kMs);
  ASSERT_EQ(pairs.size(), 1U);
  EXPECT_EQ(pairs[0].gt, 1U);
  EXPECT_EQ(pairs[0].est, 0U);

  pairs = associateStamps(gt, est, 150 * kMs);  // now 102 ms may take 200 ms (98 ms away)
  ASSERT_EQ(pairs.size(), 2U);
  EXPECT_EQ(pairs[0].gt, 1U);
  EXPECT_EQ(pairs[0].est, 0U);
  EXPECT_EQ(pairs[1].gt, 2U);
  EXPECT_EQ(pairs[1].est, 1U);
}

TEST(Associate, GreedyOrderIsByDifferenceNotBySequence) {
  // associate.py: (0,4) and (10,6) differ by 4, (0,6) and (10,4) by 6: the greedy pass takes
  // the two 4s, although walking in order and taking the nearest free stamp would also work here.
  const std::vector<std::int64_t> gt = {0, 10 * kMs};
  const std::vector<std::int64_t> est = {4 * kMs, 6 * kMs};
  const auto pairs = associateStamps(gt, est, 20 * kMs);
  ASSERT_EQ(pairs.size(), 2U);
  EXPECT_EQ(pairs[0].est, 0U);
  EXPECT_EQ(pairs[1].est, 1U);

  // An equal difference goes to the earlier GT stamp (Python's tuple order).
  const std::vector<std::int64_t> one = {5 * kMs};
  const auto tie = associateStamps(gt, one, 20 * kMs);
  ASSERT_EQ(tie.size(), 1U);
  EXPECT_EQ(tie[0].gt, 0U);
}

TEST(Associate, ToleranceIsStrictAndResultSortedByTime) {
  const std::vector<std::int64_t> gt = {0, 10 * kMs, 20 * kMs};
  const std::vector<std::int64_t> at_limit = {3 * kMs, 13 * kMs, 23 * kMs};
  EXPECT_TRUE(associateStamps(gt, at_limit, 3 * kMs).empty());  // |dt| == max_dt: no pair
  const auto pairs = associateStamps(gt, at_limit, 3 * kMs + 1);
  ASSERT_EQ(pairs.size(), 3U);
  EXPECT_TRUE(std::is_sorted(pairs.begin(), pairs.end(),
                             [](const IndexPair& a, const IndexPair& b) { return a.gt < b.gt; }));
  EXPECT_TRUE(associateStamps(gt, at_limit, 0).empty());
  EXPECT_TRUE(associateStamps({}, at_limit, kMs).empty());
}

TEST(Associate, MatchesAllPairsGreedyOnRandomInput) {
  // The windowed implementation against the literal all-pairs algorithm of associate.py.
  std::mt19937 rng(3);
  std::uniform_int_distribution<std::int64_t> step(1, 30);
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<std::int64_t> a;
    std::vector<std::int64_t> b;
    std::int64_t ta = 0;
    std::int64_t tb = 5;
    for (int i = 0; i < 60; ++i) {
      a.push_back(ta += step(rng));
      b.push_back(tb += step(rng));
    }
    const std::int64_t max_dt = 12;
    struct C {
      std::int64_t d;
      std::int64_t ta;
      std::int64_t tb;
      std::size_t i;
      std::size_t j;
    };
    std::vector<C> all;
    for (std::size_t i = 0; i < a.size(); ++i) {
      for (std::size_t j = 0; j < b.size(); ++j) {
        if (std::abs(a[i] - b[j]) < max_dt) {
          all.push_back({std::abs(a[i] - b[j]), a[i], b[j], i, j});
        }
      }
    }
    std::sort(all.begin(), all.end(), [](const C& x, const C& y) {
      return std::tie(x.d, x.ta, x.tb) < std::tie(y.d, y.ta, y.tb);
    });
    std::vector<bool> ua(a.size());
    std::vector<bool> ub(b.size());
    std::vector<std::pair<std::size_t, std::size_t>> expected;
    for (const C& c : all) {
      if (!ua[c.i] && !ub[c.j]) {
        ua[c.i] = ub[c.j] = true;
        expected.emplace_back(c.i, c.j);
      }
    }
    std::sort(expected.begin(), expected.end());
    const auto got = associateStamps(a, b, max_dt);
    ASSERT_EQ(got.size(), expected.size()) << trial;
    for (std::size_t k = 0; k < got.size(); ++k) {
      EXPECT_EQ(got[k].gt, expected[k].first);
      EXPECT_EQ(got[k].est, expected[k].second);
    }
  }
}

TEST(Associate, TrajectoriesPairByStamp) {
  const io::Trajectory gt = test::smoothTrajectory(30);
  io::Trajectory est;
  for (std::size_t i = 0; i < gt.size(); i += 2) {
    est.push_back(gt[i]);
  }
  const auto pairs = associate(gt, est, kMs);
  ASSERT_EQ(pairs.size(), est.size());
  EXPECT_EQ(pairs[3].gt, 6U);
  EXPECT_EQ(pairs[3].est, 3U);
}

TEST(ClosestIndex, FindsTheClosestElement) {
  const std::vector<std::int64_t> v = {0, 10, 20, 30, 40};
  EXPECT_EQ(closestIndex<std::int64_t>(v, -100), 0U);
  EXPECT_EQ(closestIndex<std::int64_t>(v, 0), 0U);
  EXPECT_EQ(closestIndex<std::int64_t>(v, 14), 1U);
  EXPECT_EQ(closestIndex<std::int64_t>(v, 16), 2U);
  EXPECT_EQ(closestIndex<std::int64_t>(v, 30), 3U);
  EXPECT_EQ(closestIndex<std::int64_t>(v, 1000), 4U);
  EXPECT_EQ(closestIndex<std::int64_t>({}, 5), 0U);
}

TEST(ClosestIndex, TiesGoToTheFirstElementTheBisectionVisits) {
  // find_closest_index visits 20 (middle of 5), then 0..10; 15 is 5 from both 10 and 20, and
  // 20 was visited first, so the script returns index 2; for 25, 20 (visited first) wins again.
  const std::vector<std::int64_t> v = {0, 10, 20, 30, 40};
  EXPECT_EQ(closestIndex<std::int64_t>(v, 15), 2U);
  EXPECT_EQ(closestIndex<std::int64_t>(v, 25), 2U);
  const std::vector<double> d = {0.0, 1.0};
  // Index 1 is visited first but only ties with the initial best (index 0), which is kept.
  EXPECT_EQ(closestIndex<double>(d, 0.5), 0U);
}

TEST(ClosestIndex, AgreesWithBruteForceOnRandomLists) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0.0, 100.0);
  for (int trial = 0; trial < 200; ++trial) {
    std::vector<double> v(1 + trial % 17);
    for (auto& x : v) {
      x = u(rng);
    }
    std::sort(v.begin(), v.end());
    const double q = u(rng) * 1.2 - 10.0;
    double best = 1e300;
    for (const double x : v) {
      best = std::min(best, std::abs(x - q));
    }
    const std::size_t k = closestIndex<double>(v, q);
    EXPECT_DOUBLE_EQ(std::abs(v[k] - q), best);
  }
}

}  // namespace
}  // namespace lumaslam::eval
