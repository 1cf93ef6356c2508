// Matcher: recovery of a known similarity warp, each filter (distance, ratio, one-to-one,
// rotation consistency), the search window and the level window.
#include "slam/features/matcher.h"

#include <cmath>
#include <numbers>
#include <vector>

#include <gtest/gtest.h>

#include "slam/features/orb_extractor.h"
#include "test_images.h"

namespace lumaslam::features {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

struct Warped {
  std::vector<Feature> a, b;
  cv::Mat M;  // 2x3, a -> b
};

// Texture and its copy rotated by `deg` about the centre and shifted by (tx, ty). Pixel
// centres are integer coordinates, as cv::warpAffine assumes.
Warped warpedPair(double deg, double tx, double ty) {
  const cv::Mat src = testing::textureMat(640, 480, 11);
  cv::Mat M = cv::getRotationMatrix2D(cv::Point2f(319.5F, 239.5F), -deg, 1.0);  // + = clockwise
  M.at<double>(0, 2) += tx;
  M.at<double>(1, 2) += ty;
  cv::Mat dst;
  cv::warpAffine(src, dst, M, src.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT_101);
  OrbExtractor e;
  EXPECT_TRUE(e.configure(640, 480, OrbConfig{}));
  const ImageU8 ia = testing::fromMat(src);
  const ImageU8 ib = testing::fromMat(dst);
  Warped w;
  auto ra = e.extract(ia.view());
  w.a.assign(ra->begin(), ra->end());
  auto rb = e.extract(ib.view());
  w.b.assign(rb->begin(), rb->end());
  w.M = M;
  return w;
}

Point2f apply(const cv::Mat& M, float x, float y) {
  const auto xd = static_cast<double>(x);
  const auto yd = static_cast<double>(y);
  return {
      static_cast<float>(M.at<double>(0, 0) * xd + M.at<double>(0, 1) * yd + M.at<double>(0, 2)),
      static_cast<float>(M.at<double>(1, 0) * xd + M.at<double>(1, 1) * yd + M.at<double>(1, 2))};
}

// Fraction of matches whose train feature lies within 1.5 px (times the level scale, at least
// 2 px) of the query's true position.
double inlierFraction(const Warped& w, std::span<const Match> m, int* inliers = nullptr) {
  int good = 0;
  for (const Match& x : m) {
    const Feature& q = w.a[static_cast<std::size_t>(x.query)];
    const Feature& t = w.b[static_cast<std::size_t>(x.train)];
    const Point2f p = apply(w.M, q.x, q.y);
    const float tol = std::max(2.0F, 1.5F * q.scale);
    good += static_cast<int>(std::hypot(p.x - t.x, p.y - t.y) <= tol);
  }
  if (inliers != nullptr) {
    *inliers = good;
  }
  return m.empty() ? 0.0 : static_cast<double>(good) / static_cast<double>(m.size());
}

TEST(Matching, BruteForceRecoversARotatedShiftedImage) {
  const Warped w = warpedPair(10.0, 12.0, -8.0);
  Matcher m;
  ASSERT_TRUE(m.configure(640, 480, 1000));
  const MatchConfig c;
  const auto match_span = m.matchAll(w.a, w.b, c);
  const std::vector<Match> matches(match_span.begin(), match_span.end());
  int inliers = 0;
  EXPECT_GE(inlierFraction(w, matches, &inliers), 0.9);
  EXPECT_GT(inliers, 250);
  // The filters are what makes it clean: without them far fewer matches are right.
  MatchConfig loose;
  loose.ratio = 1.01F;
  loose.max_distance = 256;
  loose.one_to_one = false;
  loose.check_rotation = false;
  const auto raw_span = m.matchAll(w.a, w.b, loose);
  const std::vector<Match> raw(raw_span.begin(), raw_span.end());
  EXPECT_LT(inlierFraction(w, raw), 0.8);
  // The angle differences of good matches cluster at the true rotation (+10 degrees).
  int near_true = 0;
  for (const Match& x : matches) {
    double d = static_cast<double>(w.b[static_cast<std::size_t>(x.train)].angle -
                                   w.a[static_cast<std::size_t>(x.query)].angle);
    d = std::remainder(d - 10.0 * kDeg, 2.0 * std::numbers::pi);
    near_true += static_cast<int>(std::abs(d) < 12.0 * kDeg);
  }
  EXPECT_GE(near_true, static_cast<int>(0.9 * static_cast<double>(matches.size())));
}

TEST(Matching, WindowedRecoversTheWarpFromAPrediction) {
  const Warped w = warpedPair(10.0, 12.0, -8.0);
  Matcher m;
  ASSERT_TRUE(m.configure(640, 480, 1000));
  // Predicted positions: the shift only (the rotation moves points by up to ~70 px: not used),
  // then the full warp.
  std::vector<Point2f> pred;
  for (const Feature& f : w.a) {
    pred.push_back(apply(w.M, f.x, f.y));
  }
  const MatchConfig c;
  const auto win_span = m.matchWindowed(w.a, w.b, 10.0F, c, pred);
  const std::vector<Match> win(win_span.begin(), win_span.end());
  int inliers = 0;
  EXPECT_GE(inlierFraction(w, win, &inliers), 0.95);
  EXPECT_GT(inliers, 300);
  // Without a prediction, queries only see train features around their old position: the
  // features rotated far away are not found, and what is matched is mostly right or rejected.
  const auto none = m.matchWindowed(w.a, w.b, 10.0F, c);
  EXPECT_LT(none.size(), win.size() / 2);
}

TEST(Matching, RatioAndDistanceThresholds) {
  Matcher m;
  ASSERT_TRUE(m.configure(100, 100, 16));
  Feature q;
  q.x = 50;
  q.y = 50;
  q.descriptor = {~0ULL, 0, 0, 0};
  Feature t1 = q;
  t1.descriptor = {~0ULL, 0xFULL, 0, 0};  // distance 4
  Feature t2 = q;
  t2.x = 53;
  t2.descriptor = {~0ULL, 0x1FULL, 0, 0};  // distance 5: ambiguous at ratio 0.8
  const std::vector<Feature> qs = {q};
  std::vector<Feature> ts = {t1, t2};
  MatchConfig c;
  EXPECT_TRUE(m.matchWindowed(qs, ts, 10.0F, c).empty());
  EXPECT_EQ(m.stats().rejected_ratio, 1);
  ts[1].descriptor = {~0ULL, 0xFFFFFFULL, 0, 0};  // distance 24: clear
  auto r = m.matchWindowed(qs, ts, 10.0F, c);
  ASSERT_EQ(r.size(), 1U);
  EXPECT_EQ(r[0].train, 0);
  EXPECT_EQ(r[0].distance, 4);
  c.max_distance = 3;
  EXPECT_TRUE(m.matchWindowed(qs, ts, 10.0F, c).empty());
  EXPECT_EQ(m.stats().rejected_distance, 1);
  // Outside the radius or too many levels apart: not a candidate.
  c = MatchConfig{};
  ts[0].x = 65;
  r = m.matchWindowed(qs, ts, 10.0F, c);
  ASSERT_EQ(r.size(), 1U);
  EXPECT_EQ(r[0].train, 1);
  ts[1].level = 2;
  EXPECT_TRUE(m.matchWindowed(qs, ts, 10.0F, c).empty());
  EXPECT_EQ(m.stats().candidates, 0);
}

TEST(Matching, OneToOneKeepsTheCloserClaim) {
  Matcher m;
  ASSERT_TRUE(m.configure(100, 100, 16));
  Feature t;
  t.x = 50;
  t.y = 50;
  t.descriptor = {0, 0, 0, 0};
  Feature q1 = t;
  q1.descriptor = {0x7ULL, 0, 0, 0};  // 3
  Feature q2 = t;
  q2.descriptor = {0x1ULL, 0, 0, 0};  // 1
  const std::vector<Feature> qs = {q1, q2};
  const std::vector<Feature> ts = {t};
  MatchConfig c;
  auto r = m.matchAll(qs, ts, c);
  ASSERT_EQ(r.size(), 1U);
  EXPECT_EQ(r[0].query, 1);
  EXPECT_EQ(m.stats().rejected_one_to_one, 1);
  c.one_to_one = false;
  EXPECT_EQ(m.matchAll(qs, ts, c).size(), 2U);
}

TEST(Matching, RotationConsistencyDropsMatchesOutsideTheDominantBins) {
  // 60 pairs rotated by +0.2 rad, 6 by scattered angles; descriptors make every pair unique.
  std::vector<Feature> qs;
  std::vector<Feature> ts;
  for (int i = 0; i < 66; ++i) {
    Feature f;
    f.x = static_cast<float>(10 + i);
    f.y = 10;
    f.descriptor = {static_cast<std::uint64_t>(i) * 0x9E3779B97F4A7C15ULL, ~0ULL * (i & 1), 0, 0};
    f.angle = 0.1F * static_cast<float>(i % 7);
    Feature g = f;
    g.angle = f.angle + (i < 60 ? 0.2F : 1.0F + 0.8F * static_cast<float>(i - 60));
    qs.push_back(f);
    ts.push_back(g);
  }
  Matcher m;
  ASSERT_TRUE(m.configure(200, 100, 100));
  MatchConfig c;
  c.ratio = 1.01F;
  auto r = m.matchAll(qs, ts, c);
  EXPECT_EQ(r.size(), 60U);
  EXPECT_EQ(m.stats().rejected_rotation, 6);
  for (const Match& x : r) {
    EXPECT_LT(x.query, 60);
    EXPECT_EQ(x.query, x.train);
  }
  c.check_rotation = false;
  EXPECT_EQ(m.matchAll(qs, ts, c).size(), 66U);
  EXPECT_EQ(rotationBin(0.0F, 0.1F), 0);
  EXPECT_EQ(rotationBin(0.0F, -0.1F), Matcher::kRotationBins - 1);
}

}  // namespace
}  // namespace lumaslam::features
