// Zero heap allocations on the feature front end after warm-up (DESIGN.md §2).
//
// This binary links lumaslam_alloc_counter (pipeline/alloc_counter.h), which replaces operator
// new/delete and malloc & co. One warm-up frame, then extract(), matchWindowed(), matchAll() and
// track() over frames of a moving textured scene must not allocate. In sanitizer builds the
// counter is a no-op and the test skips.
#include <cstdint>
#include <vector>

#include <gtest/gtest.h>

#include "pipeline/alloc_counter.h"
#include "slam/features/feature_tracker.h"
#include "test_images.h"

namespace lumaslam::features {
namespace {

TEST(FeaturesAlloc, CounterCounts) {
  if (!alloc::available()) {
    GTEST_SKIP() << "allocation counter unavailable (sanitizer build)";
  }
  const std::uint64_t before = alloc::threadCount();
  std::vector<int> v(100);
  asm volatile("" : : "g"(v.data()) : "memory");
  EXPECT_GE(alloc::threadCount() - before, 1U);
}

TEST(FeaturesAlloc, ExtractMatchAndTrackAllocateNothingAfterWarmUp) {
  if (!alloc::available()) {
    GTEST_SKIP() << "allocation counter unavailable (sanitizer build)";
  }
  constexpr int kFrames = 6;
  const ImageU8 big = testing::texture(640 + 4 * kFrames, 480 + 3 * kFrames, 31);
  std::vector<ImageU8> frames;
  for (int k = 0; k < kFrames; ++k) {
    ImageU8 f(640, 480);
    for (int y = 0; y < 480; ++y) {
      for (int x = 0; x < 640; ++x) {
        f(x, y) = big(x + 4 * k, y + 3 * k);
      }
    }
    frames.push_back(std::move(f));
  }
  FeatureTracker tracker;
  ASSERT_TRUE(tracker.configure(640, 480, TrackerConfig{}));
  OrbExtractor extractor;
  ASSERT_TRUE(extractor.configure(640, 480, OrbConfig{}));
  Matcher matcher;
  ASSERT_TRUE(matcher.configure(640, 480, 1000));
  std::vector<Feature> prev(1000);  // the previous frame's features, copied without allocating
  std::size_t n_prev = 0;

  // Warm-up frame (nothing is expected to allocate here either, but only later counts).
  ASSERT_TRUE(tracker.track(frames[0].view()));
  auto f0 = extractor.extract(frames[0].view());
  ASSERT_TRUE(f0);
  std::copy(f0->begin(), f0->end(), prev.begin());
  n_prev = f0->size();

  const std::uint64_t before = alloc::threadCount();
  std::size_t work = 0;
  for (int k = 1; k < kFrames; ++k) {
    auto t = tracker.track(frames[static_cast<std::size_t>(k)].view());
    auto f = extractor.extract(frames[static_cast<std::size_t>(k)].view());
    if (!t || !f) {
      break;
    }
    const std::span<const Feature> q(prev.data(), n_prev);
    work += t->size() + matcher.matchWindowed(q, *f, 15.0F, MatchConfig{}).size() +
            matcher.matchAll(q.first(200), *f, MatchConfig{}).size();
    std::copy(f->begin(), f->end(), prev.begin());
    n_prev = f->size();
  }
  const std::uint64_t allocations = alloc::threadCount() - before;
  EXPECT_EQ(allocations, 0U);
  EXPECT_GT(work, 1000U);
  EXPECT_GT(tracker.stats().tracked, 100);
}

}  // namespace
}  // namespace lumaslam::features
