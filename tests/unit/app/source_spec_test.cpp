// --source parsing (app/source_spec.h) and the sim source's own PRESET[:SEED[:FRAMES]].
#include "app/source_spec.h"

#include <algorithm>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "app/sim_source.h"
#include "pipeline/frame.h"

namespace lumaslam::app {
namespace {

using ::testing::HasSubstr;

TEST(SourceSpec, KindsAndLocations) {
  auto s = parseSourceSpec("sim:autoexp:2:600");
  ASSERT_TRUE(s);
  EXPECT_EQ(s->kind, SourceSpec::Kind::Sim);
  EXPECT_EQ(s->location, "autoexp:2:600");
  s = parseSourceSpec("dataset:/x");
  ASSERT_TRUE(s);
  EXPECT_EQ(s->kind, SourceSpec::Kind::Dataset);
  EXPECT_THAT(parseSourceSpec("ftp:/x").error().message, HasSubstr("sim:PRESET[:SEED[:FRAMES]]"));
  EXPECT_THAT(parseSourceSpec("sim:").error().message, HasSubstr("nothing after"));
}

TEST(SimSourceSpec, PresetSeedAndFrames) {
  auto s = parseSimSourceSpec("autoexp");
  ASSERT_TRUE(s);
  EXPECT_EQ(s->preset, "autoexp");
  EXPECT_EQ(s->seed, 1U);
  EXPECT_EQ(s->frames, 0);
  s = parseSimSourceSpec("lowtex:7:120");
  ASSERT_TRUE(s);
  EXPECT_EQ(s->preset, "lowtex");
  EXPECT_EQ(s->seed, 7U);
  EXPECT_EQ(s->frames, 120);
  for (const char* bad :
       {"autoexp:", "autoexp:x", "autoexp:1:0", "autoexp:1:-5", "autoexp:1:2:3"}) {
    EXPECT_FALSE(parseSimSourceSpec(bad)) << bad;
  }
}

// The source renders what the pipeline asks: under external exposure each frame carries the
// exposure last requested (clamped to the frame period), in its metadata and its truth.
TEST(SimSource, RendersTheRequestedExposure) {
  auto src = SimSource::create({"const", 1, 4}, true);
  ASSERT_TRUE(src) << src.error().message;
  ASSERT_TRUE((*src)->controlsExposure());
  pipeline::FrameSlot slot;
  slot.raw.resize((*src)->width(), (*src)->height());
  const double asked[] = {2000.0, 8000.0, 90000.0};
  ASSERT_EQ(*(*src)->next(slot), pipeline::SourceStatus::Frame);
  double mean_prev = 0.0;
  for (const double us : asked) {
    (*src)->requestExposure(us);
    ASSERT_EQ(*(*src)->next(slot), pipeline::SourceStatus::Frame);
    EXPECT_NEAR(static_cast<double>(slot.meta.exposure_us), std::min(us, 1e6 / 30.0), 1.0);
    double sum = 0.0;
    for (std::size_t i = 0; i < slot.raw.pixelCount(); ++i) {
      sum += slot.raw.data()[i];
    }
    const double mean = sum / static_cast<double>(slot.raw.pixelCount());
    EXPECT_GT(mean, mean_prev) << "a longer exposure is brighter";
    mean_prev = mean;
  }
  EXPECT_EQ(*(*src)->next(slot), pipeline::SourceStatus::EndOfStream);
  auto own = SimSource::create({"const", 1, 4}, false);
  ASSERT_TRUE(own);
  EXPECT_FALSE((*own)->controlsExposure());
}

}  // namespace
}  // namespace lumaslam::app
