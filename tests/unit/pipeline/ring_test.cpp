// SpscRing: FIFO order, capacity, drop-oldest accounting, and a two-thread check that every
// value is popped or dropped exactly once (runs under TSan).
#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "pipeline/spsc_ring.h"

namespace lumaslam::pipeline {
namespace {

TEST(SpscRing, CapacityRoundsUpToPowerOfTwo) {
  EXPECT_EQ(SpscRing(0).capacity(), 2U);
  EXPECT_EQ(SpscRing(3).capacity(), 4U);
  EXPECT_EQ(SpscRing(8).capacity(), 8U);
  EXPECT_EQ(SpscRing(9).capacity(), 16U);
}

TEST(SpscRing, FifoOrder) {
  SpscRing ring(8);
  for (SlotIndex i = 0; i < 5; ++i) {
    EXPECT_FALSE(ring.push(i).dropped);
  }
  EXPECT_EQ(ring.sizeApprox(), 5U);
  for (SlotIndex i = 0; i < 5; ++i) {
    SlotIndex v = kInvalidSlot;
    ASSERT_TRUE(ring.tryPop(v));
    EXPECT_EQ(v, i);
  }
  SlotIndex v = kInvalidSlot;
  EXPECT_FALSE(ring.tryPop(v));
  EXPECT_EQ(ring.pushedCount(), 5U);
  EXPECT_EQ(ring.poppedCount(), 5U);
  EXPECT_EQ(ring.droppedCount(), 0U);
}

TEST(SpscRing, FullPushDropsOldestAndHandsItBack) {
  SpscRing ring(4);
  for (SlotIndex i = 0; i < 4; ++i) {
    EXPECT_FALSE(ring.push(i).dropped);
  }
  const SpscRing::PushResult r = ring.push(4);
  EXPECT_TRUE(r.dropped);
  EXPECT_EQ(r.dropped_value, 0U);
  const SpscRing::PushResult r2 = ring.push(5);
  EXPECT_TRUE(r2.dropped);
  EXPECT_EQ(r2.dropped_value, 1U);
  EXPECT_EQ(ring.droppedCount(), 2U);
  EXPECT_EQ(ring.sizeApprox(), 4U);
  for (SlotIndex want : {2U, 3U, 4U, 5U}) {
    SlotIndex v = kInvalidSlot;
    ASSERT_TRUE(ring.tryPop(v));
    EXPECT_EQ(v, want);
  }
  EXPECT_EQ(ring.pushedCount(), 6U);
  EXPECT_EQ(ring.poppedCount(), 4U);
}

TEST(SpscRing, TryPushRefusesWhenFull) {
  SpscRing ring(2);
  EXPECT_TRUE(ring.tryPush(7));
  EXPECT_TRUE(ring.tryPush(8));
  EXPECT_FALSE(ring.tryPush(9));
  SlotIndex v = kInvalidSlot;
  ASSERT_TRUE(ring.tryPop(v));
  EXPECT_EQ(v, 7U);
  EXPECT_TRUE(ring.tryPush(9));
  EXPECT_EQ(ring.droppedCount(), 0U);
}

TEST(SpscRing, TryDropOldest) {
  SpscRing ring(4);
  SlotIndex v = kInvalidSlot;
  EXPECT_FALSE(ring.tryDropOldest(v));
  ring.push(10);
  ring.push(11);
  ASSERT_TRUE(ring.tryDropOldest(v));
  EXPECT_EQ(v, 10U);
  EXPECT_EQ(ring.droppedCount(), 1U);
  ASSERT_TRUE(ring.tryPop(v));
  EXPECT_EQ(v, 11U);
}

TEST(SpscRing, WrapsManyTimes) {
  SpscRing ring(4);
  for (SlotIndex i = 0; i < 1000; ++i) {
    ring.push(i);
    SlotIndex v = kInvalidSlot;
    ASSERT_TRUE(ring.tryPop(v));
    ASSERT_EQ(v, i);
  }
}

// Producer pushes 0..N-1 with drop-oldest into a tiny ring while the consumer pops. Every
// value must end up popped (in increasing order) or handed back as dropped, exactly once.
TEST(SpscRing, ConcurrentEveryValueOnce) {
#if defined(LUMASLAM_SANITIZER_BUILD)
  constexpr std::uint32_t kN = 300'000;
#else
  constexpr std::uint32_t kN = 2'000'000;
#endif
  SpscRing ring(4);
  std::vector<std::uint8_t> seen(kN, 0);  // consumer writes popped, producer writes dropped+2
  std::vector<std::uint8_t> dropped(kN, 0);
  std::atomic<bool> done{false};
  std::uint64_t popped = 0;
  bool ordered = true;
  std::thread consumer([&] {
    std::int64_t last = -1;
    for (;;) {
      SlotIndex v = kInvalidSlot;
      if (ring.tryPop(v)) {
        ++seen[v];
        ++popped;
        if (static_cast<std::int64_t>(v) <= last) {
          ordered = false;
        }
        last = v;
      } else if (done.load(std::memory_order_acquire)) {
        if (!ring.tryPop(v)) {
          break;
        }
        ++seen[v];
        ++popped;
      } else {
        std::this_thread::yield();
      }
    }
  });
  std::uint64_t drops = 0;
  for (SlotIndex i = 0; i < kN; ++i) {
    const SpscRing::PushResult r = ring.push(i);
    if (r.dropped) {
      ++dropped[r.dropped_value];
      ++drops;
    }
  }
  done.store(true, std::memory_order_release);
  consumer.join();
  EXPECT_TRUE(ordered);
  EXPECT_EQ(popped + drops, kN);
  EXPECT_EQ(drops, ring.droppedCount());
  std::uint64_t bad = 0;
  for (std::uint32_t i = 0; i < kN; ++i) {
    if (seen[i] + dropped[i] != 1) {
      ++bad;
    }
  }
  EXPECT_EQ(bad, 0U);
}

}  // namespace
}  // namespace lumaslam::pipeline
