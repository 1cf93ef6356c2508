// The calibration feed and thread (pipeline/inline_calibration.h): the producer never waits
// (frames are skipped and counted when every record is busy), every offered frame is either
// processed or counted as dropped, lossless mode processes every frame, the thread beats and
// stops cleanly. Threaded: runs under TSan too (label tsan).
#include "pipeline/inline_calibration.h"

#include <cstdint>

#include <gtest/gtest.h>

#include "pipeline/photometric_stage.h"

namespace lumaslam::pipeline {
namespace {

constexpr int kW = 64;
constexpr int kH = 48;

InlineCalibrationConfig smallConfig() {
  InlineCalibrationConfig c;
  c.calibrator.width = kW;
  c.calibrator.height = kH;
  c.calibrator.max_tracks = 16;
  c.calibrator.history = 8;
  c.calibrator.vignette_gap = 4;
  c.calibrator.response_max_gap = 2;
  c.calibrator.response_sets = 2;
  c.calibrator.vignette_sets = 2;
  c.calibrator.pairs_per_set = std::size_t{16} * 9;
  c.records = 4;
  return c;
}

void fill(photometric::CalibrationFrame& f, std::uint64_t seq) {
  f.sequence = seq;
  f.t_s = static_cast<double>(seq) / 30.0;
  f.exposure_ms = 10.0;
  f.exposure_known = true;
  f.raw.fill(static_cast<std::uint8_t>(seq));
  f.tracks.resize(4);
  for (std::size_t i = 0; i < f.tracks.size(); ++i) {
    f.tracks[i] = {static_cast<std::uint32_t>(seq * 4 + i), 10.0F, 10.0F, 0};
  }
}

struct Fixture {
  PhotometricStage stage;
  InlineCalibration cal;
  explicit Fixture(const InlineCalibrationConfig& c) {
    EXPECT_TRUE(stage.configure({kW, kH, std::nullopt, std::nullopt}).has_value());
    EXPECT_TRUE(cal.configure(c, std::nullopt, stage).has_value());
  }
};

TEST(InlineCalibration, ProducerSkipsInsteadOfWaitingWhenEveryRecordIsBusy) {
  Fixture f(smallConfig());  // thread not started: nothing is consumed
  int offered = 0;
  for (std::uint64_t i = 0; i < 10; ++i) {
    photometric::CalibrationFrame* r = f.cal.beginFrame();
    if (r != nullptr) {
      fill(*r, i);
      f.cal.commitFrame();
      ++offered;
    }
  }
  const CalibrationSnapshot s = f.cal.snapshot();
  EXPECT_EQ(offered, 4);  // the four records
  EXPECT_EQ(s.frames_offered, 4U);
  EXPECT_EQ(s.skipped_no_record, 6U);
  EXPECT_EQ(s.frames_processed, 0U);
  // Started, the calibrator drains what waits; stop() processes the rest before joining.
  ASSERT_TRUE(f.cal.start().has_value());
  f.cal.stop();
  EXPECT_EQ(f.cal.snapshot().frames_processed, 4U);
  EXPECT_EQ(f.cal.calibrator().stats().frames, 4U);
}

TEST(InlineCalibration, EveryOfferedFrameIsProcessedOrCountedAsDropped) {
  Fixture f(smallConfig());
  ASSERT_TRUE(f.cal.start().has_value());
  const std::uint64_t beat0 = f.cal.heartbeat();
  for (std::uint64_t i = 0; i < 3000; ++i) {
    if (photometric::CalibrationFrame* r = f.cal.beginFrame()) {
      fill(*r, i);
      f.cal.commitFrame();
    }
  }
  f.cal.stop();
  const CalibrationSnapshot s = f.cal.snapshot();
  EXPECT_EQ(s.frames_offered + s.skipped_no_record, 3000U);
  EXPECT_EQ(s.frames_processed + s.dropped_oldest, s.frames_offered);
  EXPECT_EQ(f.cal.calibrator().stats().frames, s.frames_processed);
  EXPECT_GT(f.cal.heartbeat(), beat0);
  EXPECT_FALSE(f.cal.running());
}

TEST(InlineCalibration, LosslessModeProcessesEveryFrame) {
  InlineCalibrationConfig c = smallConfig();
  c.lossless = true;
  Fixture f(c);
  ASSERT_TRUE(f.cal.start().has_value());
  for (std::uint64_t i = 0; i < 500; ++i) {
    photometric::CalibrationFrame* r = f.cal.beginFrame();
    ASSERT_NE(r, nullptr);
    fill(*r, i);
    f.cal.commitFrame();
  }
  f.cal.stop();
  const CalibrationSnapshot s = f.cal.snapshot();
  EXPECT_EQ(s.frames_offered, 500U);
  EXPECT_EQ(s.frames_processed, 500U);
  EXPECT_EQ(s.skipped_no_record + s.dropped_oldest, 0U);
}

TEST(InlineCalibration, SynchronousModeProcessesOnTheCallingThread) {
  InlineCalibrationConfig c = smallConfig();
  c.synchronous = true;
  Fixture f(c);
  ASSERT_TRUE(f.cal.start().has_value());  // no thread
  EXPECT_FALSE(f.cal.running());
  for (std::uint64_t i = 0; i < 20; ++i) {
    photometric::CalibrationFrame* r = f.cal.beginFrame();
    ASSERT_NE(r, nullptr);
    fill(*r, i);
    f.cal.commitFrame();
    EXPECT_EQ(f.cal.snapshot().frames_processed, i + 1);
  }
}

TEST(InlineCalibration, RejectsABadConfig) {
  InlineCalibrationConfig c = smallConfig();
  c.records = 1;
  PhotometricStage stage;
  ASSERT_TRUE(stage.configure({kW, kH, std::nullopt, std::nullopt}).has_value());
  InlineCalibration cal;
  EXPECT_FALSE(cal.configure(c, std::nullopt, stage).has_value());
  c = smallConfig();
  c.calibrator.vignette_gap = 8;  // not below the history
  EXPECT_FALSE(cal.configure(c, std::nullopt, stage).has_value());
}

}  // namespace
}  // namespace lumaslam::pipeline
