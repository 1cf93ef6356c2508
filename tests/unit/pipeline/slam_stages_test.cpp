// The direct odometry as the pipeline runs it (pipeline/odometry_stage.h): the front end, the
// tracking stage and the mapping stage on their own threads, handing frames through the rings
// and keyframe references back through the triple buffer. Simulated `const` frames, corrected
// with the true calibration by the source. Asserts: every frame tracked and within an ATE bound
// with the tracking running ahead of the mapping (async); sync mode on threads is bit for bit
// the same as all stages on one thread (Runner::runSync). Labelled tsan (the whole directory):
// the TSan build checks the hand-over for races.
#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

#include <gtest/gtest.h>

#include "../slam/direct_fixture.h"
#include "eval/alignment.h"
#include "pipeline/frame_pool.h"
#include "pipeline/frame_source.h"
#include "pipeline/frontend_stage.h"
#include "pipeline/odometry_stage.h"
#include "pipeline/runner.h"

namespace lumaslam::pipeline {
namespace {

// Delivers the simulated frames: raw image and metadata, level 0 already corrected (the
// photometric stage's output), as a calibrated camera with a file calibration would.
class SimSource final : public FrameSource {
 public:
  explicit SimSource(const direct::testing::SimFrames& sim) : sim_(sim) {}
  [[nodiscard]] const char* name() const override { return "sim"; }
  [[nodiscard]] int width() const override { return sim_.width(); }
  [[nodiscard]] int height() const override { return sim_.height(); }
  Result<void> start() override { return ok(); }
  Result<SourceStatus> next(FrameSlot& slot) override {
    if (next_ >= sim_.frames()) {
      return SourceStatus::EndOfStream;
    }
    copyPixels(sim_.raw(next_).view(), slot.raw.view());
    copyPixels(sim_.image(next_), slot.pyramid.level(0));
    slot.meta.sequence = static_cast<std::uint64_t>(next_);
    slot.meta.t_sensor_ns = static_cast<std::int64_t>(next_) * 33'333'333;
    slot.meta.exposure_us = 1000.0F;
    slot.meta.correction_version = 1;
    slot.meta.correction_scale = sim_.scale(next_);
    ++next_;
    return SourceStatus::Frame;
  }
  void stop() override {}

 private:
  const direct::testing::SimFrames& sim_;
  int next_ = 0;
};

struct SlamRun {
  std::vector<direct::FrameRecord> frames;
  std::vector<SE3d> poses;
  direct::OdometryCounters counters;
  RunStats stats;
  double ate_rel = -1.0;  // ATE RMSE / path length after Sim(3) alignment
};

SlamRun runStages(const direct::testing::SimFrames& sim, MappingMode mode, bool threaded) {
  SlamRun out;
  auto pool = FramePool::create({Runner::minPoolSlots(4, 3), sim.width(), sim.height(), 5, 600});
  EXPECT_TRUE(pool.has_value());
  FrontEndConfig fe;
  fe.width = sim.width();
  fe.height = sim.height();
  features::TrackerConfig tc;
  tc.orb.max_features = 600;
  tc.max_tracks = 600;
  fe.tracker = tc;
  FrontEndStage frontend;
  EXPECT_TRUE(frontend.configure(fe, nullptr));
  OdometryStageConfig oc;
  const double px = static_cast<double>(sim.width()) * sim.height() / (640.0 * 480.0);
  oc.odometry.active_points = static_cast<int>(2000 * px);
  oc.odometry.selector.target = static_cast<int>(2000 * px);
  oc.odometry.init_min_points = oc.odometry.active_points / 10;
  oc.odometry.max_frames = 1000;
  oc.odometry.max_keyframes = 200;
  oc.odometry.max_map_points = 50000;
  oc.camera = sim.camera();
  oc.width = sim.width();
  oc.height = sim.height();
  oc.max_tracks = 600;
  oc.trusted_calibration = true;
  oc.mode = mode;
  oc.max_lead = 2;
  MappingStage mapping;
  EXPECT_TRUE(mapping.configure(oc, &frontend));
  TrackingStage tracking;
  EXPECT_TRUE(tracking.configure(&mapping));
  frontend.setTracksWanted(mapping.tracksWanted());
  SimSource source(sim);
  std::vector<Stage*> stages{&frontend, &tracking, &mapping};
  RunnerConfig rc;
  rc.ring_capacity = 4;
  rc.overflow = OverflowPolicy::WaitForSpace;
  rc.stop_on_signal = false;
  auto runner = Runner::create(**pool, source, stages, rc);
  EXPECT_TRUE(runner.has_value());
  auto st = threaded ? (*runner)->run() : (*runner)->runSync();
  EXPECT_TRUE(st.has_value());
  out.stats = *st;
  direct::Odometry& od = mapping.odometry();
  od.finish();
  out.counters = od.counters();
  std::vector<Eigen::Vector3d> est;
  std::vector<Eigen::Vector3d> gt;
  for (const direct::FrameRecord& r : od.frames()) {
    out.frames.push_back(r);
    out.poses.push_back(od.worldPose(r));
    est.push_back(out.poses.back().translation());
    gt.push_back(sim.info(static_cast<int>(r.frame)).T_world_cam.translation());
  }
  double path = 0.0;
  for (int i = 1; i < sim.frames(); ++i) {
    path +=
        (sim.info(i).T_world_cam.translation() - sim.info(i - 1).T_world_cam.translation()).norm();
  }
  if (est.size() >= 3) {
    if (auto T = eval::alignUmeyama(est, gt, eval::AlignMode::Sim3)) {
      double sq = 0.0;
      for (std::size_t k = 0; k < est.size(); ++k) {
        sq += ((*T) * est[k] - gt[k]).squaredNorm();
      }
      out.ate_rel = std::sqrt(sq / static_cast<double>(est.size())) / path;
    }
  }
  return out;
}

constexpr int kFrames = 120;

TEST(SlamStages, AsyncTrackingAheadOfTheMappingTracksEveryFrame) {
  direct::testing::SimFrames sim("const", 1, kFrames, 320, /*clean=*/false);
  ASSERT_TRUE(sim.ok());
  const SlamRun r = runStages(sim, MappingMode::Async, /*threaded=*/true);
  const SlamRun sync = runStages(sim, MappingMode::Sync, /*threaded=*/false);
  std::printf("sync: %zu tracked, %llu keyframes, ATE %.3f %%\n", sync.frames.size(),
              static_cast<unsigned long long>(sync.counters.keyframes), 100.0 * sync.ate_rel);
  ASSERT_GE(r.counters.initialized_at_frame, 0);
  EXPECT_EQ(r.counters.lost, 0U);
  EXPECT_EQ(r.counters.reinitializations, 0U);
  EXPECT_EQ(r.frames.size() + r.counters.initializing, static_cast<std::size_t>(kFrames));
  EXPECT_EQ(r.stats.frames_completed, static_cast<std::uint64_t>(kFrames));
  EXPECT_GT(r.counters.keyframes, 8U);
  std::printf(
      "async: %zu tracked, %llu keyframes, %llu declined, %llu by the mapping, ATE %.3f %%\n",
      r.frames.size(), static_cast<unsigned long long>(r.counters.keyframes),
      static_cast<unsigned long long>(r.counters.keyframes_declined),
      static_cast<unsigned long long>(r.counters.tracked_by_mapping), 100.0 * r.ate_rel);
  // Measured on x86-64: 0.77 % synchronously, 0.74 % async on these 120 frames (320x240, 4 s);
  // under qemu-aarch64, where the preset renders a little differently, 0.094 / 0.124 %. Before
  // the tracker left out pyramid levels under 1200 px (here a 20x15 fifth level), qemu's async
  // run gave 5.06 %: one frame's good guess ran off by 10 cm at that level, where a step that
  // pushed a third of its ~70 points out of view still looked like a gain, and the next frame
  // became a keyframe at the wrong pose (docs/DIRECT.md).
  EXPECT_LT(sync.ate_rel, 0.01);
  EXPECT_LT(r.ate_rel, 2.0 * sync.ate_rel);
}

TEST(SlamStages, SyncMappingOnThreadsEqualsOneThread) {
  direct::testing::SimFrames sim("const", 3, 50, 320, /*clean=*/false);
  ASSERT_TRUE(sim.ok());
  const SlamRun threads = runStages(sim, MappingMode::Sync, /*threaded=*/true);
  const SlamRun one = runStages(sim, MappingMode::Sync, /*threaded=*/false);
  ASSERT_GT(one.poses.size(), 30U);
  ASSERT_EQ(threads.poses.size(), one.poses.size());
  for (std::size_t i = 0; i < one.poses.size(); ++i) {
    EXPECT_EQ(threads.poses[i].matrix(), one.poses[i].matrix()) << "record " << i;
  }
  EXPECT_EQ(threads.counters.keyframes, one.counters.keyframes);
  EXPECT_EQ(threads.counters.keyframes_declined, 0U);
}

}  // namespace
}  // namespace lumaslam::pipeline
