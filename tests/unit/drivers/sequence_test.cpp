// The 32 -> 64-bit frame sequence of drivers/common/sequence.h: steady counting, gaps, the
// 32-bit wrap, and the loss estimate after a reopen (by nominal rate and by observed interval).
#include "common/sequence.h"

#include <cstdint>

#include <gtest/gtest.h>

namespace lumaslam::drivers {
namespace {

constexpr std::int64_t kPeriod = 40'000'000;  // 25 fps

TEST(SequenceTracker, StartsAtTheDriversValueAndCountsGapsByDelta) {
  SequenceTracker t(25.0);
  EXPECT_EQ(t.next(7, 0).sequence, 7U);
  const auto a = t.next(8, kPeriod);
  EXPECT_EQ(a.sequence, 8U);
  EXPECT_FALSE(a.gap);
  const auto b = t.next(11, 4 * kPeriod);
  EXPECT_EQ(b.sequence, 11U);
  EXPECT_TRUE(b.gap);
  EXPECT_EQ(b.lost, 2U);
  // A repeated value still advances (never two frames with one sequence).
  const auto c = t.next(11, 5 * kPeriod);
  EXPECT_EQ(c.sequence, 12U);
  EXPECT_FALSE(c.gap);
}

TEST(SequenceTracker, TheThirtyTwoBitWrapIsNotAGap) {
  SequenceTracker t;
  EXPECT_EQ(t.next(0xFFFFFFFEU, 0).sequence, 0xFFFFFFFEULL);
  EXPECT_EQ(t.next(0xFFFFFFFFU, kPeriod).sequence, 0xFFFFFFFFULL);
  const auto w = t.next(0U, 2 * kPeriod);
  EXPECT_EQ(w.sequence, 0x100000000ULL);
  EXPECT_FALSE(w.gap);
  const auto g = t.next(3U, 5 * kPeriod);
  EXPECT_EQ(g.sequence, 0x100000003ULL);
  EXPECT_EQ(g.lost, 2U);
}

TEST(SequenceTracker, AfterAReopenTheLossComesFromTheTimeGapAtTheNominalRate) {
  SequenceTracker t(25.0);
  (void)t.next(100, 0);
  (void)t.next(101, kPeriod);
  t.resync();
  // The reopened driver starts again at 0, 2 s (50 periods) after the last frame: 49 lost.
  const auto r = t.next(0, kPeriod + 50 * kPeriod);
  EXPECT_TRUE(r.gap);
  EXPECT_EQ(r.lost, 49U);
  EXPECT_EQ(r.sequence, 101U + 50U);
  // And counting goes on by delta from the new driver value.
  const auto n = t.next(1, 52 * kPeriod);
  EXPECT_EQ(n.sequence, 152U);
  EXPECT_FALSE(n.gap);
}

TEST(SequenceTracker, WithoutANominalRateTheLastObservedIntervalIsThePeriod) {
  SequenceTracker t;  // fps unknown
  (void)t.next(5, 0);
  (void)t.next(6, 20'000'000);  // 50 fps observed
  t.resync();
  const auto r = t.next(0, 20'000'000 + 10 * 20'000'000);
  EXPECT_EQ(r.lost, 9U);
  EXPECT_EQ(r.sequence, 6U + 10U);
}

TEST(SequenceTracker, AReopenWithNoKnownPeriodIsStillAFlaggedGapOfUnknownSize) {
  SequenceTracker t;
  (void)t.next(5, 0);
  t.resync();
  const auto r = t.next(0, 1'000'000'000);
  EXPECT_TRUE(r.gap);
  EXPECT_EQ(r.lost, 0U);
  EXPECT_EQ(r.sequence, 6U);
}

}  // namespace
}  // namespace lumaslam::drivers
