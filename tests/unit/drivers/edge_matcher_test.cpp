// drivers/gpio/edge_matcher: GPIO edges matched to frames by time and sequence, with every way a
// match can fail counted (the strobe/trigger statistics of stats.json).
#include "gpio/edge_matcher.h"

#include <cstdint>
#include <random>

#include <gtest/gtest.h>

namespace lumaslam::drivers::gpio {
namespace {

constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kPeriod = 33 * kMs;
constexpr std::int64_t kOffset = 12 * kMs;  // the driver stamps frames 12 ms after the edge

MatchConfig config(std::uint32_t capacity = 64) {
  MatchConfig c;
  c.offset_ns = kOffset;
  c.window_ns = 4 * kMs;
  c.capacity = capacity;
  return c;
}

TEST(EdgeMatcher, EveryFrameFindsItsEdgeUnderJitterInsideTheWindow) {
  EdgeMatcher m(config());
  std::mt19937 rng(7);
  std::uniform_int_distribution<std::int64_t> jitter(-3 * kMs, 3 * kMs);
  std::int64_t max_abs = 0;
  for (std::uint64_t k = 0; k < 200; ++k) {
    const std::int64_t edge = 1000 * kMs + static_cast<std::int64_t>(k) * kPeriod;
    m.addEdge(edge);
    const std::int64_t j = jitter(rng);
    max_abs = std::max(max_abs, std::abs(j));
    EXPECT_EQ(m.matchFrame(k + 5, edge + kOffset + j), edge) << "frame " << k;
  }
  m.finish();
  const MatchCounters& c = m.counters();
  EXPECT_EQ(c.matched, 200U);
  EXPECT_EQ(c.unmatched_frames, 0U);
  EXPECT_EQ(c.unmatched_edges, 0U);
  EXPECT_EQ(c.sequence_slips, 0U);
  EXPECT_EQ(c.max_abs_residual_ns, max_abs);
  EXPECT_LT(std::abs(c.mean_residual_ns), 0.5 * kMs);
}

TEST(EdgeMatcher, EdgesMayArriveAfterTheirFrameIsStampedButBeforeItIsMatched) {
  // A strobe at exposure start precedes the frame; with a negative offset (edge after the
  // stamp) the edge must still be pending when the frame is matched: both orders work as long
  // as the edge was added first.
  MatchConfig c = config();
  c.offset_ns = -5 * kMs;
  EdgeMatcher m(c);
  m.addEdge(105 * kMs);
  EXPECT_EQ(m.matchFrame(0, 100 * kMs), 105 * kMs);
}

TEST(EdgeMatcher, AMissingEdgeLeavesOneFrameUnmatchedAndIsOneSlip) {
  EdgeMatcher m(config());
  for (std::uint64_t k = 0; k < 20; ++k) {
    const std::int64_t edge = static_cast<std::int64_t>(k) * kPeriod;
    if (k != 7) {
      m.addEdge(edge);
    }
    const std::int64_t got = m.matchFrame(k, edge + kOffset);
    EXPECT_EQ(got, k == 7 ? -1 : edge) << "frame " << k;
  }
  m.finish();
  EXPECT_EQ(m.counters().matched, 19U);
  EXPECT_EQ(m.counters().unmatched_frames, 1U);
  EXPECT_EQ(m.counters().unmatched_edges, 0U);
  EXPECT_EQ(m.counters().sequence_slips, 1U);
}

TEST(EdgeMatcher, ASpuriousEdgeBetweenFramesIsUnmatchedAndOneSlip) {
  EdgeMatcher m(config());
  for (std::uint64_t k = 0; k < 20; ++k) {
    const std::int64_t edge = static_cast<std::int64_t>(k) * kPeriod;
    m.addEdge(edge);
    if (k == 10) {
      m.addEdge(edge + kPeriod / 2);  // glitch half a period later
    }
    EXPECT_EQ(m.matchFrame(k, edge + kOffset), edge) << "frame " << k;
  }
  m.finish();
  EXPECT_EQ(m.counters().matched, 20U);
  EXPECT_EQ(m.counters().unmatched_edges, 1U);
  EXPECT_EQ(m.counters().sequence_slips, 1U);
}

TEST(EdgeMatcher, AFrameTheDriverLostLeavesItsEdgeUnmatchedWithoutASlip) {
  EdgeMatcher m(config());
  for (std::uint64_t k = 0; k < 20; ++k) {
    const std::int64_t edge = static_cast<std::int64_t>(k) * kPeriod;
    m.addEdge(edge);
    if (k == 4 || k == 5) {
      continue;  // the driver dropped frames 4 and 5: sequence 6 follows 3
    }
    EXPECT_EQ(m.matchFrame(k, edge + kOffset), edge) << "frame " << k;
  }
  m.finish();
  EXPECT_EQ(m.counters().matched, 18U);
  EXPECT_EQ(m.counters().unmatched_edges, 2U);
  EXPECT_EQ(m.counters().unmatched_frames, 0U);
  EXPECT_EQ(m.counters().sequence_slips, 0U);
}

TEST(EdgeMatcher, TheNearerOfTwoEdgesInTheWindowWinsAndTheWindowIsInclusive) {
  EdgeMatcher m(config());
  m.addEdge(97 * kMs);   // 3 ms early
  m.addEdge(101 * kMs);  // 1 ms late: nearer
  EXPECT_EQ(m.matchFrame(0, 100 * kMs + kOffset), 101 * kMs);
  EXPECT_EQ(m.counters().unmatched_edges, 1U);

  m.addEdge(200 * kMs - 4 * kMs);  // exactly at the window's edge
  EXPECT_EQ(m.matchFrame(1, 200 * kMs + kOffset), 196 * kMs);
  m.addEdge(300 * kMs + 4 * kMs + 1);  // 1 ns outside
  EXPECT_EQ(m.matchFrame(2, 300 * kMs + kOffset), -1);
  EXPECT_EQ(m.pending(), 1U);  // later than the window: could still be a later frame's
  m.finish();
  EXPECT_EQ(m.counters().unmatched_edges, 2U);
  EXPECT_EQ(m.counters().unmatched_frames, 1U);
}

TEST(EdgeMatcher, AFullRingDropsTheOldestEdgeAndCountsIt) {
  EdgeMatcher m(config(4));
  for (int k = 0; k < 10; ++k) {
    m.addEdge(k * kPeriod);
  }
  EXPECT_EQ(m.pending(), 4U);
  EXPECT_EQ(m.counters().overflow, 6U);
  EXPECT_EQ(m.counters().unmatched_edges, 6U);
  // The newest four are still matchable.
  EXPECT_EQ(m.matchFrame(9, 9 * kPeriod + kOffset), 9 * kPeriod);
  EXPECT_EQ(m.counters().unmatched_edges, 9U);  // 6, 7, 8 were older than frame 9's window
  m.finish();
  EXPECT_EQ(m.counters().edges, 10U);
  EXPECT_EQ(m.counters().matched + m.counters().unmatched_edges, m.counters().edges);
}

TEST(EdgeMatcher, AMatchHandsBackTheWidthOfItsOwnPulseAcrossALostEdge) {
  // An exposure plan of three widths; the edge of frame 3 is lost: frame 4 must still get the
  // width of its own pulse (pulse 4), not the next one in arrival order.
  EdgeMatcher m(config());
  const std::int64_t plan[3] = {2 * kMs, 5 * kMs, 10 * kMs};
  for (std::uint64_t k = 0; k < 9; ++k) {
    const std::int64_t edge = 500 * kMs + static_cast<std::int64_t>(k) * kPeriod;
    if (k != 3) {
      m.addEdge(edge, plan[k % 3]);
    }
    std::int64_t width = -1;
    const std::int64_t t = m.matchFrame(k, edge + kOffset, &width);
    if (k == 3) {
      EXPECT_EQ(t, -1);
      EXPECT_EQ(width, -1) << "an unmatched frame must not get a width";
    } else {
      EXPECT_EQ(t, edge) << "frame " << k;
      EXPECT_EQ(width, plan[k % 3]) << "frame " << k;
    }
  }
}

}  // namespace
}  // namespace lumaslam::drivers::gpio
