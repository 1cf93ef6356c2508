// TripleBuffer and the photometric stage's table swap: a reader never sees a value the writer is
// still writing (no torn frames), and always gets the newest published one. Threaded: runs under
// TSan too (label tsan), which also checks the memory ordering of the hand-over.
#include "pipeline/triple_buffer.h"

#include <array>
#include <atomic>
#include <cstdint>
#include <cstdio>
#include <thread>
#include <utility>

#include <gtest/gtest.h>

#include "pipeline/frame_pool.h"
#include "pipeline/photometric_stage.h"
#include "pipeline/spsc_ring.h"

namespace lumaslam::pipeline {
namespace {

// The calibration's side: publishes table sets of versions 2, 3, ... as fast as it can until
// `stop`, each a constant LUT (its version) and a constant map (map_value(version)).
template <typename MapValue>
std::thread publishTables(PhotometricStage& stage, std::atomic<bool>& stop,
                          std::atomic<std::uint64_t>& last_published, MapValue map_value) {
  return std::thread([&stage, &stop, &last_published, map_value] {
    for (std::uint64_t v = 2; !stop.load(std::memory_order_acquire); ++v) {
      photometric::CorrectionTables& t = stage.corrections().back();
      t.lut.fill(static_cast<float>(v));
      t.has_vignette = true;
      t.inverse_vignette.fill(map_value(v));
      t.version = v;
      stage.corrections().publish();
      last_published.store(v, std::memory_order_release);
    }
  });
}

struct Block {
  std::array<std::uint64_t, 64> words{};
};

TEST(TripleBuffer, ReaderGetsTheNewestPublishedValue) {
  TripleBuffer<int> b;
  EXPECT_TRUE(b.empty());
  EXPECT_FALSE(b.acquire());
  b.back() = 1;
  b.publish();
  b.back() = 2;
  b.publish();  // 1 is overwritten before the reader looked: it gets 2
  EXPECT_TRUE(b.acquire());
  EXPECT_EQ(b.front(), 2);
  EXPECT_FALSE(b.acquire());  // nothing new
  EXPECT_EQ(b.front(), 2);
  b.back() = 3;
  b.publish();
  EXPECT_TRUE(b.acquire());
  EXPECT_EQ(b.front(), 3);
  EXPECT_FALSE(b.empty());
}

TEST(TripleBuffer, ConcurrentWriterNeverTearsAValue) {
  TripleBuffer<Block> b;
  constexpr std::uint64_t kWrites = 200'000;
  std::atomic<bool> done{false};
  std::thread writer([&] {
    for (std::uint64_t v = 1; v <= kWrites; ++v) {
      for (auto& w : b.back().words) {
        w = v;
      }
      b.publish();
    }
    done.store(true, std::memory_order_release);
  });
  std::uint64_t last = 0;
  std::uint64_t torn = 0;
  std::uint64_t backwards = 0;
  std::uint64_t taken = 0;
  bool finished = false;
  while (!finished) {
    finished = done.load(std::memory_order_acquire);  // then one last look
    if (!b.acquire()) {
      continue;
    }
    ++taken;
    const std::uint64_t v = b.front().words[0];
    for (const auto w : b.front().words) {
      torn += w != v ? 1 : 0;
    }
    backwards += v < last ? 1 : 0;
    last = v;
  }
  writer.join();
  EXPECT_EQ(torn, 0U);
  EXPECT_EQ(backwards, 0U);
  EXPECT_EQ(last, kWrites);  // the last value arrives
  EXPECT_GT(taken, 0U);
}

// The photometric stage rectifies each frame with one table set: with every published set a
// constant LUT (v) and a constant map (1), every pixel of a frame must equal the version the
// frame was stamped with.
TEST(PhotometricStage, TablesSwappedWhileFramesFlowAreNeverMixedWithinAFrame) {
  constexpr int kW = 64;
  constexpr int kH = 48;
  auto pool = FramePool::create({2, kW, kH, 1});
  ASSERT_TRUE(pool.has_value());
  FrameSlot& slot = (*pool)->slot(0);
  slot.raw.fill(17);
  PhotometricStage stage;
  ASSERT_TRUE(stage.configure({kW, kH, std::nullopt, std::nullopt}).has_value());
  // The writer publishes as fast as it can until the reader has checked enough frames; the
  // reader starts once the first set is out, so the two really run concurrently.
  std::atomic<bool> stop{false};
  std::atomic<std::uint64_t> last_published{0};
  std::thread writer = publishTables(
      stage, stop, last_published, [](std::uint64_t) -> std::uint16_t { return 4096; });  // 1/V = 1
  while (last_published.load(std::memory_order_acquire) == 0) {
    std::this_thread::yield();
  }
  constexpr int kFrames = 300;
  std::uint64_t mixed = 0;
  std::uint64_t last_version = 0;
  const auto check_frame = [&] {
    ASSERT_EQ(stage.process(slot), StageResult::Forward);
    const std::uint64_t v = slot.meta.correction_version;
    EXPECT_GE(v, last_version);
    last_version = v;
    const ImageView<const float> img = slot.image();
    for (int y = 0; y < kH; ++y) {
      for (int x = 0; x < kW; ++x) {
        mixed += img(x, y) != static_cast<float>(v) ? 1 : 0;
      }
    }
  };
  for (int i = 0; i < kFrames; ++i) {
    check_frame();
  }
  stop.store(true, std::memory_order_release);
  writer.join();
  check_frame();  // after the writer is done: the newest set
  EXPECT_EQ(mixed, 0U);
  EXPECT_EQ(last_version, last_published.load());
  EXPECT_GE(stage.swaps(), 1U);
}

// The table history for a later stage (PhotometricConfig::keep_history): a consumer thread
// that looks up each frame's tables by the frame's version gets exactly those tables, even while
// the calibration keeps publishing and the stage keeps switching; when the consumer holds every
// entry the stage switches later instead of overwriting one (deferred, never blocking).
TEST(PhotometricStage, KeepsEachVersionsTablesForALaterStageUntilItReleasesThem) {
  constexpr int kW = 64;
  constexpr int kH = 48;
  constexpr std::uint32_t kSlots = 8;
  auto pool = FramePool::create({kSlots, kW, kH, 1});
  ASSERT_TRUE(pool.has_value());
  PhotometricConfig pc{kW, kH, std::nullopt, std::nullopt};
  pc.keep_history = true;
  PhotometricStage stage;
  ASSERT_TRUE(stage.configure(std::move(pc)).has_value());
  ASSERT_NE(stage.tablesFor(1), nullptr);  // the initial tables
  std::atomic<bool> stop{false};
  std::atomic<std::uint64_t> last_published{0};
  std::thread writer = publishTables(stage, stop, last_published, [](std::uint64_t v) {
    return static_cast<std::uint16_t>(v & 0xFFFFU);
  });
  // Photometric thread (this one) -> consumer thread through a ring of slot indices; the
  // consumer checks the tables of each frame's version and releases them a little later.
  SpscRing ring(kSlots);
  std::atomic<bool> done{false};
  std::atomic<std::uint64_t> wrong{0};
  std::atomic<std::uint64_t> missing{0};
  std::atomic<std::uint64_t> checked{0};
  std::thread consumer([&] {
    std::uint64_t last = 0;
    for (;;) {
      SlotIndex i = kInvalidSlot;
      if (!ring.tryPop(i)) {
        if (!done.load(std::memory_order_acquire)) {
          std::this_thread::yield();
          continue;
        }
        if (!ring.tryPop(i)) {
          return;  // the producer is done and the ring is empty
        }
      }
      const std::uint64_t v = (*pool)->slot(i).meta.correction_version;
      if (v != last) {
        const photometric::CorrectionTables* t = stage.tablesFor(v);
        if (t == nullptr) {
          missing.fetch_add(1);
        } else {
          // Version 1: the initial identity tables (lut[M] = M, no vignette).
          const bool ok = t->version == v &&
                          (v == 1 ? t->lut[255] == 255.0F && !t->has_vignette
                                  : t->lut[0] == static_cast<float>(v) &&
                                        t->lut[255] == static_cast<float>(v) &&
                                        t->inverse_vignette(0, 0) == (v & 0xFFFFU) &&
                                        t->inverse_vignette(kW - 1, kH - 1) == (v & 0xFFFFU));
          wrong.fetch_add(ok ? 0 : 1);
          checked.fetch_add(1);
        }
        stage.releaseTablesUpTo(v);
        last = v;
      }
      (*pool)->release(i);
    }
  });
  // At least 2000 frames, and on until the consumer has seen 20 versions change: on a loaded
  // 2-core machine the writer may get few turns in 2000 frames (once only 8 versions).
  constexpr int kFrames = 2000;
  constexpr int kMaxFrames = 2'000'000;
  for (int f = 0; f < kMaxFrames && (f < kFrames || checked.load() < 20); ++f) {
    SlotIndex i = kInvalidSlot;
    while ((i = (*pool)->tryAcquire()) == kInvalidSlot) {
      std::this_thread::yield();
    }
    (*pool)->slot(i).raw.fill(1);
    ASSERT_EQ(stage.process((*pool)->slot(i)), StageResult::Forward);
    while (!ring.tryPush(i)) {
      std::this_thread::yield();
    }
  }
  done.store(true, std::memory_order_release);
  consumer.join();
  stop.store(true, std::memory_order_release);
  writer.join();
  EXPECT_EQ(wrong.load(), 0U);
  EXPECT_EQ(missing.load(), 0U);
  EXPECT_GT(checked.load(), 10U);
  EXPECT_GE(stage.swaps(), checked.load() - 1);
  std::printf("%llu versions checked, %llu swaps, %llu deferred\n",
              static_cast<unsigned long long>(checked.load()),
              static_cast<unsigned long long>(stage.swaps()),
              static_cast<unsigned long long>(stage.deferredSwaps()));
}

}  // namespace
}  // namespace lumaslam::pipeline
