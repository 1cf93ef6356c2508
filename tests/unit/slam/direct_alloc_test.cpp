// Zero heap allocations in the direct part after configure() (DESIGN.md §2): point selection,
// gradient pyramid build, setReference() and track() over simulated frames. This binary links
// lumaslam_alloc_counter (pipeline/alloc_counter.h); in sanitizer builds it skips.
#include <cstdint>
#include <vector>

#include <gtest/gtest.h>

#include "direct_fixture.h"
#include "pipeline/alloc_counter.h"
#include "slam/direct/direct_tracker.h"
#include "slam/direct/pixel_selector.h"

namespace lumaslam::direct {
namespace {

TEST(DirectAlloc, SelectBuildReferenceAndTrackAllocateNothingAfterConfigure) {
  if (!alloc::available()) {
    GTEST_SKIP() << "allocation counter unavailable (sanitizer build)";
  }
  testing::SimFrames sim("const", 1, 4, 320);
  ASSERT_TRUE(sim.ok());
  const int w = sim.width();
  const int h = sim.height();
  PixelSelector sel;
  ASSERT_TRUE(sel.configure(w, h, SelectorConfig{}));
  DirectTracker tracker;
  ASSERT_TRUE(tracker.configure({}, sim.camera(), w, h));
  GradientPyramid gp;
  gp.allocate(w, h, sim.pyramid(0).levels());
  std::vector<Candidate> cand(4000);
  std::vector<ReferencePoint> pts(4000);
  const std::vector<float> corners = {40.0F, 50.0F, 100.0F, 120.0F};
  // Depths are not needed to count allocations: a plane at 2 m.
  const std::uint64_t before = alloc::threadCount();
  std::size_t n_pts = 0;
  for (int i = 0; i < sim.frames(); ++i) {
    gp.build(sim.pyramid(i));
    if (i == 0) {
      const int n = sel.select(sim.image(0), corners, cand);
      for (int k = 0; k < n; ++k) {
        pts[static_cast<std::size_t>(k)] = {cand[static_cast<std::size_t>(k)].x,
                                            cand[static_cast<std::size_t>(k)].y, 0.5F};
      }
      n_pts = static_cast<std::size_t>(n);
      tracker.setReference(gp, std::span<const ReferencePoint>(pts.data(), n_pts));
      continue;
    }
    const SE3d guesses[] = {SE3d(), SE3d()};
    const TrackResult r = tracker.track(gp, guesses, {}, AffinePrior{});
    EXPECT_GT(r.points_used, 0);
  }
  EXPECT_GT(n_pts, 100U);
  EXPECT_EQ(alloc::threadCount() - before, 0U);
}

}  // namespace
}  // namespace lumaslam::direct
