// FramePool: allocation up front, exhaustion counted, reference counting, memory bound.
#include <algorithm>
#include <vector>

#include <gtest/gtest.h>

#include "pipeline/frame_pool.h"

namespace lumaslam::pipeline {
namespace {

TEST(FramePool, RejectsBadConfig) {
  EXPECT_FALSE(FramePool::create({1, 64, 48, 1}).has_value());
  EXPECT_FALSE(FramePool::create({4, 0, 48, 1}).has_value());
  EXPECT_FALSE(FramePool::create({4, 64, 48, 0}).has_value());
  EXPECT_FALSE(FramePool::create({FramePool::kMaxSlots + 1, 64, 48, 1}).has_value());
  EXPECT_EQ(FramePool::create({4, 0, 48, 1}).error().kind, ErrorKind::Usage);
}

TEST(FramePool, SlotsArePreallocated) {
  auto pool = FramePool::create({3, 64, 48, 3});
  ASSERT_TRUE(pool.has_value());
  FramePool& p = **pool;
  EXPECT_EQ(p.size(), 3U);
  EXPECT_EQ(p.freeCount(), 3U);
  for (SlotIndex i = 0; i < 3; ++i) {
    EXPECT_EQ(p.slot(i).raw.width(), 64);
    EXPECT_EQ(p.slot(i).raw.height(), 48);
    EXPECT_EQ(p.slot(i).pyramid.levels(), 3);
    EXPECT_EQ(p.slot(i).image().width(), 64);
  }
  // raw u8 + levels 64x48, 32x24, 16x12 floats, per slot.
  const std::size_t pixels =
      std::size_t{64} * 48 +
      (std::size_t{64} * 48 + std::size_t{32} * 24 + std::size_t{16} * 12) * sizeof(float);
  EXPECT_GE(p.bytes(), 3 * pixels);
  EXPECT_LT(p.bytes(), 3 * pixels + 3 * (sizeof(FrameSlot) + 256) + 4096);
}

TEST(FramePool, ExhaustionIsCounted) {
  auto pool = FramePool::create({2, 16, 16, 1});
  ASSERT_TRUE(pool.has_value());
  FramePool& p = **pool;
  const SlotIndex a = p.acquire();
  const SlotIndex b = p.acquire();
  EXPECT_NE(a, kInvalidSlot);
  EXPECT_NE(b, kInvalidSlot);
  EXPECT_NE(a, b);
  EXPECT_EQ(p.freeCount(), 0U);
  EXPECT_EQ(p.acquire(), kInvalidSlot);
  EXPECT_EQ(p.acquire(), kInvalidSlot);
  EXPECT_EQ(p.exhaustedCount(), 2U);
  EXPECT_EQ(p.tryAcquire(), kInvalidSlot);
  EXPECT_EQ(p.exhaustedCount(), 2U);  // tryAcquire does not count
  EXPECT_TRUE(p.release(a));
  EXPECT_EQ(p.acquire(), a);
}

TEST(FramePool, SlotReturnsAfterLastReference) {
  auto pool = FramePool::create({2, 16, 16, 1});
  ASSERT_TRUE(pool.has_value());
  FramePool& p = **pool;
  const SlotIndex a = p.acquire();
  EXPECT_EQ(p.refCount(a), 1U);
  p.addRef(a);
  p.addRef(a);
  EXPECT_EQ(p.refCount(a), 3U);
  EXPECT_FALSE(p.release(a));
  EXPECT_FALSE(p.release(a));
  EXPECT_EQ(p.freeCount(), 1U);
  EXPECT_TRUE(p.release(a));
  EXPECT_EQ(p.freeCount(), 2U);
  EXPECT_EQ(p.refCount(a), 0U);
}

TEST(FramePool, MoreThanOneBitmapWord) {
  auto pool = FramePool::create({130, 8, 8, 1});
  ASSERT_TRUE(pool.has_value());
  FramePool& p = **pool;
  std::vector<SlotIndex> got;
  for (int i = 0; i < 130; ++i) {
    const SlotIndex s = p.acquire();
    ASSERT_NE(s, kInvalidSlot);
    got.push_back(s);
  }
  EXPECT_EQ(p.acquire(), kInvalidSlot);
  std::sort(got.begin(), got.end());
  EXPECT_EQ(std::unique(got.begin(), got.end()), got.end());
  EXPECT_EQ(got.back(), 129U);
  for (const SlotIndex s : got) {
    p.release(s);
  }
  EXPECT_EQ(p.freeCount(), 130U);
}

}  // namespace
}  // namespace lumaslam::pipeline
