// Zero heap allocations on the steady-state per-frame path (DESIGN.md §2, §9).
//
// This binary links lumaslam_alloc_counter, which replaces operator new/delete and malloc & co.
// The sanity tests prove that the counter counts (so a zero below means something); the pipeline
// tests run the real runner, threaded and synchronous, with the dataset player over an
// in-memory dataset through the photometric and pyramid stages, and require zero allocations
// after warm-up on every thread of the frame path. In sanitizer builds the counter is a no-op
// and these tests skip.
#include <cstdlib>
#include <string>
#include <thread>

#include <gtest/gtest.h>

#include "fakes.h"
#include "pipeline/alloc_counter.h"
#include "pipeline/dataset_player.h"
#include "pipeline/photometric_stage.h"
#include "pipeline/runner.h"

namespace lumaslam::pipeline {
namespace {

// Keeps the optimiser from removing an allocation whose result is otherwise unused.
template <typename T>
void escape(T* p) {
  asm volatile("" : : "g"(p) : "memory");
}

#define SKIP_WITHOUT_COUNTER()                                          \
  if (!alloc::available()) {                                            \
    GTEST_SKIP() << "allocation counter unavailable (sanitizer build)"; \
  }

TEST(AllocCounter, CountsNewInThisThread) {
  SKIP_WITHOUT_COUNTER();
  const std::uint64_t before = alloc::threadCount();
  const std::uint64_t total_before = alloc::totalCount();
  {
    auto* p = new int(42);
    escape(p);
    delete p;
    auto s = std::make_unique<std::string>(100, 'x');
    escape(s.get());
  }
  EXPECT_GE(alloc::threadCount() - before, 3U);  // int, string object, string buffer
  EXPECT_GE(alloc::totalCount() - total_before, 3U);
}

TEST(AllocCounter, CountsMallocFamily) {
  SKIP_WITHOUT_COUNTER();
  const std::uint64_t before = alloc::threadCount();
  void* a = std::malloc(64);  // NOLINT(cppcoreguidelines-no-malloc)
  escape(a);
  void* b = std::calloc(4, 16);  // NOLINT(cppcoreguidelines-no-malloc)
  escape(b);
  a = std::realloc(a, 4096);  // NOLINT(cppcoreguidelines-no-malloc)
  escape(a);
  void* c = std::aligned_alloc(64, 128);
  escape(c);
  void* d = nullptr;
  ASSERT_EQ(posix_memalign(&d, 64, 128), 0);
  escape(d);
  std::free(a);  // NOLINT(cppcoreguidelines-no-malloc)
  std::free(b);  // NOLINT(cppcoreguidelines-no-malloc)
  std::free(c);  // NOLINT(cppcoreguidelines-no-malloc)
  std::free(d);  // NOLINT(cppcoreguidelines-no-malloc)
  EXPECT_EQ(alloc::threadCount() - before, 5U);
}

TEST(AllocCounter, OtherThreadsDoNotCountHere) {
  SKIP_WITHOUT_COUNTER();
  std::uint64_t in_thread = 0;
  std::thread t([&] {
    const std::uint64_t b = alloc::threadCount();
    auto* p = new int(1);
    escape(p);
    delete p;
    in_thread = alloc::threadCount() - b;
  });
  const std::uint64_t before = alloc::threadCount();
  t.join();
  EXPECT_EQ(in_thread, 1U);
  EXPECT_EQ(alloc::threadCount() - before, 0U);
}

// A stage that allocates on every frame: proves the runner's accounting can fail.
class LeakyStage final : public Stage {
 public:
  [[nodiscard]] const char* name() const override { return "leaky"; }
  [[nodiscard]] const char* threadName() const override { return "tracking"; }
  StageResult process(FrameSlot& /*slot*/) override {
    auto v = std::make_unique<int[]>(16);
    escape(v.get());
    return StageResult::Forward;
  }
};

constexpr int kW = 64;
constexpr int kH = 48;
constexpr std::uint64_t kWarmup = 200;
constexpr std::size_t kFrames = 2200;  // 200 warm-up + 2000 measured

struct Fixture {
  testing::FakeDataset dataset{kW, kH, kFrames};
  DatasetPlayer player{dataset, PlayerConfig{}};
  PhotometricStage photometric;
  PyramidStage pyramid;
  std::unique_ptr<FramePool> pool;

  Fixture() {
    std::array<float, 256> g{};
    for (int m = 0; m < 256; ++m) {
      g[static_cast<std::size_t>(m)] = static_cast<float>(m) / 255.0F;
    }
    ImageF32 inv_v(kW, kH);
    inv_v.fill(1.25F);
    EXPECT_TRUE(photometric.configure({kW, kH, g, std::move(inv_v)}).has_value());
    auto p = FramePool::create({Runner::minPoolSlots(4, 2), kW, kH, 4});
    EXPECT_TRUE(p.has_value());
    pool = std::move(*p);
  }
};

RunnerConfig allocConfig(OverflowPolicy overflow) {
  RunnerConfig cfg;
  cfg.warmup_frames = kWarmup;
  cfg.overflow = overflow;
  cfg.stop_on_signal = false;
  return cfg;
}

void expectZeroAfterWarmup(const RunStats& st) {
  EXPECT_TRUE(st.alloc_counting);
  EXPECT_EQ(st.source_allocs, 0U) << "source thread (player + ring push)";
  for (const auto& s : st.stages) {
    EXPECT_EQ(s.allocs_in_process, 0U) << s.name << ".process()";
    EXPECT_EQ(s.allocs_on_thread, 0U) << s.name << " thread";
  }
  EXPECT_EQ(st.allocsAfterWarmup(), 0U);
}

TEST(ZeroAllocation, SyncRunnerWithDatasetPlayer) {
  SKIP_WITHOUT_COUNTER();
  Fixture f;
  std::array<Stage*, 2> stages{&f.photometric, &f.pyramid};
  auto runner = Runner::create(*f.pool, f.player, stages, allocConfig(OverflowPolicy::DropOldest));
  ASSERT_TRUE(runner.has_value());
  auto st = (*runner)->runSync();
  ASSERT_TRUE(st.has_value());
  EXPECT_EQ(st->frames_completed, kFrames);
  expectZeroAfterWarmup(*st);
}

TEST(ZeroAllocation, ThreadedRunnerWithDatasetPlayer) {
  SKIP_WITHOUT_COUNTER();
  for (const OverflowPolicy policy : {OverflowPolicy::WaitForSpace, OverflowPolicy::DropOldest}) {
    Fixture f;
    std::array<Stage*, 2> stages{&f.photometric, &f.pyramid};
    auto runner = Runner::create(*f.pool, f.player, stages, allocConfig(policy));
    ASSERT_TRUE(runner.has_value());
    auto st = (*runner)->run();
    ASSERT_TRUE(st.has_value());
    EXPECT_EQ(st->frames_in, kFrames);
    EXPECT_EQ(st->frames_completed + st->droppedTotal(), kFrames);
    expectZeroAfterWarmup(*st);
    EXPECT_EQ(f.pool->freeCount(), f.pool->size());
  }
}

TEST(ZeroAllocation, RunnerDetectsAnAllocatingStage) {
  SKIP_WITHOUT_COUNTER();
  Fixture f;
  LeakyStage leaky;
  std::array<Stage*, 2> stages{&f.photometric, &leaky};
  auto runner = Runner::create(*f.pool, f.player, stages, allocConfig(OverflowPolicy::DropOldest));
  ASSERT_TRUE(runner.has_value());
  auto st = (*runner)->runSync();
  ASSERT_TRUE(st.has_value());
  EXPECT_EQ(st->stages[1].allocs_in_process, kFrames - kWarmup);
  EXPECT_EQ(st->stages[0].allocs_in_process, 0U);
  EXPECT_EQ(st->allocsAfterWarmup(), kFrames - kWarmup);
}

// lumaslam's exposure control runs on the source thread once per frame (the sampled mean, the
// controller, the request): nothing of it allocates, threaded or sync.
TEST(ZeroAllocation, ExposureControlOnTheSourceThread) {
  SKIP_WITHOUT_COUNTER();
  for (const bool sync : {true, false}) {
    testing::ModelCameraSource cam(kW, kH, kFrames, 0.5, 0.5, 1000.0);
    auto pool = FramePool::create({Runner::minPoolSlots(4, 1), kW, kH, 2});
    ASSERT_TRUE(pool.has_value());
    PyramidStage pyramid;
    std::array<Stage*, 1> stages{&pyramid};
    ExposureControl control(ExposureControlConfig{}, 1000.0);
    std::uint64_t n = 0;
    RunnerConfig cfg = allocConfig(OverflowPolicy::WaitForSpace);
    cfg.exposure_control = &control;
    cfg.sweep_wanted = [&n] { return ++n < kFrames / 2; };
    auto runner = Runner::create(**pool, cam, stages, cfg);
    ASSERT_TRUE(runner.has_value());
    auto st = sync ? (*runner)->runSync() : (*runner)->run();
    ASSERT_TRUE(st.has_value());
    EXPECT_EQ(cam.requests(), kFrames);
    EXPECT_GT(control.stats().sweep_frames, kFrames / 4);
    expectZeroAfterWarmup(*st);
  }
}

}  // namespace
}  // namespace lumaslam::pipeline
