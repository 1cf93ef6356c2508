// The stages called directly, with no threads: photometric LUT/vignette, pyramid, histogram.
#include <array>
#include <cmath>

#include <gtest/gtest.h>

#include "pipeline/frame_pool.h"
#include "pipeline/latency_histogram.h"
#include "pipeline/photometric_stage.h"

namespace lumaslam::pipeline {
namespace {

std::unique_ptr<FramePool> makePool(int w, int h, int levels) {
  auto pool = FramePool::create({2, w, h, levels});
  EXPECT_TRUE(pool.has_value());
  return std::move(*pool);
}

TEST(PhotometricStage, IdentityLutCopiesIntensities) {
  auto pool = makePool(32, 16, 1);
  FrameSlot& slot = pool->slot(0);
  for (int y = 0; y < 16; ++y) {
    for (int x = 0; x < 32; ++x) {
      slot.raw(x, y) = static_cast<std::uint8_t>(x * 8 + y);
    }
  }
  PhotometricStage stage;
  ASSERT_TRUE(stage.configure({32, 16, std::nullopt, std::nullopt}).has_value());
  EXPECT_EQ(stage.process(slot), StageResult::Forward);
  for (int y = 0; y < 16; ++y) {
    for (int x = 0; x < 32; ++x) {
      EXPECT_FLOAT_EQ(slot.image()(x, y), static_cast<float>(slot.raw(x, y)));
    }
  }
}

TEST(PhotometricStage, AppliesInverseResponseAndVignette) {
  auto pool = makePool(8, 8, 1);
  FrameSlot& slot = pool->slot(0);
  slot.raw.fill(10);
  slot.raw(3, 4) = 200;
  std::array<float, 256> g{};
  for (int m = 0; m < 256; ++m) {
    g[static_cast<std::size_t>(m)] = std::sqrt(static_cast<float>(m));
  }
  ImageF32 inv_v(8, 8);
  inv_v.fill(1.0F);
  inv_v(3, 4) = 2.0F;
  PhotometricStage stage;
  ASSERT_TRUE(stage.configure({8, 8, g, std::move(inv_v)}).has_value());
  ASSERT_EQ(stage.process(slot), StageResult::Forward);
  // g is normalised to 0..255 (g(255) = sqrt(255) in the table's units).
  const float unit = 255.0F / std::sqrt(255.0F);
  EXPECT_FLOAT_EQ(slot.image()(0, 0), std::sqrt(10.0F) * unit);
  EXPECT_FLOAT_EQ(slot.image()(3, 4), std::sqrt(200.0F) * unit * 2.0F);
}

TEST(PhotometricStage, NormalisesByExposureRelativeToTheFirstFrame) {
  auto pool = makePool(4, 4, 1);
  FrameSlot& slot = pool->slot(0);
  slot.raw.fill(100);
  PhotometricStage stage;
  PhotometricConfig cfg{4, 4, std::nullopt, std::nullopt};
  cfg.normalize_exposure = true;
  ASSERT_TRUE(stage.configure(std::move(cfg)).has_value());
  slot.meta.exposure_us = 10'000.0F;
  ASSERT_EQ(stage.process(slot), StageResult::Forward);
  EXPECT_FLOAT_EQ(slot.image()(1, 1), 100.0F);
  slot.meta.exposure_us = 20'000.0F;  // twice the light: half the value per unit exposure
  ASSERT_EQ(stage.process(slot), StageResult::Forward);
  EXPECT_FLOAT_EQ(slot.image()(1, 1), 50.0F);
  slot.meta.flags |= FlagExposureUnknown;  // unknown: the last known exposure holds
  slot.meta.exposure_us = 1.0F;
  ASSERT_EQ(stage.process(slot), StageResult::Forward);
  EXPECT_FLOAT_EQ(slot.image()(1, 1), 50.0F);
}

TEST(PhotometricStage, SwapsToPublishedTablesBetweenFrames) {
  auto pool = makePool(4, 4, 1);
  FrameSlot& slot = pool->slot(0);
  slot.raw.fill(100);
  PhotometricStage stage;
  ASSERT_TRUE(stage.configure({4, 4, std::nullopt, std::nullopt}).has_value());
  ASSERT_EQ(stage.process(slot), StageResult::Forward);
  const std::uint64_t v0 = slot.meta.correction_version;
  photometric::CorrectionTables& next = stage.corrections().back();
  for (float& e : next.lut) {
    e = 7.0F;
  }
  next.has_vignette = true;
  next.inverse_vignette.fill(2 * 4096);  // 1 / V = 2 (4.12 fixed point)
  next.version = v0 + 1;
  EXPECT_FLOAT_EQ(slot.image()(0, 0), 100.0F);  // nothing changes before publish + next frame
  stage.corrections().publish();
  ASSERT_EQ(stage.process(slot), StageResult::Forward);
  EXPECT_FLOAT_EQ(slot.image()(0, 0), 14.0F);
  EXPECT_EQ(slot.meta.correction_version, v0 + 1);
  EXPECT_EQ(stage.swaps(), 1U);
}

TEST(PhotometricStage, RejectsMismatchedVignetteAndFrames) {
  PhotometricStage stage;
  EXPECT_FALSE(stage.configure({8, 8, std::nullopt, ImageF32(4, 4)}).has_value());
  ASSERT_TRUE(stage.configure({8, 8, std::nullopt, std::nullopt}).has_value());
  auto pool = makePool(16, 16, 1);
  EXPECT_EQ(stage.process(pool->slot(0)), StageResult::Error);
}

TEST(PyramidStage, BuildsCoarserLevelsFromLevel0) {
  auto pool = makePool(32, 32, 3);
  FrameSlot& slot = pool->slot(0);
  ImageView<float> l0 = slot.image();
  for (int y = 0; y < 32; ++y) {
    for (int x = 0; x < 32; ++x) {
      l0(x, y) = static_cast<float>(x);
    }
  }
  PyramidStage stage;
  ASSERT_EQ(stage.process(slot), StageResult::Forward);
  EXPECT_FLOAT_EQ(slot.pyramid.level(1)(0, 0), 0.5F);  // mean of 0,1,0,1
  EXPECT_FLOAT_EQ(slot.pyramid.level(2)(1, 1), 5.5F);  // columns 4..7
}

TEST(LatencyHistogram, QuantilesWithinBinError) {
  LatencyHistogram h;
  EXPECT_EQ(h.p50Ns(), 0);
  for (int i = 1; i <= 1000; ++i) {
    h.record(static_cast<std::int64_t>(i) * 1000);  // 1 µs .. 1 ms
  }
  EXPECT_EQ(h.count(), 1000U);
  const double p50 = static_cast<double>(h.p50Ns());
  const double p99 = static_cast<double>(h.p99Ns());
  EXPECT_GE(p50, 500'000.0);
  EXPECT_LE(p50, 500'000.0 * 1.125);
  EXPECT_GE(p99, 990'000.0);
  EXPECT_LE(p99, 1'000'000.0);  // capped at the max
  EXPECT_EQ(h.maxNs(), 1'000'000);
  EXPECT_NEAR(h.meanNs(), 500'500.0, 1.0);
}

TEST(LatencyHistogram, BinsAreMonotoneAndCoverTheRange) {
  int last = -1;
  for (std::uint64_t v : {0ULL, 1ULL, 7ULL, 8ULL, 9ULL, 15ULL, 16ULL, 1000ULL, 1ULL << 40, ~0ULL}) {
    const int b = LatencyHistogram::binOf(v);
    EXPECT_GT(b, last);
    EXPECT_LT(b, LatencyHistogram::kBins);
    EXPECT_GE(LatencyHistogram::upperEdge(b), v);
    last = b;
  }
}

}  // namespace
}  // namespace lumaslam::pipeline
