// Inverse-depth tracing along the epipolar line (slam/direct/immature_point.h) on simulated
// frames with their true relative poses: the intervals it finds contain the true inverse depth,
// narrow with a second, wider-baseline frame, and nothing is learned without parallax.
#include "slam/direct/immature_point.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include <gtest/gtest.h>

#include "direct_fixture.h"
#include "slam/direct/pixel_selector.h"

namespace lumaslam::direct {
namespace {

struct TraceSummary {
  int traced = 0;
  int good = 0;
  int skipped = 0;
  int contains = 0;             // good intervals holding the true inverse depth
  std::vector<double> rel_err;  // |midpoint - truth| / truth of the good ones
  std::vector<double> width;    // (max - min) / truth of the good ones
};

class Tracing : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { shared = new testing::SimFrames("const", 3, 9, 320); }
  static void TearDownTestSuite() {
    delete shared;
    shared = nullptr;
  }
  static std::vector<ImmaturePoint> points() {
    PixelSelector sel;
    SelectorConfig cfg;
    cfg.target = 800;
    EXPECT_TRUE(sel.configure(shared->width(), shared->height(), cfg));
    std::vector<Candidate> c(2000);
    const int n = sel.select(shared->image(0), {}, c);
    std::vector<ImmaturePoint> out;
    for (int k = 0; k < n; ++k) {
      ImmaturePoint p;
      if (p.init(shared->gradients(0), c[static_cast<std::size_t>(k)].x,
                 c[static_cast<std::size_t>(k)].y)) {
        out.push_back(p);
      }
    }
    return out;
  }
  // Traces every point (or only those with a bounded interval) into frame j with the true pose.
  static TraceSummary traceAll(std::vector<ImmaturePoint>& pts, int j, bool only_bounded) {
    TraceSummary out;
    for (ImmaturePoint& p : pts) {
      if (only_bounded && !p.bounded()) {
        continue;
      }
      ++out.traced;
      const TraceStatus s = p.trace(shared->gradients(j), shared->camera(), shared->relative(j, 0),
                                    {}, TraceConfig{});
      out.skipped += s == TraceStatus::Skipped ? 1 : 0;
      if (s != TraceStatus::Good) {
        continue;
      }
      ++out.good;
      const double truth =
          shared->idepth(0, static_cast<double>(p.u()), static_cast<double>(p.v()));
      const auto lo = static_cast<double>(p.idepthMin());
      const auto hi = static_cast<double>(p.idepthMax());
      out.contains += (truth >= lo && truth <= hi) ? 1 : 0;
      out.rel_err.push_back(std::abs(0.5 * (lo + hi) - truth) / truth);
      out.width.push_back((hi - lo) / truth);
    }
    return out;
  }
  static testing::SimFrames* shared;
};
testing::SimFrames* Tracing::shared = nullptr;

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

TEST_F(Tracing, IntervalsHoldTheTrueInverseDepthAndNarrowWithBaseline) {
  ASSERT_TRUE(shared->ok());
  std::vector<ImmaturePoint> pts = points();
  ASSERT_GT(pts.size(), 500U);
  // First trace: frame 4 (~6 cm baseline), from an unbounded interval.
  const TraceSummary t1 = traceAll(pts, 4, /*only_bounded=*/false);
  const auto n = static_cast<double>(pts.size());
  std::printf("trace 1: %d good of %zu, %d hold the truth, median rel. error %.4f, width %.4f\n",
              t1.good, pts.size(), t1.contains, median(t1.rel_err), median(t1.width));
  EXPECT_GT(t1.good, 0.6 * n) << "good traces of " << pts.size();
  EXPECT_GT(t1.contains, 0.8 * t1.good) << "intervals holding the truth";
  EXPECT_LT(median(t1.rel_err), 0.1);
  // Second trace: frame 8 (twice the baseline), from the bounded intervals. Skipped: the
  // interval already spans less than min_search_px there.
  const TraceSummary t2 = traceAll(pts, 8, /*only_bounded=*/true);
  std::printf(
      "trace 2: %d bounded, %d good, %d skipped, %d hold the truth, median rel. error %.4f, "
      "width %.4f\n",
      t2.traced, t2.good, t2.skipped, t2.contains, median(t2.rel_err), median(t2.width));
  EXPECT_GT(t2.good + t2.skipped, 0.9 * t2.traced);
  EXPECT_GT(t2.good, 0.5 * t2.traced);
  EXPECT_GT(t2.contains, 0.8 * t2.good);
  EXPECT_LT(median(t2.rel_err), 0.05);
  EXPECT_LT(median(t2.width), 0.7 * median(t1.width)) << "a wider baseline narrows the interval";
}

TEST_F(Tracing, WithoutParallaxNothingIsLearned) {
  ASSERT_TRUE(shared->ok());
  std::vector<ImmaturePoint> pts = points();
  // The true rotation to frame 4 but no translation (pure rotation, or a camera at rest).
  SE3d T = shared->relative(4, 0);
  T.translation().setZero();
  int learned = 0;
  for (ImmaturePoint& p : pts) {
    const TraceStatus s = p.trace(shared->gradients(4), shared->camera(), T, {}, TraceConfig{});
    learned += (s == TraceStatus::Good) ? 1 : 0;
    EXPECT_FALSE(p.bounded());
  }
  EXPECT_EQ(learned, 0);
}

TEST_F(Tracing, ThePixelIntervalIsWhatTheDepthUncertaintyMovesTheProjection) {
  ASSERT_TRUE(shared->ok());
  std::vector<ImmaturePoint> pts = points();
  ASSERT_GT(pts.size(), 500U);
  // Unknown before the first trace; after a good one, the interval's reach along the line.
  EXPECT_TRUE(std::isinf(pts.front().lastPixelInterval()));
  int good = 0;
  for (ImmaturePoint& p : pts) {
    if (p.trace(shared->gradients(4), shared->camera(), shared->relative(4, 0), {},
                TraceConfig{}) == TraceStatus::Good) {
      ++good;
      EXPECT_FLOAT_EQ(p.lastPixelInterval(), 2.0F * p.lastPixelError());
    }
  }
  ASSERT_GT(good, 300);
  // The same rotation without translation: the bounded intervals collapse to (almost) one
  // pixel there whatever their width in inverse depth, so the trace is skipped, the interval
  // stays, and the pixel interval says the depth does not matter for that view.
  SE3d T = shared->relative(4, 0);
  T.translation().setZero();
  TraceConfig tc;
  int skipped = 0;
  for (ImmaturePoint& p : pts) {
    if (!p.bounded()) {
      continue;
    }
    const float lo = p.idepthMin();
    const float hi = p.idepthMax();
    if (p.trace(shared->gradients(4), shared->camera(), T, {}, tc) == TraceStatus::Skipped) {
      ++skipped;
      EXPECT_LT(p.lastPixelInterval(), tc.min_search_px);
      EXPECT_EQ(p.idepthMin(), lo);
      EXPECT_EQ(p.idepthMax(), hi);
    }
  }
  std::printf("%d good traces, %d of those skipped without the translation\n", good, skipped);
  EXPECT_GT(skipped, good * 9 / 10);
}

TEST_F(Tracing, AWrongPoseFitsWorseAndGivesWrongDepths) {
  ASSERT_TRUE(shared->ok());
  // 3 degrees of extra rotation: the epipolar lines miss the true matches by ~12 px.
  const SE3d wrong =
      SE3d::exp((Eigen::Matrix<double, 6, 1>() << 0, 0, 0, 0.05, 0.0, 0).finished()) *
      shared->relative(4, 0);
  const auto run = [&](const SE3d& T, double& median_energy, int& right) {
    std::vector<ImmaturePoint> pts = points();
    std::vector<double> energy;
    right = 0;
    for (ImmaturePoint& p : pts) {
      const TraceStatus s = p.trace(shared->gradients(4), shared->camera(), T, {}, TraceConfig{});
      if (s == TraceStatus::Good || s == TraceStatus::Outlier) {
        energy.push_back(static_cast<double>(p.lastEnergy()) / kPatternSize);
      }
      if (s == TraceStatus::Good) {
        const double truth =
            shared->idepth(0, static_cast<double>(p.u()), static_cast<double>(p.v()));
        right += std::abs(static_cast<double>(p.idepth()) - truth) < 0.1 * truth ? 1 : 0;
      }
    }
    median_energy = median(energy);
  };
  double e_true = 0.0;
  double e_wrong = 0.0;
  int right_true = 0;
  int right_wrong = 0;
  run(shared->relative(4, 0), e_true, right_true);
  run(wrong, e_wrong, right_wrong);
  std::printf("median energy/px: true pose %.1f, wrong %.1f; depth within 10 %%: %d vs %d\n",
              e_true, e_wrong, right_true, right_wrong);
  EXPECT_GT(e_wrong, 3.0 * e_true);
  EXPECT_LT(right_wrong, right_true / 4);
}

}  // namespace
}  // namespace lumaslam::direct
