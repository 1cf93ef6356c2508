// DatasetPlayer: metadata, end of stream, real-time pacing (fake clock, plus one short real
// run with a loose lower bound only), late-frame skipping.
#include <vector>

#include <gtest/gtest.h>

#include "fakes.h"
#include "pipeline/dataset_player.h"
#include "pipeline/frame_pool.h"
#include "pipeline/photometric_stage.h"
#include "pipeline/runner.h"

namespace lumaslam::pipeline {
namespace {

class FakeClock final : public Clock {
 public:
  [[nodiscard]] std::int64_t nowNs() override { return now; }
  void sleepUntilNs(std::int64_t t_ns) override {
    sleeps.push_back(t_ns);
    if (t_ns > now) {
      now = t_ns;
    }
  }
  void advance(std::int64_t ns) { now += ns; }
  std::int64_t now = 5'000'000'000;
  std::vector<std::int64_t> sleeps;
};

std::unique_ptr<FramePool> makePool(int w, int h) {
  auto p = FramePool::create({2, w, h, 1});
  EXPECT_TRUE(p.has_value());
  return std::move(*p);
}

TEST(DatasetPlayer, FillsPixelsAndMetadataUntilEnd) {
  testing::FakeDataset ds(16, 12, 3);
  DatasetPlayer player(ds, {});
  auto pool = makePool(16, 12);
  FrameSlot& slot = pool->slot(0);
  ASSERT_TRUE(player.start().has_value());
  for (std::uint64_t i = 0; i < 3; ++i) {
    auto r = player.next(slot);
    ASSERT_TRUE(r.has_value());
    ASSERT_EQ(*r, SourceStatus::Frame);
    EXPECT_EQ(slot.meta.sequence, i);
    EXPECT_EQ(slot.meta.t_sensor_ns, ds.frames()[i].t_ns);
    EXPECT_EQ(slot.raw(3, 2), static_cast<std::uint8_t>(3 + 2 + i));
    EXPECT_TRUE(slot.meta.has(FlagGainUnknown));
    EXPECT_EQ(slot.meta.t_trigger_ns, -1);
    if (i % 2 == 0) {
      EXPECT_FALSE(slot.meta.has(FlagExposureUnknown));
      EXPECT_FLOAT_EQ(slot.meta.exposure_us, static_cast<float>(500 + i));
    } else {
      EXPECT_TRUE(slot.meta.has(FlagExposureUnknown));
    }
  }
  auto r = player.next(slot);
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ(*r, SourceStatus::EndOfStream);
}

TEST(DatasetPlayer, FirstAndCount) {
  testing::FakeDataset ds(16, 12, 10);
  DatasetPlayer player(ds, {false, 2.0, 4, 3, nullptr});
  auto pool = makePool(16, 12);
  ASSERT_TRUE(player.start().has_value());
  std::vector<std::uint64_t> seqs;
  while (*player.next(pool->slot(0)) == SourceStatus::Frame) {
    seqs.push_back(pool->slot(0).meta.sequence);
  }
  EXPECT_EQ(seqs, (std::vector<std::uint64_t>{4, 5, 6}));
  DatasetPlayer past_end(ds, {false, 2.0, 10, 0, nullptr});
  EXPECT_FALSE(past_end.start().has_value());
}

TEST(DatasetPlayer, RealtimeReleasesFramesAtTheirTimestamps) {
  testing::FakeDataset ds(16, 12, 5);  // 33 ms apart
  FakeClock clock;
  const std::int64_t t0 = clock.now;
  DatasetPlayer player(ds, {true, 2.0, 0, 0, &clock});
  auto pool = makePool(16, 12);
  ASSERT_TRUE(player.start().has_value());
  for (int i = 0; i < 5; ++i) {
    ASSERT_EQ(*player.next(pool->slot(0)), SourceStatus::Frame);
    EXPECT_EQ(clock.now, t0 + i * std::int64_t{33'000'000});
  }
  EXPECT_EQ(clock.sleeps.size(), 4U);  // frame 0 is due at once
  EXPECT_EQ(player.lateSkipped(), 0U);
}

TEST(DatasetPlayer, RealtimeSkipsFramesItIsTooLateFor) {
  testing::FakeDataset ds(16, 12, 20);
  FakeClock clock;
  DatasetPlayer player(ds, {true, 2.0, 0, 0, &clock});
  auto pool = makePool(16, 12);
  ASSERT_TRUE(player.start().has_value());
  ASSERT_EQ(*player.next(pool->slot(0)), SourceStatus::Frame);
  clock.advance(200'000'000);  // a 200 ms stall (about 6 frames)
  std::uint64_t skipped_calls = 0;
  SourceStatus s = SourceStatus::NoFrame;
  while ((s = *player.next(pool->slot(0))) == SourceStatus::NoFrame) {
    ++skipped_calls;
  }
  ASSERT_EQ(s, SourceStatus::Frame);
  EXPECT_EQ(player.lateSkipped(), skipped_calls);
  // Frames more than 2 periods (66 ms) late were skipped: due at 33..132 ms, now 200 ms.
  EXPECT_EQ(player.lateSkipped(), 4U);
  EXPECT_EQ(pool->slot(0).meta.sequence, 5U);
}

TEST(DatasetPlayer, RealtimeRunThroughRunnerTakesAtLeastTheSequenceDuration) {
  testing::FakeDataset ds(16, 12, 6, 10'000'000);  // 6 frames, 50 ms of footage
  DatasetPlayer player(ds, {true, 0.0, 0, 0, nullptr});
  auto pool = FramePool::create({Runner::minPoolSlots(4, 1), 16, 12, 1});
  ASSERT_TRUE(pool.has_value());
  PyramidStage pyramid;
  std::array<Stage*, 1> stages{&pyramid};
  RunnerConfig cfg;
  cfg.stop_on_signal = false;
  auto runner = Runner::create(**pool, player, stages, cfg);
  ASSERT_TRUE(runner.has_value());
  const std::int64_t t0 = monotonicNs();
  auto st = (*runner)->run();
  const std::int64_t elapsed = monotonicNs() - t0;
  ASSERT_TRUE(st.has_value());
  EXPECT_EQ(st->frames_in, 6U);
  EXPECT_GE(elapsed, 50'000'000);  // lower bound only: no performance assertion
}

}  // namespace
}  // namespace lumaslam::pipeline
