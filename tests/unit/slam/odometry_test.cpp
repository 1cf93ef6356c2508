// The direct odometry end to end on simulated frames (src/slam/direct/odometry.h): it tracks a
// `const` sequence after initialising from ORB tracks, to an ATE bound after Sim(3) alignment;
// it never initialises on a camera at rest; it is deterministic; it re-corrects its keyframes
// when the photometric tables change; and after warm-up process() allocates nothing (this
// binary links the allocation counter; sanitizer builds skip that). The OdometryAccuracy suite
// (long runs with error bounds) is left out of the ASan and qemu-aarch64 runs (CMakePresets.json).
#include "slam/direct/odometry.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <vector>

#include <gtest/gtest.h>

#include "direct_fixture.h"
#include "eval/alignment.h"
#include "photometric/correction.h"
#include "pipeline/alloc_counter.h"
#include "slam/features/feature_tracker.h"

namespace lumaslam::direct {
namespace {

struct OdoRun {
  std::vector<FrameRecord> frames;
  std::vector<SE3d> poses;  // camera to world, per record
  OdometryCounters counters;
  std::uint64_t allocs_after_warmup = 0;
  double ate_rmse = -1.0;
  double path = 0.0;
  std::uint64_t max_init_tracked_per_call = 0;  // waiting frames one map()/process() call tracked
};

OdometryConfig testConfig(const testing::SimFrames& sim) {
  OdometryConfig oc;
  const double px = static_cast<double>(sim.width()) * sim.height() / (640.0 * 480.0);
  oc.active_points = static_cast<int>(2000 * px);
  oc.selector.target = static_cast<int>(2000 * px);
  oc.init_min_points = oc.active_points / 10;
  oc.max_frames = 1000;
  oc.max_keyframes = 200;
  oc.max_map_points = 50000;
  return oc;
}

// Frames corrected with other tables before frame `at`, the true ones from `at` on (as when the
// inline calibration replaces an estimate); with `recorrect` the odometry gets the raw frames and
// re-corrects its window at the change.
struct TableSwitch {
  const photometric::CorrectionTables* before = nullptr;
  int at = -1;
  bool recorrect = true;
};

// Runs the odometry over the frames (`repeat_first`: the first frame over and over, a camera at
// rest). Counts allocations from frame `warmup` on.
// lag >= 0: tracking and mapping split as on two threads (a FrameTracker fed the references the
// odometry publishes, through a TrackingReference copy; Odometry::map() for the rest), with the
// tracker `lag` frames ahead of the mapping; -1: Odometry::process().
// schedule (non-empty, lag >= 0): after tracking frame i the mapping catches up until the tracker
// is at most schedule[i % size] frames ahead (a mapping thread whose pace varies).
OdoRun runOdometry(const testing::SimFrames& sim, bool repeat_first = false, int warmup = 1 << 30,
                   const TableSwitch& sw = {}, int lag = -1, const std::vector<int>& schedule = {},
                   int catchup_per_map = 2) {
  OdoRun run;
  PyramidF32 corrected;
  corrected.allocate(sim.width(), sim.height(), sim.pyramid(0).levels());
  features::FeatureTracker ft;
  features::TrackerConfig tc;
  tc.orb.max_features = 600;
  tc.max_tracks = 600;
  EXPECT_TRUE(ft.configure(sim.width(), sim.height(), tc));
  Odometry od;
  OdometryConfig od_config = testConfig(sim);
  od_config.init_catchup_per_map = catchup_per_map;
  EXPECT_TRUE(od.configure(od_config, sim.camera(), sim.width(), sim.height()));
  std::uint64_t init_tracked = 0;
  const auto count_catchup = [&] {
    const std::uint64_t n = od.counters().init_frames_tracked;
    run.max_init_tracked_per_call = std::max(run.max_init_tracked_per_call, n - init_tracked);
    init_tracked = n;
  };
  std::vector<features::TrackPoint> tp(1200);
  // The split: a tracker of its own, the reference hand-over, the frames in flight.
  FrameTracker tracker;
  TrackingReference reference;
  GradientPyramid gp;
  std::vector<FrameTrack> in_flight;
  std::vector<std::vector<features::TrackPoint>> tracks_of;
  std::vector<std::size_t> num_tracks_of;
  if (lag >= 0) {
    const OdometryConfig oc = testConfig(sim);
    EXPECT_TRUE(tracker.configure(frameTrackerConfig(oc), sim.camera(), sim.width(), sim.height()));
    tracker.setFrameCorrection(true, 0);
    reference.allocate(sim.width(), sim.height(), oc.levels, frameTrackerConfig(oc).max_points, 0);
    gp.allocate(sim.width(), sim.height(), oc.levels);
    in_flight.resize(static_cast<std::size_t>(sim.frames()));
    tracks_of.assign(static_cast<std::size_t>(sim.frames()), tp);
    num_tracks_of.assign(static_cast<std::size_t>(sim.frames()), 0);
  }
  std::uint64_t adopted = 0;
  const auto map_frame = [&](int j) {
    const auto jj = static_cast<std::size_t>(j);
    od.map(j, static_cast<std::int64_t>(j) * 33'333'333, sim.pyramid(repeat_first ? 0 : j),
           {tracks_of[jj].data(), num_tracks_of[jj]}, in_flight[jj]);
    count_catchup();
    if (od.referenceSerial() != adopted) {
      adopted = od.referenceSerial();
      reference.assign(od.reference());
      tracker.adopt(reference.view());
    }
  };
  std::uint64_t before = 0;
  int mapped = 0;  // frames handed to map() so far (the split)
  for (int i = 0; i < sim.frames(); ++i) {
    const int src = repeat_first ? 0 : i;
    if (i == warmup) {
      before = alloc::threadCount();
    }
    auto tracks = ft.track(sim.raw(src).view());
    std::size_t n = 0;
    if (tracks) {
      for (const features::Track& t : *tracks) {
        if (n < tp.size()) {
          tp[n++] = {t.track_id, t.x, t.y};
        }
      }
    }
    const PyramidF32* pyr = &sim.pyramid(src);
    if (sw.before != nullptr) {
      const photometric::CorrectionTables& t = i < sw.at ? *sw.before : sim.tables();
      if (i == sw.at && sw.recorrect) {
        od.recorrect(t, true);
      }
      if (i < sw.at) {
        photometric::rectify(sim.raw(src).view(), t, sim.scale(src), corrected.level(0));
        corrected.buildFromLevel0();
        pyr = &corrected;
      }
      od.setFrameCorrection(i >= sw.at, t.version);  // the estimate is not trusted
      if (sw.recorrect) {
        od.setRawFrame(sim.raw(src).view(), sim.scale(src));
      }
    }
    if (lag < 0) {
      od.process(i, static_cast<std::int64_t>(i) * 33'333'333, *pyr, {tp.data(), n});
      count_catchup();
      continue;
    }
    const auto ii = static_cast<std::size_t>(i);
    std::copy_n(tp.begin(), n, tracks_of[ii].begin());
    num_tracks_of[ii] = n;
    gp.build(*pyr);
    in_flight[ii] = tracker.track(i, gp);
    const int lead = schedule.empty() ? lag : schedule[ii % schedule.size()];
    while (mapped < i + 1 - lead) {
      map_frame(mapped++);
    }
  }
  while (lag >= 0 && mapped < sim.frames()) {
    map_frame(mapped++);
  }
  if (warmup < sim.frames()) {
    run.allocs_after_warmup = alloc::threadCount() - before;
  }
  od.finish();
  run.counters = od.counters();
  std::vector<Eigen::Vector3d> est;
  std::vector<Eigen::Vector3d> gt;
  for (const FrameRecord& r : od.frames()) {
    run.frames.push_back(r);
    run.poses.push_back(od.worldPose(r));
    est.push_back(run.poses.back().translation());
    gt.push_back(sim.info(static_cast<int>(r.frame)).T_world_cam.translation());
  }
  for (int i = 1; i < sim.frames(); ++i) {
    run.path +=
        (sim.info(i).T_world_cam.translation() - sim.info(i - 1).T_world_cam.translation()).norm();
  }
  if (est.size() >= 3) {
    auto T = eval::alignUmeyama(est, gt, eval::AlignMode::Sim3);
    if (T) {
      double sq = 0.0;
      for (std::size_t k = 0; k < est.size(); ++k) {
        sq += ((*T) * est[k] - gt[k]).squaredNorm();
      }
      run.ate_rmse = std::sqrt(sq / static_cast<double>(est.size()));
    }
  }
  return run;
}

TEST(OdometryAccuracy, TracksConstAfterInitialisingWithinTheAteBound) {
  testing::SimFrames sim("const", 1, 120, 320, /*clean=*/false);
  ASSERT_TRUE(sim.ok());
  const OdoRun r = runOdometry(sim);
  ASSERT_GE(r.counters.initialized_at_frame, 0);
  // Initialisation waits for parallax: frames, not seconds (measured: frame 21 here, frame 8 on
  // the same preset through `lumaslam run`, whose ORB tracks differ).
  EXPECT_LE(r.counters.initialized_at_frame, 30);
  EXPECT_EQ(r.counters.lost, 0U);
  EXPECT_EQ(r.counters.reinitializations, 0U);
  // Every frame from the reference on is tracked (the reference and the init frame included).
  EXPECT_EQ(r.frames.size(), 120U - r.counters.initializing);
  EXPECT_GT(r.counters.keyframes, 8U);
  const double rel = r.ate_rmse / r.path;
  std::printf(
      "const seed 1 320x240 120 frames: init at %lld, %zu tracked, %llu keyframes, ATE %.4f m = "
      "%.3f %% of %.2f m\n",
      static_cast<long long>(r.counters.initialized_at_frame), r.frames.size(),
      static_cast<unsigned long long>(r.counters.keyframes), r.ate_rmse, 100.0 * rel, r.path);
  // Measured 0.60 % (3.5 s, quarter resolution); the CLI integration test bounds the default
  // path more tightly.
  EXPECT_LT(rel, 0.01);
}

// Tracking and mapping split (what the two pipeline stages do on their threads), in lock-step:
// exactly the synchronous odometry, bit for bit; the hand-over copies lose nothing.
TEST(Odometry, SplitInLockStepEqualsTheSynchronousOdometry) {
  testing::SimFrames sim("const", 3, 50, 320, /*clean=*/false);
  ASSERT_TRUE(sim.ok());
  const OdoRun a = runOdometry(sim);
  const OdoRun b = runOdometry(sim, false, 1 << 30, {}, /*lag=*/0);
  ASSERT_EQ(a.poses.size(), b.poses.size());
  ASSERT_GT(a.poses.size(), 30U);
  for (std::size_t i = 0; i < a.poses.size(); ++i) {
    EXPECT_EQ(a.poses[i].matrix(), b.poses[i].matrix()) << "record " << i;
  }
  EXPECT_EQ(a.counters.keyframes, b.counters.keyframes);
  EXPECT_EQ(b.counters.tracked_by_mapping, 0U);
  EXPECT_EQ(b.counters.keyframes_declined, 0U);
}

// The bound of the split runs: the synchronous odometry under 1 % of the path, the split one
// within twice its error (one short sequence moves by +-0.2 % with any change).
void expectWithinTwiceSync(const OdoRun& sync, const OdoRun& r) {
  EXPECT_LT(sync.ate_rmse / sync.path, 0.01);
  EXPECT_LT(r.ate_rmse / r.path, 2.0 * sync.ate_rmse / sync.path);
}

// The tracker 3 frames ahead of the mapping (a mapping thread busy with a keyframe): frames are
// aligned against the keyframe before the newest and carried over to it; the keyframe rule is
// declined for them; the frames right after initialisation are tracked by the mapping itself.
// Still every frame tracked, within twice the synchronous odometry's error.
TEST(OdometryAccuracy, TrackerAheadOfTheMappingTracksEveryFrame) {
  testing::SimFrames sim("const", 1, 120, 320, /*clean=*/false);
  ASSERT_TRUE(sim.ok());
  const OdoRun sync = runOdometry(sim);
  const OdoRun r = runOdometry(sim, false, 1 << 30, {}, /*lag=*/3);
  ASSERT_GE(r.counters.initialized_at_frame, 0);
  EXPECT_EQ(r.counters.lost, 0U);
  EXPECT_EQ(r.counters.reinitializations, 0U);
  EXPECT_EQ(r.frames.size(), 120U - r.counters.initializing);
  EXPECT_GE(r.counters.tracked_by_mapping, 3U);
  EXPECT_GT(r.counters.keyframes_declined, 0U);
  std::printf("lag 3: %llu keyframes (sync %llu), %llu declined, ATE %.3f %% (sync %.3f %%)\n",
              static_cast<unsigned long long>(r.counters.keyframes),
              static_cast<unsigned long long>(sync.counters.keyframes),
              static_cast<unsigned long long>(r.counters.keyframes_declined),
              100.0 * r.ate_rmse / r.path, 100.0 * sync.ate_rmse / sync.path);
  // Measured 1.04 % (sync 0.61 %); with the 20x15 coarsest level, before the tracker left it
  // out, 0.85 % (0.69 %): one short sequence, within its noise either way.
  expectWithinTwiceSync(sync, r);
}

// The frames that waited for the initialisation are caught up two per mapping call
// (init_catchup_per_map) instead of all in one, so that one long call does not overrun the ring
// in front of the mapping at a camera's pace. None of them is lost, and every pose is the same as
// with the one-call catch-up, bit for bit (the same reference copy, the same guesses).
TEST(Odometry, CatchesUpOnTheWaitingFramesAFewPerMappingCall) {
  testing::SimFrames sim("const", 1, 120, 320, /*clean=*/false);
  ASSERT_TRUE(sim.ok());
  const OdoRun once = runOdometry(sim, false, 1 << 30, {}, /*lag=*/3, {}, /*catchup_per_map=*/0);
  const OdoRun spread = runOdometry(sim, false, 1 << 30, {}, /*lag=*/3, {}, /*catchup_per_map=*/2);
  ASSERT_GE(spread.counters.initialized_at_frame, 2);
  EXPECT_EQ(spread.counters.lost, 0U);
  EXPECT_EQ(spread.frames.size(), 120U - spread.counters.initializing);
  EXPECT_EQ(spread.counters.init_frames_tracked, once.counters.init_frames_tracked);
  EXPECT_GT(once.max_init_tracked_per_call, 2U);
  EXPECT_LE(spread.max_init_tracked_per_call, 2U);
  EXPECT_GT(spread.counters.init_frames_tracked, 2U);
  std::printf(
      "catch-up of %llu waiting frames: at most %llu per call (one call: %llu), ATE %.3f %% "
      "(one call %.3f %%)\n",
      static_cast<unsigned long long>(spread.counters.init_frames_tracked),
      static_cast<unsigned long long>(spread.max_init_tracked_per_call),
      static_cast<unsigned long long>(once.max_init_tracked_per_call),
      100.0 * spread.ate_rmse / spread.path, 100.0 * once.ate_rmse / once.path);
  // Records come in the order frames were tracked (the waiting ones later when spread): by frame.
  const auto by_frame = [](const OdoRun& r) {
    std::map<std::int64_t, Eigen::Matrix4d> m;
    for (std::size_t i = 0; i < r.frames.size(); ++i) {
      m[r.frames[i].frame] = r.poses[i].matrix();
    }
    return m;
  };
  EXPECT_EQ(by_frame(spread), by_frame(once));
}

// The mapping's pace varies (a keyframe takes several frames' time, a non-keyframe less than
// one): the tracker's lead goes up and down between 0 and 3 frames (a fixed pseudo-random
// schedule), adopting each reference at whatever frame it arrives. Still every frame tracked,
// within twice the synchronous odometry's error.
TEST(OdometryAccuracy, TrackerWithAVaryingLeadTracksEveryFrame) {
  testing::SimFrames sim("const", 1, 120, 320, /*clean=*/false);
  ASSERT_TRUE(sim.ok());
  std::vector<int> schedule(97);
  std::uint32_t x = 2463534243U;  // xorshift32
  for (int& l : schedule) {
    x ^= x << 13U;
    x ^= x >> 17U;
    x ^= x << 5U;
    l = static_cast<int>(x % 4U);
  }
  const OdoRun sync = runOdometry(sim);
  const OdoRun r = runOdometry(sim, false, 1 << 30, {}, 0, schedule);
  std::printf("varying lead: ATE %.3f %% (sync %.3f %%), %llu declined, %llu by the mapping\n",
              100.0 * r.ate_rmse / r.path, 100.0 * sync.ate_rmse / sync.path,
              static_cast<unsigned long long>(r.counters.keyframes_declined),
              static_cast<unsigned long long>(r.counters.tracked_by_mapping));
  ASSERT_GE(r.counters.initialized_at_frame, 0);
  EXPECT_EQ(r.counters.lost, 0U);
  EXPECT_EQ(r.counters.reinitializations, 0U);
  EXPECT_EQ(r.frames.size(), 120U - r.counters.initializing);
  EXPECT_GT(r.counters.keyframes_declined, 0U);
  // Measured 0.96 % (sync 0.61 %); 0.75 % (0.69 %) with the 20x15 level.
  expectWithinTwiceSync(sync, r);
}

TEST(Odometry, NeverInitialisesOnACameraAtRest) {
  testing::SimFrames sim("const", 2, 60, 320, /*clean=*/false);
  ASSERT_TRUE(sim.ok());
  const OdoRun r = runOdometry(sim, /*repeat_first=*/true);
  EXPECT_EQ(r.counters.initialized_at_frame, -1);
  EXPECT_EQ(r.counters.keyframes, 0U);
  EXPECT_TRUE(r.frames.empty());
  EXPECT_EQ(r.counters.initializing, 60U);
}

TEST(Odometry, IsDeterministic) {
  testing::SimFrames sim("const", 3, 50, 320, /*clean=*/false);
  ASSERT_TRUE(sim.ok());
  const OdoRun a = runOdometry(sim);
  const OdoRun b = runOdometry(sim);
  ASSERT_EQ(a.poses.size(), b.poses.size());
  ASSERT_GT(a.poses.size(), 30U);
  for (std::size_t i = 0; i < a.poses.size(); ++i) {
    EXPECT_EQ(a.poses[i].matrix(), b.poses[i].matrix()) << "record " << i;
  }
}

// An estimate of the calibration (a response bent by a power 0.7, no vignette) replaced by the
// true tables at frame 60: the keyframes are re-corrected from their raw images and tracking
// goes on as if the true tables had been there throughout.
photometric::CorrectionTables bentEstimate(const testing::SimFrames& sim) {
  photometric::CorrectionTables t;
  for (std::size_t m = 0; m < t.lut.size(); ++m) {
    t.lut[m] = 255.0F * std::pow(sim.tables().lut[m] / sim.tables().lut[255], 0.7F);
  }
  t.version = 0;  // before the true tables (version 1)
  t.flags = photometric::CorrectionEstimate;
  return t;
}

TEST(OdometryAccuracy, RecorrectsItsKeyframesWhenTheTablesChange) {
  testing::SimFrames sim("const", 1, 120, 320, /*clean=*/false);
  ASSERT_TRUE(sim.ok());
  const photometric::CorrectionTables estimate = bentEstimate(sim);
  const OdoRun with = runOdometry(sim, false, 1 << 30, {&estimate, 60, true});
  const OdoRun without = runOdometry(sim, false, 1 << 30, {&estimate, 60, false});
  std::printf(
      "const seed 1 320x240, bent estimate -> true tables at frame 60: ATE %.3f %% re-corrected "
      "(%llu lost), %.3f %% not (%llu lost, %llu re-init)\n",
      100.0 * with.ate_rmse / with.path, static_cast<unsigned long long>(with.counters.lost),
      100.0 * without.ate_rmse / without.path,
      static_cast<unsigned long long>(without.counters.lost),
      static_cast<unsigned long long>(without.counters.reinitializations));
  EXPECT_EQ(with.counters.recorrections, 1U);
  EXPECT_EQ(without.counters.recorrections, 0U);
  EXPECT_EQ(with.counters.lost, 0U);
  EXPECT_EQ(with.counters.reinitializations, 0U);
  // Measured 1.65 % re-corrected (the first 60 frames, initialisation included, ran on the bent
  // estimate with free brightness), 24.5 % not (lost at the change, re-initialised); 0.69 % with
  // the true tables throughout (the test above).
  EXPECT_LT(with.ate_rmse / with.path, 0.025);
  EXPECT_LT(with.ate_rmse, 0.25 * without.ate_rmse);
}

TEST(Odometry, ProcessAllocatesNothingAfterWarmUp) {
  if (!alloc::available()) {
    GTEST_SKIP() << "allocation counter unavailable (sanitizer build)";
  }
  testing::SimFrames sim("const", 1, 90, 320, /*clean=*/false);
  ASSERT_TRUE(sim.ok());
  // Warm-up: initialisation (two-view geometry allocates its result) and the first keyframes;
  // after it, a change of tables at frame 60 (the window re-corrected) allocates nothing either.
  const photometric::CorrectionTables estimate = bentEstimate(sim);
  const OdoRun r = runOdometry(sim, false, 40, {&estimate, 60, true});
  EXPECT_EQ(r.counters.recorrections, 1U);
  ASSERT_GE(r.counters.initialized_at_frame, 0);
  ASSERT_LT(r.counters.initialized_at_frame, 40);
  EXPECT_GT(r.counters.keyframes, 10U);  // keyframes, marginalisation and activation included
  EXPECT_EQ(r.allocs_after_warmup, 0U);
}

}  // namespace
}  // namespace lumaslam::direct
