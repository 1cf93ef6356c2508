// Millions of frames through source -> stage -> stage with tiny rings, drop-oldest, under TSan:
// every sequence number must be delivered exactly once or be counted as dropped, the pixels a
// stage sees must belong to the metadata it sees, and no slot may leak.
//
// LUMASLAM_STRESS_FRAMES (CMakeLists.txt) is 2,000,000 in every build, TSan included (about
// 15 s there on a loaded 2-core box); the tight-pool case runs half as many to keep the TSan
// binary under ~30 s.
#include <cstdint>
#include <vector>

#include <gtest/gtest.h>

#include "fakes.h"
#include "pipeline/runner.h"

#ifndef LUMASLAM_STRESS_FRAMES
#define LUMASLAM_STRESS_FRAMES 2000000
#endif

namespace lumaslam::pipeline {
namespace {

using testing::CountingSource;
using testing::stampedSequence;

class RelayStage final : public Stage {
 public:
  [[nodiscard]] const char* name() const override { return "relay"; }
  [[nodiscard]] const char* threadName() const override { return "photometric"; }
  StageResult process(FrameSlot& slot) override {
    if (stampedSequence(slot) != slot.meta.sequence) {
      ++mismatches;
    }
    slot.raw.data()[8] = static_cast<std::uint8_t>(slot.meta.sequence * 7U);  // "work" for next
    return StageResult::Forward;
  }
  std::uint64_t mismatches = 0;
};

class RecordStage final : public Stage {
 public:
  explicit RecordStage(std::uint64_t frames) : delivered(frames, 0) {}
  [[nodiscard]] const char* name() const override { return "record"; }
  [[nodiscard]] const char* threadName() const override { return "tracking"; }
  StageResult process(FrameSlot& slot) override {
    const std::uint64_t seq = slot.meta.sequence;
    if (stampedSequence(slot) != seq || slot.raw.data()[8] != static_cast<std::uint8_t>(seq * 7U)) {
      ++mismatches;
    }
    if (seq < delivered.size()) {
      ++delivered[seq];
    } else {
      ++out_of_range;
    }
    if (any_ && seq <= last_) {
      ++out_of_order;
    }
    if (any_ && seq > last_ + 1 && !slot.meta.has(FlagDroppedBefore)) {
      ++missing_flag;
    }
    any_ = true;
    last_ = seq;
    return StageResult::Forward;
  }
  std::vector<std::uint8_t> delivered;
  std::uint64_t mismatches = 0;
  std::uint64_t out_of_range = 0;
  std::uint64_t out_of_order = 0;
  std::uint64_t missing_flag = 0;

 private:
  std::uint64_t last_ = 0;
  bool any_ = false;
};

void stress(std::uint32_t pool_slots, std::uint32_t ring_capacity, std::uint64_t frames) {
  // Both stage threads are pinned nowhere and SCHED_OTHER; their idle back-off sleeps, so the
  // source paces every other block of frames to get many deliveries as well as many drops.
  const std::uint64_t total_frames = frames;
  auto pool = FramePool::create({pool_slots, 16, 16, 1});
  ASSERT_TRUE(pool.has_value());
  CountingSource source(16, 16, total_frames);
  source.paceAlternateBlocks(2000);
  RelayStage relay;
  RecordStage record(total_frames);
  std::array<Stage*, 2> stages{&relay, &record};
  RunnerConfig cfg;
  cfg.ring_capacity = ring_capacity;
  cfg.overflow = OverflowPolicy::DropOldest;
  cfg.stop_on_signal = false;
  auto runner = Runner::create(**pool, source, stages, cfg);
  ASSERT_TRUE(runner.has_value());
  auto st = (*runner)->run();
  ASSERT_TRUE(st.has_value());

  EXPECT_EQ(st->frames_in, total_frames);
  // How many frames get through depends on how loaded the machine is (the stage threads are
  // SCHED_OTHER and share 2 cores with builds in CI); the exactly-once accounting below holds
  // for any split, so only require that frames did flow end to end.
  EXPECT_GT(st->frames_completed, 0U);
  std::uint64_t delivered = 0;
  std::uint64_t duplicated = 0;
  for (const std::uint8_t n : record.delivered) {
    delivered += n;
    duplicated += n > 1 ? 1 : 0;
  }
  EXPECT_EQ(duplicated, 0U);
  EXPECT_EQ(delivered, st->frames_completed);
  EXPECT_EQ(delivered + st->droppedTotal(), total_frames) << "every frame delivered or counted";
  // Gaps seen by the last stage = everything dropped before it, except drops after its last
  // frame (a trailing drop leaves no gap behind it) -- so <=, and == when the last one arrived.
  EXPECT_LE(st->stages[1].sequence_gaps, st->droppedTotal());
  if (record.delivered.back() == 1 && record.delivered.front() == 1) {
    EXPECT_EQ(st->stages[1].sequence_gaps, st->droppedTotal());
  }
  EXPECT_EQ(record.out_of_order, 0U);
  EXPECT_EQ(record.out_of_range, 0U);
  EXPECT_EQ(record.missing_flag, 0U);
  EXPECT_EQ(relay.mismatches + record.mismatches, 0U) << "a slot was reused while in flight";
  EXPECT_EQ((*pool)->freeCount(), (*pool)->size()) << "slot leaked";
  std::printf(
      "[ stress   ] frames=%llu delivered=%llu dropped ring0=%llu ring1=%llu "
      "pool-exhausted=%llu (events %llu)\n",
      static_cast<unsigned long long>(total_frames), static_cast<unsigned long long>(delivered),
      static_cast<unsigned long long>(st->stages[0].ring_dropped),
      static_cast<unsigned long long>(st->stages[1].ring_dropped),
      static_cast<unsigned long long>(st->dropped_pool_exhausted),
      static_cast<unsigned long long>(st->pool_exhausted_events));
}

TEST(PipelineStress, TwoStagesSmallRingsAmplePool) {
  stress(Runner::minPoolSlots(4, 2), 4, LUMASLAM_STRESS_FRAMES);
}

// Fewer slots than the rings can hold: exercises reclaiming the oldest ring-0 frame when the
// pool runs dry, and the scratch-slot drop when every slot is downstream.
TEST(PipelineStress, TwoStagesTightPool) {
  stress(3, 2, LUMASLAM_STRESS_FRAMES / 2);
}

}  // namespace
}  // namespace lumaslam::pipeline
