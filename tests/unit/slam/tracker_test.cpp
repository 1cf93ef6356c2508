// FeatureTracker: id stability and bookkeeping over shifted images, and tracking on a simulated
// sequence checked against the renderer's ground-truth geometry.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "sim/simulator.h"
#include "slam/features/feature_tracker.h"
#include "test_images.h"

namespace lumaslam::features {
namespace {

struct Seen {
  float x = 0;
  float y = 0;
};

TEST(Tracker, KeepsIdsOverShiftedImagesAndCountsLostAndNew) {
  constexpr int kFrames = 20;
  constexpr int kDx = 3;  // the window moves right/down: content moves left/up
  constexpr int kDy = 2;
  const ImageU8 big = testing::texture(640 + kFrames * kDx, 480 + kFrames * kDy, 21);
  FeatureTracker tracker;
  ASSERT_TRUE(tracker.configure(640, 480, TrackerConfig{}));
  ImageU8 frame(640, 480);
  std::map<std::uint32_t, Seen> prev;
  std::set<std::uint32_t> ended;
  std::uint32_t max_id_before = 0;
  bool any_before = false;
  int moved_ok = 0;
  int moved_total = 0;
  std::vector<std::uint32_t> final_ages;
  for (int k = 0; k < kFrames; ++k) {
    for (int y = 0; y < 480; ++y) {
      for (int x = 0; x < 640; ++x) {
        frame(x, y) = big(x + k * kDx, y + k * kDy);
      }
    }
    auto r = tracker.track(frame.view());
    ASSERT_TRUE(r);
    const TrackStats& s = tracker.stats();
    EXPECT_EQ(s.tracked + s.lost, static_cast<int>(prev.size()));
    EXPECT_EQ(s.tracked + s.added, static_cast<int>(r->size()));
    EXPECT_LE(r->size(), 1000U);
    std::map<std::uint32_t, Seen> now;
    int added = 0;
    for (const Track& t : *r) {
      EXPECT_TRUE(now.emplace(t.track_id, Seen{t.x, t.y}).second) << "duplicate id";
      EXPECT_EQ(ended.count(t.track_id), 0U) << "a lost id came back";
      EXPECT_GE(t.feature, 0);
      EXPECT_EQ(tracker.features()[static_cast<std::size_t>(t.feature)].x, t.x);
      if (t.age == 1) {
        ++added;
        EXPECT_EQ(prev.count(t.track_id), 0U);
        if (any_before) {
          EXPECT_GT(t.track_id, max_id_before);
        }
      } else {
        const auto it = prev.find(t.track_id);
        ASSERT_NE(it, prev.end());
        ++moved_total;
        const float tol = 1.5F * tracker.extractor().levelScale(t.level);
        moved_ok += static_cast<int>(std::abs(t.x - (it->second.x - kDx)) <= tol &&
                                     std::abs(t.y - (it->second.y - kDy)) <= tol);
      }
    }
    EXPECT_EQ(added, s.added);
    for (const auto& [id, seen] : prev) {
      if (now.count(id) == 0) {
        ended.insert(id);
      }
    }
    for (const auto& [id, seen] : now) {
      max_id_before = std::max(max_id_before, id);
      any_before = true;
    }
    if (k > 0) {
      // Guided search: nearly every track continues over a pure shift (measured >= 94 %; 70 %
      // with tracking by re-detection).
      EXPECT_GT(s.tracked, static_cast<int>(0.9 * static_cast<double>(prev.size())))
          << "frame " << k;
    }
    if (k == kFrames - 1) {
      for (const Track& t : *r) {
        final_ages.push_back(t.age);
      }
    }
    prev = std::move(now);
  }
  EXPECT_GE(static_cast<double>(moved_ok), 0.98 * moved_total);
  EXPECT_GT(moved_total, 5000);
  std::sort(final_ages.begin(), final_ages.end());
  EXPECT_GE(final_ages[final_ages.size() / 2], 12U);  // measured 18 (4 by re-detection)
  EXPECT_EQ(tracker.nextTrackId(), max_id_before + 1);
  // reset() forgets the tracks but never the ids.
  tracker.reset();
  auto r = tracker.track(frame.view());
  ASSERT_TRUE(r);
  EXPECT_EQ(tracker.stats().tracked, 0);
  for (const Track& t : *r) {
    EXPECT_GT(t.track_id, max_id_before);
  }
}

// Tracking figures of one simulated sequence, checked against the renderer's geometry.
struct SequenceFigures {
  double tracked_per_frame = 0;  // continued tracks per frame (frames 1..n-1)
  double live_age_median = 0;    // median age of the live tracks, median over frames >= 30
  double survivors30 = 0;        // live tracks of age >= 30, median over frames >= 30
  int survivors30_min = 0;       // ... and the minimum over those frames
  double agreement = 0;          // continued tracks within 1.5 px x level scale of the truth
  double agreement_fine = 0;     // levels 0-2 at a flat 1.5 px
  double long_agreement = 0;     // age >= 10: first observation's point within 3 px x scale
  int long_checked = 0;
  double ms_per_frame = 0;
  double described = 0;   // descriptions computed per frame
  double candidates = 0;  // FAST candidates per frame
  double added = 0;       // new tracks per frame
};

struct First {
  float x = 0;
  float y = 0;
  SE3d T;
};

// `compress`: the preset's whole motion (10 s) squeezed into `frames` frames, as fast as the
// `fast` preset; otherwise the first `frames` frames of the preset at its own speed.
SequenceFigures measure(const std::string& preset, std::uint64_t seed, int frames, bool compress,
                        const TrackerConfig& tracker_config = TrackerConfig{}) {
  SequenceFigures out;
  auto config = sim::presetConfig(preset, seed);
  EXPECT_TRUE(config);
  if (!config) {
    return out;
  }
  config->response = "builtin";
  if (compress) {
    config->frames = frames;
    sim::finalizeConfig(*config);
  }
  auto simulator = sim::Simulator::create(*config);
  EXPECT_TRUE(simulator);
  if (!simulator) {
    return out;
  }
  sim::Simulator& s = **simulator;
  const sim::Intrinsics& K = s.intrinsics();
  FeatureTracker tracker;
  EXPECT_TRUE(tracker.configure(config->width, config->height, tracker_config));
  ImageU8 frame;
  std::map<std::uint32_t, Seen> prev;
  std::map<std::uint32_t, First> first;
  SE3d T_prev;
  int checked = 0;
  int agree = 0;
  int checked_fine = 0;
  int agree_fine = 0;
  int long_agree = 0;
  int tracked_sum = 0;
  std::vector<double> medians;
  std::vector<int> survivors;
  double seconds = 0;
  auto project = [&](const SE3d& T_from, float x, float y, const SE3d& T_to, double& u, double& v) {
    const Eigen::Vector3d X =
        s.renderer().pointAt(T_from, static_cast<double>(x), static_cast<double>(y));
    const Eigen::Vector3d c = T_to.inverse() * X;
    if (c.z() <= 0.0) {
      return false;
    }
    u = K.fx * c.x() / c.z() + K.cx;
    v = K.fy * c.y() / c.z() + K.cy;
    return true;
  };
  for (int k = 0; k < frames; ++k) {
    const sim::FrameInfo info = s.next(frame);
    const auto t0 = std::chrono::steady_clock::now();
    auto r = tracker.track(frame.view());
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_TRUE(r);
    if (!r) {
      return out;
    }
    std::map<std::uint32_t, Seen> now;
    std::vector<std::uint32_t> ages;
    int surv = 0;
    for (const Track& t : *r) {
      now[t.track_id] = {t.x, t.y};
      ages.push_back(t.age);
      surv += static_cast<int>(t.age >= 30);
      if (t.age < 2) {
        first[t.track_id] = {t.x, t.y, info.T_world_cam};
        continue;
      }
      const double scale = static_cast<double>(tracker.extractor().levelScale(t.level));
      double u = 0;
      double v = 0;
      const Seen& p = prev.at(t.track_id);
      if (project(T_prev, p.x, p.y, info.T_world_cam, u, v)) {
        const double err = std::hypot(u - static_cast<double>(t.x), v - static_cast<double>(t.y));
        ++checked;
        agree += static_cast<int>(err <= 1.5 * scale);
        if (t.level <= 2) {
          ++checked_fine;
          agree_fine += static_cast<int>(err <= 1.5);
        }
      }
      const First& f = first.at(t.track_id);
      if (t.age >= 10 && project(f.T, f.x, f.y, info.T_world_cam, u, v)) {
        const double err = std::hypot(u - static_cast<double>(t.x), v - static_cast<double>(t.y));
        ++out.long_checked;
        long_agree += static_cast<int>(err <= 3.0 * scale);
      }
    }
    if (k > 0) {
      tracked_sum += tracker.stats().tracked;
      out.described += tracker.stats().described;
      out.candidates += tracker.stats().candidates;
      out.added += tracker.stats().added;
    }
    if (k >= 30 && !ages.empty()) {
      std::sort(ages.begin(), ages.end());
      medians.push_back(ages[ages.size() / 2]);
      survivors.push_back(surv);
    }
    prev = std::move(now);
    T_prev = info.T_world_cam;
  }
  auto median = [](auto v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0.0 : static_cast<double>(v[v.size() / 2]);
  };
  out.tracked_per_frame = tracked_sum / static_cast<double>(frames - 1);
  out.live_age_median = median(medians);
  out.survivors30 = median(survivors);
  out.survivors30_min =
      survivors.empty() ? 0 : *std::min_element(survivors.begin(), survivors.end());
  out.agreement = static_cast<double>(agree) / std::max(checked, 1);
  out.agreement_fine = static_cast<double>(agree_fine) / std::max(checked_fine, 1);
  out.long_agreement = static_cast<double>(long_agree) / std::max(out.long_checked, 1);
  out.ms_per_frame = 1000.0 * seconds / frames;
  out.described /= frames - 1;
  out.candidates /= frames - 1;
  out.added /= frames - 1;
  return out;
}

void print(const std::string& what, const SequenceFigures& f) {
  std::printf(
      "%-28s tracked/frame %6.1f  live age median %5.1f  age>=30 median %6.1f min %4d  "
      "agree %.3f fine %.3f  long %.3f (%d)  %.1f ms/frame  described %.0f of %.0f, added %.0f\n",
      what.c_str(), f.tracked_per_frame, f.live_age_median, f.survivors30, f.survivors30_min,
      f.agreement, f.agreement_fine, f.long_agreement, f.long_checked, f.ms_per_frame, f.described,
      f.candidates, f.added);
}

// The photometric calibration pairs frames 10-30 apart by track id: tracks must be long, many,
// and stay on their scene point. `const` and `autoexp` (seed 3), the preset's motion squeezed
// into 60 frames (as fast as the `fast` preset). Measured (defaults, x86-64): const 818 tracks
// continued per frame, median live age 17, 303 tracks of age >= 30 (min 188), agreement 98.7 %
// (levels 0-2 at 1.5 px: 96.6 %), age >= 10 against the first observation 97.4 %; autoexp
// 736, 13, 241 (min 166), 95.5 % (90.9 %), 92.9 %. Before the guided search (re-detection):
// const 236, 2, 4; autoexp 189, 1, 2.
TEST(TrackerAccuracy, TracksSimulatedSequencesLongAndConsistentlyWithTheGroundTruth) {
  const SequenceFigures c = measure("const", 3, 60, true);
  RecordProperty("const_tracked_per_frame", static_cast<int>(c.tracked_per_frame));
  RecordProperty("const_live_age_median", static_cast<int>(c.live_age_median));
  RecordProperty("const_survivors30", static_cast<int>(c.survivors30));
  RecordProperty("const_agreement_permille", static_cast<int>(1000.0 * c.agreement));
  EXPECT_GE(c.tracked_per_frame, 650.0);
  EXPECT_GE(c.live_age_median, 12.0);
  EXPECT_GE(c.survivors30, 220.0);
  EXPECT_GE(c.survivors30_min, 150);
  EXPECT_GE(c.agreement, 0.95);
  EXPECT_GE(c.agreement_fine, 0.95);
  EXPECT_GE(c.long_agreement, 0.95) << c.long_checked << " checked";
  EXPECT_GT(c.long_checked, 10000);

  // Auto-exposure: the same descriptors, FAST corners fading in and out with the brightness.
  const SequenceFigures a = measure("autoexp", 3, 60, true);
  RecordProperty("autoexp_tracked_per_frame", static_cast<int>(a.tracked_per_frame));
  RecordProperty("autoexp_live_age_median", static_cast<int>(a.live_age_median));
  RecordProperty("autoexp_survivors30", static_cast<int>(a.survivors30));
  RecordProperty("autoexp_agreement_permille", static_cast<int>(1000.0 * a.agreement));
  EXPECT_GE(a.tracked_per_frame, 550.0);
  EXPECT_GE(a.live_age_median, 9.0);
  EXPECT_GE(a.survivors30, 170.0);
  EXPECT_GE(a.agreement, 0.94);
  EXPECT_GE(a.long_agreement, 0.88) << a.long_checked << " checked";
}

// Prints the figures (not a check): --gtest_also_run_disabled_tests --gtest_filter=*Figures.
// Environment overrides for exploring: FIG_LEVELS, FIG_GUIDED, FIG_SEARCH, FIG_ADJACENT,
// FIG_REFRESH, FIG_PROBE, FIG_FRAMES.
TEST(Tracker, DISABLED_Figures) {
  TrackerConfig tc;
  auto env = [](const char* name, double fallback) {
    const char* v = std::getenv(name);  // NOLINT(concurrency-mt-unsafe): single-threaded test
    return v == nullptr ? fallback : std::atof(v);
  };
  tc.orb.levels = static_cast<int>(env("FIG_LEVELS", tc.orb.levels));
  tc.guided_radius = static_cast<float>(env("FIG_GUIDED", static_cast<double>(tc.guided_radius)));
  tc.search_radius = static_cast<float>(env("FIG_SEARCH", static_cast<double>(tc.search_radius)));
  tc.probe_tracks = static_cast<int>(env("FIG_PROBE", tc.probe_tracks));
  tc.search_adjacent_levels = env("FIG_ADJACENT", tc.search_adjacent_levels ? 1 : 0) != 0;
  tc.refresh_descriptor = env("FIG_REFRESH", tc.refresh_descriptor ? 1 : 0) != 0;
  const int frames = static_cast<int>(env("FIG_FRAMES", 60));
  for (const char* preset : {"const", "autoexp"}) {
    for (const bool compress : {false, true}) {
      print(std::string(preset) + (compress ? " compressed" : " real-speed"),
            measure(preset, 3, frames, compress, tc));
    }
  }
}

}  // namespace
}  // namespace lumaslam::features
