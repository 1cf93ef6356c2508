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
  const TraceConfig cfg;
  // First trace: frame 4 (~6 cm baseline), from an unbounded interval.
  int good = 0;
  int contains = 0;
  std::vector<double> rel_err;
  std::vector<double> width1;
  for (ImmaturePoint& p : pts) {
    if (p.trace(shared->gradients(4), shared->camera(), shared->relative(4, 0), {}, cfg) !=
        TraceStatus::Good) {
      continue;
    }
    ++good;
    const double truth = shared->idepth(0, static_cast<double>(p.u()), static_cast<double>(p.v()));
    const auto lo = static_cast<double>(p.idepthMin());
    const auto hi = static_cast<double>(p.idepthMax());
    contains += (truth >= lo && truth <= hi) ? 1 : 0;
    rel_err.push_back(std::abs(0.5 * (lo + hi) - truth) / truth);
    width1.push_back((hi - lo) / truth);
  }
  const auto n = static_cast<double>(pts.size());
  std::printf("trace 1: %d good of %zu, %d hold the truth, median rel. error %.4f, width %.4f\n",
              good, pts.size(), contains, median(rel_err), median(width1));
  EXPECT_GT(good, 0.6 * n) << "good traces of " << pts.size();
  EXPECT_GT(contains, 0.8 * good) << "intervals holding the truth";
  EXPECT_LT(median(rel_err), 0.1);
  // Second trace: frame 8 (twice the baseline), from the bounded interval.
  int good2 = 0;
  int skipped2 = 0;
  int bounded = 0;
  int contains2 = 0;
  std::vector<double> rel_err2;
  std::vector<double> width2;
  for (ImmaturePoint& p : pts) {
    if (!p.bounded()) {
      continue;
    }
    ++bounded;
    const TraceStatus s =
        p.trace(shared->gradients(8), shared->camera(), shared->relative(8, 0), {}, cfg);
    // Skipped: the interval already spans less than min_search_px in frame 8.
    skipped2 += s == TraceStatus::Skipped ? 1 : 0;
    if (s != TraceStatus::Good) {
      continue;
    }
    ++good2;
    const double truth = shared->idepth(0, static_cast<double>(p.u()), static_cast<double>(p.v()));
    const auto lo = static_cast<double>(p.idepthMin());
    const auto hi = static_cast<double>(p.idepthMax());
    contains2 += (truth >= lo && truth <= hi) ? 1 : 0;
    rel_err2.push_back(std::abs(0.5 * (lo + hi) - truth) / truth);
    width2.push_back((hi - lo) / truth);
  }
  std::printf(
      "trace 2: %d bounded, %d good, %d skipped, %d hold the truth, median rel. error %.4f, "
      "width %.4f\n",
      bounded, good2, skipped2, contains2, median(rel_err2), median(width2));
  EXPECT_GT(good2 + skipped2, 0.9 * bounded);
  EXPECT_GT(good2, 0.5 * bounded);
  EXPECT_GT(contains2, 0.8 * good2);
  EXPECT_LT(median(rel_err2), 0.05);
  EXPECT_LT(median(width2), 0.7 * median(width1)) << "a wider baseline narrows the interval";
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
