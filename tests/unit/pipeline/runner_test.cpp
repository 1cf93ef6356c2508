// Runner: sync and threaded runs, drain accounting, stage results, source errors, SIGTERM.
#include "pipeline/runner.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <csignal>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "fakes.h"
#include "pipeline/photometric_stage.h"
#include "pipeline/shutdown.h"

namespace lumaslam::pipeline {
namespace {

using testing::CountingSource;
using testing::stampedSequence;

// Checks order, pixel/metadata agreement and what the previous stages wrote.
class CheckStage final : public Stage {
 public:
  explicit CheckStage(StageResult result = StageResult::Forward, std::uint64_t every = 0)
      : result_(result), every_(every) {}
  [[nodiscard]] const char* name() const override { return "check"; }
  [[nodiscard]] const char* threadName() const override { return "tracking"; }
  StageResult process(FrameSlot& slot) override {
    ++seen;
    if (stampedSequence(slot) != slot.meta.sequence) {
      ++mismatches;
    }
    if (have_last_ && slot.meta.sequence <= last_) {
      ++out_of_order;
    }
    have_last_ = true;
    last_ = slot.meta.sequence;
    if (every_ != 0 && slot.meta.sequence % every_ == 0) {
      return result_;
    }
    return every_ == 0 ? result_ : StageResult::Forward;
  }
  std::uint64_t seen = 0;
  std::uint64_t mismatches = 0;
  std::uint64_t out_of_order = 0;

 private:
  StageResult result_;
  std::uint64_t every_;
  std::uint64_t last_ = 0;
  bool have_last_ = false;
};

void expectDrained(const RunStats& st, const FramePool& pool) {
  EXPECT_EQ(st.frames_in, st.frames_completed + st.frames_consumed + st.droppedTotal());
  EXPECT_EQ(pool.freeCount(), pool.size());
}

TEST(Runner, RejectsBadWiring) {
  auto pool = FramePool::create({8, 32, 32, 1});
  ASSERT_TRUE(pool.has_value());
  CountingSource wrong(16, 16, 10);
  CheckStage check;
  std::array<Stage*, 1> stages{&check};
  EXPECT_FALSE(Runner::create(**pool, wrong, stages, {}).has_value());
  CountingSource right(32, 32, 10);
  EXPECT_FALSE(Runner::create(**pool, right, {}, {}).has_value());
  EXPECT_TRUE(Runner::create(**pool, right, stages, {}).has_value());
}

TEST(Runner, SyncRunsEveryFrameThroughEveryStage) {
  auto pool = FramePool::create({4, 32, 32, 3});
  ASSERT_TRUE(pool.has_value());
  CountingSource source(32, 32, 50, /*fill_pixels=*/true);
  PhotometricStage photometric;
  ASSERT_TRUE(photometric.configure({32, 32, std::nullopt, std::nullopt}).has_value());
  PyramidStage pyramid;
  CheckStage check;
  std::array<Stage*, 3> stages{&photometric, &pyramid, &check};
  auto runner = Runner::create(**pool, source, stages, {});
  ASSERT_TRUE(runner.has_value());
  auto st = (*runner)->runSync();
  ASSERT_TRUE(st.has_value());
  EXPECT_EQ(st->frames_in, 50U);
  EXPECT_EQ(st->frames_completed, 50U);
  EXPECT_EQ(st->droppedTotal(), 0U);
  ASSERT_EQ(st->stages.size(), 3U);
  EXPECT_EQ(st->stages[0].name, "photometric");
  EXPECT_EQ(st->stages[2].processed, 50U);
  EXPECT_EQ(st->stages[2].sequence_gaps, 0U);
  EXPECT_EQ(check.out_of_order, 0U);
  EXPECT_EQ(check.mismatches, 0U);
  EXPECT_TRUE(source.stopped());
  expectDrained(*st, **pool);
}

TEST(Runner, ThreadedLosslessWhenWaitingForSpace) {
  auto pool = FramePool::create({6, 16, 16, 1});
  ASSERT_TRUE(pool.has_value());
  CountingSource source(16, 16, 20'000);
  CheckStage first;
  CheckStage second;
  std::array<Stage*, 2> stages{&first, &second};
  RunnerConfig cfg;
  cfg.overflow = OverflowPolicy::WaitForSpace;
  cfg.ring_capacity = 2;
  auto runner = Runner::create(**pool, source, stages, cfg);
  ASSERT_TRUE(runner.has_value());
  auto st = (*runner)->run();
  ASSERT_TRUE(st.has_value());
  EXPECT_EQ(st->frames_in, 20'000U);
  EXPECT_EQ(st->frames_completed, 20'000U);
  EXPECT_EQ(st->droppedTotal(), 0U);
  EXPECT_EQ(second.seen, 20'000U);
  EXPECT_EQ(second.out_of_order, 0U);
  EXPECT_EQ(first.mismatches + second.mismatches, 0U);
  EXPECT_EQ(st->threads.size(), 3U);
  expectDrained(*st, **pool);
}

TEST(Runner, ConsumeAndErrorResultsAreCountedAndReleased) {
  auto pool = FramePool::create({8, 16, 16, 1});
  ASSERT_TRUE(pool.has_value());
  CountingSource source(16, 16, 100);
  CheckStage consume_every_10(StageResult::Consume, 10);
  CheckStage error_every_7(StageResult::Error, 7);
  std::array<Stage*, 2> stages{&consume_every_10, &error_every_7};
  auto runner = Runner::create(**pool, source, stages, {});
  ASSERT_TRUE(runner.has_value());
  auto st = (*runner)->runSync();
  ASSERT_TRUE(st.has_value());
  EXPECT_EQ(st->stages[0].consumed, 10U);  // 0, 10, ..., 90
  // Multiples of 7 that are not multiples of 10 (those never reach stage 1): 15 - 2 (0, 70).
  EXPECT_EQ(st->stages[1].errors, 13U);
  EXPECT_EQ(st->frames_completed, 100U - 10U - 13U);
  EXPECT_GT(st->stages[1].sequence_gaps, 0U);  // consumed frames leave gaps downstream
  expectDrained(*st, **pool);
}

TEST(Runner, SourceErrorEndsTheRunAfterADrain) {
  auto pool = FramePool::create({12, 16, 16, 1});
  ASSERT_TRUE(pool.has_value());
  CountingSource source(16, 16, 0);
  source.failAt(500);
  CheckStage a;
  CheckStage b;
  std::array<Stage*, 2> stages{&a, &b};
  RunnerConfig cfg;
  cfg.overflow = OverflowPolicy::WaitForSpace;
  auto runner = Runner::create(**pool, source, stages, cfg);
  ASSERT_TRUE(runner.has_value());
  auto st = (*runner)->run();
  ASSERT_TRUE(st.has_value());
  ASSERT_TRUE(st->source_error.has_value());
  EXPECT_EQ(st->source_error->kind, ErrorKind::Input);
  EXPECT_EQ(st->frames_in, 500U);
  EXPECT_EQ(st->frames_completed, 500U);
  expectDrained(*st, **pool);
}

TEST(Runner, MaxFramesStops) {
  auto pool = FramePool::create({12, 16, 16, 1});
  ASSERT_TRUE(pool.has_value());
  CountingSource source(16, 16, 0);
  CheckStage a;
  std::array<Stage*, 1> stages{&a};
  RunnerConfig cfg;
  cfg.max_frames = 1234;
  auto runner = Runner::create(**pool, source, stages, cfg);
  ASSERT_TRUE(runner.has_value());
  auto st = (*runner)->run();
  ASSERT_TRUE(st.has_value());
  EXPECT_EQ(st->frames_in, 1234U);
  expectDrained(*st, **pool);
}

// A stage slow enough that frames are queued (and dropped) when the signal arrives.
class SlowStage final : public Stage {
 public:
  [[nodiscard]] const char* name() const override { return "slow"; }
  [[nodiscard]] const char* threadName() const override { return "tracking"; }
  StageResult process(FrameSlot& /*slot*/) override {
    std::this_thread::sleep_for(std::chrono::microseconds(50));
    return StageResult::Forward;
  }
};

TEST(Runner, SigtermStopsSourceAndDrainsEverything) {
  ASSERT_TRUE(shutdown::install().has_value());
  shutdown::reset();
  auto pool = FramePool::create({Runner::minPoolSlots(4, 2), 16, 16, 1});
  ASSERT_TRUE(pool.has_value());
  CountingSource source(16, 16, 0);  // endless: only the signal ends this run
  CheckStage check;
  SlowStage slow;
  std::array<Stage*, 2> stages{&check, &slow};
  auto runner = Runner::create(**pool, source, stages, {});
  ASSERT_TRUE(runner.has_value());
  ASSERT_TRUE((*runner)->start().has_value());
  while ((*runner)->stats().frames_completed < 200) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ASSERT_EQ(std::raise(SIGTERM), 0);
  const RunStats st = (*runner)->join();
  EXPECT_TRUE(shutdown::requested());
  EXPECT_TRUE(st.stopped_by_request);
  EXPECT_EQ(st.signal, SIGTERM);
  EXPECT_TRUE(source.stopped());
  EXPECT_GT(st.droppedTotal(), 0U);  // the slow stage made the rings overflow
  EXPECT_EQ(check.mismatches, 0U);
  expectDrained(st, **pool);
  shutdown::reset();
  shutdown::uninstall();
}

TEST(Runner, RequestStopFromAnotherThread) {
  auto pool = FramePool::create({Runner::minPoolSlots(4, 1), 16, 16, 1});
  ASSERT_TRUE(pool.has_value());
  CountingSource source(16, 16, 0);
  CheckStage check;
  std::array<Stage*, 1> stages{&check};
  auto runner = Runner::create(**pool, source, stages, {});
  ASSERT_TRUE(runner.has_value());
  ASSERT_TRUE((*runner)->start().has_value());
  std::thread stopper([&] {
    while ((*runner)->stats().frames_in < 1000) {
      std::this_thread::yield();
    }
    (*runner)->requestStop();
  });
  const RunStats st = (*runner)->join();
  stopper.join();
  EXPECT_TRUE(st.stopped_by_request);
  EXPECT_EQ(st.signal, 0);
  expectDrained(st, **pool);
}

// A stage that blocks inside process() until released: what a hung driver or a stage that never
// returns looks like from the watchdog's side.
class BlockingStage final : public Stage {
 public:
  [[nodiscard]] const char* name() const override { return "blocking"; }
  [[nodiscard]] const char* threadName() const override { return "tracking"; }
  StageResult process(FrameSlot& /*slot*/) override {
    entered.store(true);
    while (!release.load()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    return StageResult::Forward;
  }
  std::atomic<bool> entered{false};
  std::atomic<bool> release{false};
};

TEST(Runner, HeartbeatsStopForAThreadStuckInACallAndMoveOtherwise) {
  auto pool = FramePool::create({Runner::minPoolSlots(4, 2), 16, 16, 1});
  ASSERT_TRUE(pool.has_value());
  CountingSource source(16, 16, 0);
  CheckStage check;
  BlockingStage blocking;
  std::array<Stage*, 2> stages{&check, &blocking};
  auto runner = Runner::create(**pool, source, stages, {});
  ASSERT_TRUE(runner.has_value());
  ASSERT_EQ((*runner)->threadCount(), 3U);
  ASSERT_TRUE((*runner)->start().has_value());
  while (!blocking.entered.load()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  std::array<std::uint64_t, 3> a{};
  std::array<std::uint64_t, 3> b{};
  ASSERT_EQ((*runner)->heartbeats(a), 3U);
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ASSERT_EQ((*runner)->heartbeats(b), 3U);
  EXPECT_GT(b[0], a[0]) << "the source loop is alive (it drops frames into full rings)";
  EXPECT_GT(b[1], a[1]) << "stage 0 is alive (idle or working)";
  EXPECT_EQ(b[2], a[2]) << "stage 1 is stuck inside process(): its heartbeat must not move";
  blocking.release.store(true);
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  std::array<std::uint64_t, 3> c{};
  (*runner)->heartbeats(c);
  EXPECT_GT(c[2], b[2]) << "released: stage 1 beats again";
  (*runner)->requestStop();
  const RunStats st = (*runner)->join();
  expectDrained(st, **pool);
}

// lumaslam's exposure control on the source thread: a camera that takes an exposure per frame
// is asked once per frame, its picture settles at the target mean, and while the calibration
// wants the sweep the exposures span its octaves; threaded and sync the same.
TEST(Runner, ExposureControlAsksTheCameraEveryFrameAndSweepsWhileWanted) {
  for (const bool sync : {true, false}) {
    constexpr std::uint64_t kFrames = 480;
    constexpr double kGamma = 0.5;
    const double radiance = std::pow(100.0 / 255.0, 1.0 / kGamma) / 0.4;  // target at 4 ms
    testing::ModelCameraSource cam(32, 24, kFrames, kGamma, radiance, 1000.0);
    auto pool = FramePool::create({Runner::minPoolSlots(4, 1), 32, 24, 2});
    ASSERT_TRUE(pool);
    CheckStage stage;
    std::array<Stage*, 1> stages{&stage};
    ExposureControlConfig ec;
    ec.target_mean = 100.0;
    ec.fps = 30.0;
    ec.sweep_period_s = 4.0;  // smooth, 120 frames
    ec.sweep_steps = 0;
    ExposureControl control(ec, 1000.0);
    std::atomic<std::uint64_t> asked{0};
    RunnerConfig rc;
    rc.stop_on_signal = false;
    rc.overflow = OverflowPolicy::WaitForSpace;
    rc.exposure_control = &control;
    // The sweep for the first 240 frames (two periods), then not: "validated".
    rc.sweep_wanted = [&asked] { return asked.fetch_add(1) < 240; };
    auto runner = Runner::create(**pool, cam, stages, rc);
    ASSERT_TRUE(runner);
    auto st = sync ? (*runner)->runSync() : (*runner)->run();
    ASSERT_TRUE(st);
    EXPECT_EQ(st->frames_in, kFrames);
    EXPECT_EQ(cam.requests(), kFrames);
    const std::vector<double>& e = cam.exposures();
    // Second period of the sweep: it spans ~3 octaves around the base.
    const auto p0 = e.begin() + 120;
    const auto p1 = e.begin() + 240;
    EXPECT_NEAR(std::log2(*std::max_element(p0, p1) / *std::min_element(p0, p1)), 3.0, 0.35);
    // After the sweep has run out: the target mean at a steady exposure.
    EXPECT_NEAR(cam.meanOf(e.back()), 100.0, 3.0);
    EXPECT_NEAR(std::log2(e[kFrames - 1] / e[kFrames - 30]), 0.0, 0.02);
    EXPECT_FALSE(control.sweeping());
  }
}

}  // namespace
}  // namespace lumaslam::pipeline
