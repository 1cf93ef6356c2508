// The front end's feature tracking (pipeline/frontend_stage.h) with the inline calibration, on
// the full frame and on the frame halved (the embedded preset): tracks are reported in
// full-frame pixels either way, to the calibration and to the SLAM. Asserts, on a frame shifted
// by a known whole number of pixels, that both sets of tracks move by that shift in full-frame
// pixels and cover the whole frame; that halved tracks sit at the centres of the full-frame
// pixel blocks they stand for, at the full frame's level of their scale; that without a
// calibration nothing is halved; and that an odd size cannot be halved.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <unordered_map>
#include <vector>

#include <gtest/gtest.h>

#include "pipeline/frame_pool.h"
#include "pipeline/frontend_stage.h"
#include "pipeline/inline_calibration.h"
#include "slam/features/feature_tracker.h"

namespace lumaslam::pipeline {
namespace {

constexpr int kW = 640;
constexpr int kH = 480;

// A scene of random shaded rectangles (corners at many scales) on a mid grey, with mild noise,
// larger than the frame by `kPad` on every side.
constexpr int kPad = 32;
ImageU8 scene() {
  ImageU8 s(kW + 2 * kPad, kH + 2 * kPad);
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> grey(20, 235);
  std::fill(s.data(), s.data() + s.pixelCount(), std::uint8_t{128});
  for (int r = 0; r < 900; ++r) {
    const int w = std::uniform_int_distribution<int>(6, 48)(rng);
    const int h = std::uniform_int_distribution<int>(6, 48)(rng);
    const int x0 = std::uniform_int_distribution<int>(0, s.width() - w)(rng);
    const int y0 = std::uniform_int_distribution<int>(0, s.height() - h)(rng);
    // Each with its own ramp, so that rectangles of one size do not look alike.
    const int g = grey(rng);
    const int gx = std::uniform_int_distribution<int>(-3, 3)(rng);
    const int gy = std::uniform_int_distribution<int>(-3, 3)(rng);
    for (int y = y0; y < y0 + h; ++y) {
      for (int x = x0; x < x0 + w; ++x) {
        s.view().row(y)[x] =
            static_cast<std::uint8_t>(std::clamp(g + gx * (x - x0) + gy * (y - y0), 0, 255));
      }
    }
  }
  std::uniform_int_distribution<int> noise(-2, 2);
  for (std::size_t i = 0; i < s.pixelCount(); ++i) {
    s.data()[i] = static_cast<std::uint8_t>(std::clamp(s.data()[i] + noise(rng), 0, 255));
  }
  return s;
}

// A feature is located to a pixel of its pyramid level, which the shift does not move by a whole
// number of pixels on levels 1-3: 1.2^3 = 1.7 px there, twice that on the halved frame.
constexpr double kTol = 3.5;

// The frame whose top-left pixel is scene pixel (kPad + ox, kPad + oy).
void crop(const ImageU8& s, int ox, int oy, ImageU8& out) {
  for (int y = 0; y < kH; ++y) {
    const std::uint8_t* src = s.view().row(y + kPad + oy) + kPad + ox;
    std::copy(src, src + kW, out.view().row(y));
  }
}

// Keeps a copy of the tracks of every frame offered to the calibration.
class Recorder final : public CalibrationFeed {
 public:
  Recorder() { frame_.reserve(kW, kH, 1000); }
  photometric::CalibrationFrame* beginFrame() override { return &frame_; }
  void commitFrame() override { offered.push_back(frame_.tracks); }
  void frameHandled(std::uint64_t /*sequence*/) override { ++handled; }

  std::vector<std::vector<photometric::TrackObservation>> offered;
  int handled = 0;

 private:
  photometric::CalibrationFrame frame_;
};

struct Shifted {
  int common = 0;   // tracks seen in both frames
  int within = 0;   // of those, displaced by the shift to within kTol
  double dx = 0.0;  // median displacement, full-frame px
  double dy = 0.0;
  float max_x = 0.0F;  // extent of the first frame's tracks
  float max_y = 0.0F;
  int min_level = 1000;
};

// (id, x, y, level) of one frame's tracks.
struct Obs {
  std::uint32_t id;
  float x;
  float y;
  int level;
};

Shifted compare(const std::vector<Obs>& a, const std::vector<Obs>& b, int sx, int sy) {
  Shifted out;
  std::unordered_map<std::uint32_t, Obs> first;
  for (const Obs& o : a) {
    first[o.id] = o;
    out.max_x = std::max(out.max_x, o.x);
    out.max_y = std::max(out.max_y, o.y);
    out.min_level = std::min(out.min_level, o.level);
  }
  std::vector<double> dxs;
  std::vector<double> dys;
  for (const Obs& o : b) {
    const auto it = first.find(o.id);
    if (it == first.end()) {
      continue;
    }
    const double dx = static_cast<double>(o.x - it->second.x);
    const double dy = static_cast<double>(o.y - it->second.y);
    dxs.push_back(dx);
    dys.push_back(dy);
    if (std::hypot(dx - sx, dy - sy) <= kTol) {
      ++out.within;
    }
  }
  out.common = static_cast<int>(dxs.size());
  if (!dxs.empty()) {
    const auto mid = static_cast<std::ptrdiff_t>(dxs.size() / 2);
    std::nth_element(dxs.begin(), dxs.begin() + mid, dxs.end());
    std::nth_element(dys.begin(), dys.begin() + mid, dys.end());
    out.dx = dxs[static_cast<std::size_t>(mid)];
    out.dy = dys[static_cast<std::size_t>(mid)];
  }
  return out;
}

features::TrackerConfig trackerConfig() {
  features::TrackerConfig tc;
  tc.orb.max_features = 600;
  tc.max_tracks = 600;
  return tc;
}

FrontEndConfig frontEndConfig(int downscale) {
  FrontEndConfig fe;
  fe.width = kW;
  fe.height = kH;
  fe.build_pyramid = false;
  fe.tracker = trackerConfig();
  fe.downscale = downscale;
  return fe;
}

// Tracks frame A (scene offset (0, 0)) then frame B (offset (-sx, -sy): the scene moves by
// (+sx, +sy) in the image) and measures how the tracks seen in both moved: those the
// calibration got, and the SLAM's (FrameSlot::tracks).
std::pair<Shifted, Shifted> track(int downscale, int sx, int sy) {
  auto pool = FramePool::create({2, kW, kH, 1, 1000});
  EXPECT_TRUE(pool.has_value());
  if (!pool) {
    return {};
  }
  FrameSlot& slot = (*pool)->slot(0);
  Recorder feed;
  FrontEndStage frontend;
  EXPECT_TRUE(frontend.configure(frontEndConfig(downscale), &feed));
  EXPECT_EQ(frontend.downscale(), downscale);
  const ImageU8 s = scene();
  std::vector<Obs> slam[2];
  for (int f = 0; f < 2; ++f) {
    crop(s, f == 0 ? 0 : -sx, f == 0 ? 0 : -sy, slot.raw);
    slot.meta.sequence = static_cast<std::uint64_t>(f);
    EXPECT_EQ(frontend.process(slot), StageResult::Forward);
    EXPECT_TRUE(slot.tracks_valid);
    for (std::uint32_t i = 0; i < slot.num_tracks; ++i) {
      slam[f].push_back({slot.tracks[i].track_id, slot.tracks[i].x, slot.tracks[i].y, 0});
    }
  }
  EXPECT_EQ(feed.handled, 2);
  EXPECT_EQ(feed.offered.size(), 2U);
  if (feed.offered.size() != 2) {
    return {};
  }
  std::vector<Obs> cal[2];
  for (int f = 0; f < 2; ++f) {
    for (const auto& t : feed.offered[static_cast<std::size_t>(f)]) {
      cal[f].push_back({t.track_id, t.x, t.y, t.level});
    }
  }
  return {compare(cal[0], cal[1], sx, sy), compare(slam[0], slam[1], sx, sy)};
}

void expectShifted(const Shifted& r, int sx, int sy) {
  EXPECT_GE(r.common, 150);
  EXPECT_GE(r.within, r.common * 9 / 10);
  EXPECT_NEAR(r.dx, sx, 0.25);
  EXPECT_NEAR(r.dy, sy, 0.25);
  // Full-frame coordinates: the tracks reach across the frame, not over its top-left quarter.
  EXPECT_GT(r.max_x, 0.85F * kW);
  EXPECT_GT(r.max_y, 0.85F * kH);
  EXPECT_LT(r.max_x, static_cast<float>(kW));
  EXPECT_LT(r.max_y, static_cast<float>(kH));
}

TEST(FrontEnd, TracksMoveByTheShiftInFullFramePixelsWhetherHalvedOrNot) {
  for (const int downscale : {0, 1}) {
    SCOPED_TRACE(downscale);
    // An even shift is a whole number of half-frame pixels too: the halved frames are then an
    // exact shift of each other, as the full ones are.
    const auto [cal, slam] = track(downscale, 8, -6);
    {
      SCOPED_TRACE("calibration");
      expectShifted(cal, 8, -6);
      // Halved, the finest level is the full frame's level 4 (1.2^4 = 2.07).
      EXPECT_EQ(cal.min_level, downscale == 1 ? 4 : 0);
    }
    {
      SCOPED_TRACE("slam");
      expectShifted(slam, 8, -6);
    }
  }
}

// A frame whose 2x2 blocks are each one pixel of a half-size image H halves to H exactly. A
// feature the tracker finds at pixel (u, v) of H is then at the centre of block (u, v), at
// full-frame pixel (2u + 0.5, 2v + 0.5): the pyramid's pixel-centre convention.
TEST(FrontEnd, HalvedTracksAreAtTheCentresOfTheFullFrameBlocks) {
  const ImageU8 s = scene();
  ImageU8 half(kW / 2, kH / 2);
  for (int y = 0; y < kH / 2; ++y) {
    std::copy(s.view().row(y), s.view().row(y) + kW / 2, half.view().row(y));
  }
  auto pool = FramePool::create({2, kW, kH, 1, 1000});
  ASSERT_TRUE(pool.has_value());
  FrameSlot& slot = (*pool)->slot(0);
  for (int y = 0; y < kH; ++y) {
    for (int x = 0; x < kW; ++x) {
      slot.raw.view().row(y)[x] = half.view().row(y / 2)[x / 2];
    }
  }
  Recorder feed;
  FrontEndStage frontend;
  ASSERT_TRUE(frontend.configure(frontEndConfig(1), &feed));
  ASSERT_EQ(frontend.process(slot), StageResult::Forward);
  ASSERT_EQ(feed.offered.size(), 1U);
  const auto& got = feed.offered[0];
  features::FeatureTracker direct;
  ASSERT_TRUE(direct.configure(kW / 2, kH / 2, halvedTrackerConfig(trackerConfig())));
  auto tracks = direct.track(half.view());
  ASSERT_TRUE(tracks.has_value());
  ASSERT_EQ(got.size(), tracks->size());
  ASSERT_GE(got.size(), 200U);
  for (std::size_t i = 0; i < got.size(); ++i) {
    EXPECT_FLOAT_EQ(got[i].x, 2.0F * (*tracks)[i].x + 0.5F);
    EXPECT_FLOAT_EQ(got[i].y, 2.0F * (*tracks)[i].y + 0.5F);
    EXPECT_EQ(got[i].level, (*tracks)[i].level + 4);
  }
}

// Without a calibration the tracks only initialise the SLAM: on the full frame.
TEST(FrontEnd, WithoutACalibrationNothingIsHalved) {
  FrontEndStage frontend;
  ASSERT_TRUE(frontend.configure(frontEndConfig(1), nullptr));
  EXPECT_EQ(frontend.downscale(), 0);
}

TEST(FrontEnd, HalvingDropsTheLevelsItCoversAndRejectsAnOddSize) {
  features::TrackerConfig full;
  full.orb.levels = 8;
  full.orb.scale_factor = 1.2F;
  EXPECT_EQ(levelsPerHalving(1.2F), 4);  // 1.2^4 = 2.07
  EXPECT_EQ(levelsPerHalving(2.0F), 1);
  const features::TrackerConfig h = halvedTrackerConfig(full);
  EXPECT_EQ(h.orb.levels, 4);
  EXPECT_EQ(h.new_track_cell, full.new_track_cell / 2);
  FrontEndConfig fe = frontEndConfig(1);
  fe.width = 641;
  Recorder feed;
  FrontEndStage frontend;
  const auto r = frontend.configure(fe, &feed);
  ASSERT_FALSE(r.has_value());
  EXPECT_NE(r.error().message.find("even"), std::string::npos) << r.error().message;
}

}  // namespace
}  // namespace lumaslam::pipeline
