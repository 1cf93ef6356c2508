// OrbExtractor: FAST positions, grid distribution and fallback threshold, orientation and
// descriptor invariance, the BRIEF pattern, configuration errors.
#include <algorithm>
#include <cmath>
#include <numbers>
#include <set>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "slam/features/brief_pattern.h"
#include "slam/features/orb_extractor.h"
#include "test_images.h"

namespace lumaslam::features {
namespace {

using testing::rotate90;
using testing::squares;
using testing::texture;

constexpr float kPi = std::numbers::pi_v<float>;

OrbExtractor makeExtractor(int w, int h, const OrbConfig& c) {
  OrbExtractor e;
  auto r = e.configure(w, h, c);
  EXPECT_TRUE(r) << (r ? "" : r.error().message);
  return e;
}

std::vector<Feature> extractCopy(OrbExtractor& e, const ImageU8& img) {
  auto r = e.extract(img.view());
  EXPECT_TRUE(r) << (r ? "" : r.error().message);
  return r ? std::vector<Feature>(r->begin(), r->end()) : std::vector<Feature>{};
}

float wrapAngle(float a) {
  while (a > kPi) {
    a -= 2.0F * kPi;
  }
  while (a <= -kPi) {
    a += 2.0F * kPi;
  }
  return a;
}

TEST(Fast, FindsEverySquareCornerToOnePixelAndNothingElse) {
  std::vector<Point2f> corners;
  const ImageU8 img = squares(320, 240, 12, 40, &corners);
  OrbConfig c;
  c.levels = 1;
  c.max_features = 2000;
  OrbExtractor e = makeExtractor(img.width(), img.height(), c);
  const auto f = extractCopy(e, img);
  ASSERT_FALSE(f.empty());
  auto near = [](const Feature& a, const Point2f& p) {
    return std::abs(a.x - p.x) <= 1.0F && std::abs(a.y - p.y) <= 1.0F;
  };
  for (const Feature& a : f) {
    EXPECT_TRUE(
        std::any_of(corners.begin(), corners.end(), [&](const Point2f& p) { return near(a, p); }))
        << "spurious corner at " << a.x << "," << a.y;
  }
  for (const Point2f& p : corners) {
    EXPECT_TRUE(std::any_of(f.begin(), f.end(), [&](const Feature& a) { return near(a, p); }))
        << "missed corner " << p.x << "," << p.y;
  }
  // The score peaks on the corner pixel itself: every detection is exact here.
  int exact = 0;
  for (const Feature& a : f) {
    exact += static_cast<int>(std::any_of(corners.begin(), corners.end(), [&](const Point2f& p) {
      return a.x == p.x && a.y == p.y;
    }));
  }
  EXPECT_EQ(exact, static_cast<int>(corners.size()));
  EXPECT_EQ(f.size(), corners.size());
}

TEST(Fast, CoarseLevelCornersMapBackToLevelZero) {
  std::vector<Point2f> corners;
  const ImageU8 img = squares(480, 360, 28, 60, &corners);
  OrbConfig c;
  c.levels = 4;
  c.max_features = 4000;
  OrbExtractor e = makeExtractor(img.width(), img.height(), c);
  const auto f = extractCopy(e, img);
  int coarse = 0;
  for (const Feature& a : f) {
    float best = 1e9F;
    for (const Point2f& p : corners) {
      best = std::min(best, std::hypot(a.x - p.x, a.y - p.y));
    }
    // Two level pixels: the bilinear chain blurs a corner over ~2 pixels of its level and the
    // score peak moves up to a pixel inwards (measured: <= 1.7 level pixels).
    EXPECT_LE(best, 2.0F * a.scale) << "level " << a.level << " at " << a.x << "," << a.y;
    coarse += static_cast<int>(a.level > 0);
  }
  EXPECT_GT(coarse, 50);
}

TEST(Fast, FlatAndSmoothImagesGiveNoFeatures) {
  ImageU8 img(320, 240);
  img.fill(128);
  OrbExtractor e = makeExtractor(img.width(), img.height(), OrbConfig{});
  EXPECT_TRUE(extractCopy(e, img).empty());
  for (int y = 0; y < img.height(); ++y) {  // a smooth ramp has no corners either
    for (int x = 0; x < img.width(); ++x) {
      img(x, y) = static_cast<std::uint8_t>((x + y) / 3);
    }
  }
  EXPECT_TRUE(extractCopy(e, img).empty());
}

TEST(Grid, FeaturesSpreadOverTexturedCellsAndFillTheBudget) {
  const ImageU8 img = texture(640, 480, 3);
  OrbExtractor e = makeExtractor(640, 480, OrbConfig{});
  const auto f = extractCopy(e, img);
  EXPECT_EQ(f.size(), 1000U);
  // 40-px cells inside the margin (they do not align with any level's grid). A cell is textured
  // when it has >= 3 level-0 corners at the fallback threshold (all corners: one level, a budget
  // far above the corner count); the few textured cells left empty at the default budget have
  // 3-8 weak corners.
  constexpr int kCell = 40;
  const int cx = (640 - 32) / kCell;
  const int cy = (480 - 32) / kCell;
  auto cell_hits = [&](const std::vector<Feature>& fs) {
    std::vector<int> hits(static_cast<std::size_t>(cx * cy), 0);
    for (const Feature& a : fs) {
      const int i = static_cast<int>(a.x - 16.0F) / kCell;
      const int j = static_cast<int>(a.y - 16.0F) / kCell;
      if (i >= 0 && i < cx && j >= 0 && j < cy) {
        ++hits[static_cast<std::size_t>(j) * static_cast<std::size_t>(cx) +
               static_cast<std::size_t>(i)];
      }
    }
    return hits;
  };
  OrbConfig all;
  all.levels = 1;
  all.max_features = 100000;
  OrbExtractor every = makeExtractor(640, 480, all);
  const auto textured = cell_hits(extractCopy(every, img));
  const auto hits = cell_hits(f);
  int n_textured = 0;
  int covered = 0;
  for (std::size_t i = 0; i < hits.size(); ++i) {
    n_textured += static_cast<int>(textured[i] >= 3);
    covered += static_cast<int>(textured[i] >= 3 && hits[i] > 0);
  }
  EXPECT_GE(n_textured, cx * cy * 7 / 10);
  EXPECT_GE(static_cast<double>(covered), 0.92 * n_textured);
  // No cell hoards: the fullest 40-px cell holds a small multiple of the mean.
  const int max_hits = *std::max_element(hits.begin(), hits.end());
  EXPECT_LE(max_hits, 4 * 1000 / (cx * cy));
  // Every level contributes, finer levels more.
  std::vector<int> per_level(static_cast<std::size_t>(e.numLevels()), 0);
  for (const Feature& a : f) {
    ++per_level[static_cast<std::size_t>(a.level)];
  }
  for (int l = 0; l < e.numLevels(); ++l) {
    EXPECT_GT(per_level[static_cast<std::size_t>(l)], 20) << "level " << l;
  }
  EXPECT_GT(per_level[0], per_level[static_cast<std::size_t>(e.numLevels() - 1)]);
}

TEST(Grid, LowContrastCellsUseTheFallbackThreshold) {
  // Left half: full contrast. Right half: the same texture at 1/8 contrast, whose corners mostly
  // fail the first threshold (20) but pass the fallback (7).
  ImageU8 img = texture(640, 480, 4);
  for (int y = 0; y < 480; ++y) {
    for (int x = 320; x < 640; ++x) {
      img(x, y) = static_cast<std::uint8_t>(128 + (img(x, y) - 128) / 8);
    }
  }
  auto right_half = [](const std::vector<Feature>& f) {
    return std::count_if(f.begin(), f.end(), [](const Feature& a) { return a.x > 340.0F; });
  };
  OrbConfig c;
  c.levels = 1;
  OrbExtractor with = makeExtractor(640, 480, c);
  const auto f_with = extractCopy(with, img);
  c.fast_min_threshold = c.fast_threshold;  // no fallback
  OrbExtractor without = makeExtractor(640, 480, c);
  const auto f_without = extractCopy(without, img);
  EXPECT_GT(right_half(f_with), 200);
  EXPECT_LT(right_half(f_without), right_half(f_with) / 4);
}

TEST(Orientation, RotatesWithTheImageAndDescriptorsFollow) {
  const ImageU8 img = texture(320, 320, 5);
  const ImageU8 rot = rotate90(img);
  OrbConfig c;
  c.levels = 1;
  c.max_features = 500;
  OrbExtractor e = makeExtractor(320, 320, c);
  const auto a = extractCopy(e, img);
  const auto b = extractCopy(e, rot);
  ASSERT_GT(a.size(), 300U);
  int found = 0;
  std::vector<int> dist;
  for (const Feature& fa : a) {
    const float xr = 319.0F - fa.y;
    const float yr = fa.x;
    const auto it = std::find_if(b.begin(), b.end(),
                                 [&](const Feature& fb) { return fb.x == xr && fb.y == yr; });
    if (it == b.end()) {
      continue;
    }
    ++found;
    EXPECT_NEAR(wrapAngle(it->angle - fa.angle - kPi / 2.0F), 0.0F, 1e-3F);
    dist.push_back(hammingDistance(fa.descriptor, it->descriptor));
  }
  EXPECT_GE(found, static_cast<int>(0.95 * static_cast<double>(a.size())));
  std::sort(dist.begin(), dist.end());
  // 90 degrees is 7.5 pattern bins: the steered patterns differ by up to 6 degrees.
  EXPECT_LE(dist[dist.size() / 2], 25);
  EXPECT_LE(dist[dist.size() * 9 / 10], 45);
}

TEST(Descriptor, ShiftedImageGivesTheSameDescriptors) {
  const ImageU8 big = texture(360, 280, 6);
  ImageU8 a(320, 240);
  ImageU8 b(320, 240);
  for (int y = 0; y < 240; ++y) {
    for (int x = 0; x < 320; ++x) {
      a(x, y) = big(x + 20, y + 20);
      b(x, y) = big(x + 27, y + 15);  // content moves by (-7, +5)
    }
  }
  OrbConfig c;
  c.levels = 1;
  c.max_features = 400;
  OrbExtractor e = makeExtractor(320, 240, c);
  const auto fa = extractCopy(e, a);
  const auto fb = extractCopy(e, b);
  int pairs = 0;
  int identical = 0;
  for (const Feature& p : fa) {
    const auto it = std::find_if(fb.begin(), fb.end(), [&](const Feature& q) {
      return q.x == p.x - 7.0F && q.y == p.y + 5.0F;
    });
    if (it != fb.end()) {
      ++pairs;
      identical += static_cast<int>(hammingDistance(p.descriptor, it->descriptor) == 0 &&
                                    it->angle == p.angle);
    }
  }
  EXPECT_GT(pairs, 250);
  EXPECT_EQ(identical, pairs);
}

TEST(Descriptor, UnrelatedFeaturesAreAbout128BitsApart) {
  OrbExtractor e = makeExtractor(640, 480, OrbConfig{});
  const auto a = extractCopy(e, texture(640, 480, 7));
  const auto b = extractCopy(e, texture(640, 480, 8));
  ASSERT_GT(a.size(), 500U);
  ASSERT_GT(b.size(), 500U);
  double sum = 0;
  int n = 0;
  for (std::size_t i = 0; i < 500; ++i) {
    sum += hammingDistance(a[i].descriptor, b[(i * 7919) % b.size()].descriptor);
    ++n;
  }
  const double mean = sum / n;
  // Not 128: an unlearned steered pattern keeps the centroid's bias (bits comparing points
  // along the orientation axis lean one way), as the ORB paper found for steered BRIEF; measured
  // ~97 here and ~108 on simulated frames (OpenCV's learned pattern: ~122).
  EXPECT_GT(mean, 85.0);
  EXPECT_LT(mean, 140.0);
}

TEST(Pattern, IsDeterministicGaussianAndStaysInsideTheDisc) {
  const BriefPattern p;
  const BriefPattern q;
  EXPECT_EQ(p.continuous(), q.continuous());
  const BriefPattern other(12345);
  EXPECT_NE(p.continuous(), other.continuous());
  double s2 = 0;
  for (const float v : p.continuous()) {
    s2 += static_cast<double>(v) * static_cast<double>(v);
  }
  const double sigma = std::sqrt(s2 / static_cast<double>(p.continuous().size()));
  // sigma = 31/5 = 6.2 before clipping to radius 14.5 (which trims it slightly).
  EXPECT_GT(sigma, 5.2);
  EXPECT_LT(sigma, 6.4);
  for (int b = 0; b < BriefPattern::kAngleBins; ++b) {
    for (const auto& o : p.steered(b)) {
      EXPECT_LE(o.dx * o.dx + o.dy * o.dy, BriefPattern::kRadius * BriefPattern::kRadius);
    }
  }
  EXPECT_EQ(BriefPattern::binOf(0.0F), 0);
  EXPECT_EQ(BriefPattern::binOf(kPi / 2.0F), 8);  // 7.5 rounds away from zero
  EXPECT_EQ(BriefPattern::binOf(-kPi / 15.0F), 29);
  EXPECT_EQ(BriefPattern::binOf(2.0F * kPi), 0);
}

TEST(Config, InvalidValuesAndSizesAreErrors) {
  OrbExtractor e;
  OrbConfig c;
  c.edge_margin = 10;
  EXPECT_FALSE(e.configure(640, 480, c));
  c = OrbConfig{};
  c.scale_factor = 1.0F;
  EXPECT_FALSE(e.configure(640, 480, c));
  EXPECT_FALSE(e.configure(40, 40, OrbConfig{}));
  ImageU8 img(64, 64);
  EXPECT_FALSE(e.extract(img.view()));  // not configured
  ASSERT_TRUE(e.configure(320, 240, OrbConfig{}));
  const auto r = e.extract(img.view());
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::Input);
}

}  // namespace
}  // namespace lumaslam::features

namespace lumaslam::features {
namespace {

// The tracker's two-step use: detect(), then select() around what the guided search emitted.
TEST(Select, DetectThenSelectEqualsExtractAndHonoursTheMask) {
  const ImageU8 img = testing::texture(640, 480, 5);
  OrbExtractor a;
  OrbExtractor b;
  ASSERT_TRUE(a.configure(640, 480, OrbConfig{}));
  ASSERT_TRUE(b.configure(640, 480, OrbConfig{}, 2000));
  const auto fa = extractCopy(a, img);
  ASSERT_TRUE(b.detect(img.view()));
  EXPECT_EQ(b.select(1000), static_cast<int>(fa.size()));
  ASSERT_EQ(b.features().size(), fa.size());
  for (std::size_t i = 0; i < fa.size(); ++i) {
    EXPECT_EQ(b.features()[i].x, fa[i].x);
    EXPECT_EQ(b.features()[i].y, fa[i].y);
    EXPECT_EQ(b.features()[i].descriptor, fa[i].descriptor);
  }
  // A second select() never re-emits a candidate.
  const int more = b.select(500);
  EXPECT_GT(more, 0);
  std::set<std::pair<float, float>> seen;
  for (const Feature& f : b.features()) {
    EXPECT_TRUE(seen.emplace(f.x + 10000.0F * static_cast<float>(f.level), f.y).second);
  }

  // Blocked cells (the left half, 16-px cells) receive nothing.
  constexpr int kCell = 16;
  std::vector<std::uint8_t> blocked(std::size_t{40} * 30, 0);
  for (int cy = 0; cy < 30; ++cy) {
    for (int cx = 0; cx < 20; ++cx) {
      blocked[static_cast<std::size_t>(cy) * 40 + static_cast<std::size_t>(cx)] = 1;
    }
  }
  const CellMask mask{blocked.data(), kCell, 40, 30};
  ASSERT_TRUE(b.detect(img.view()));
  EXPECT_GT(b.select(600, &mask), 300);
  for (const Feature& f : b.features()) {
    EXPECT_GE(static_cast<int>(f.x) / kCell, 20) << f.x;
  }
  // Cached descriptions are the direct computation.
  int checked = 0;
  for (int l = 0; l < b.numLevels(); ++l) {
    const auto cands = b.candidates(l);
    for (std::size_t i = 0; i < cands.size(); i += 97) {
      const OrbExtractor::Described* d = b.describe(l, static_cast<std::int32_t>(i));
      ASSERT_NE(d, nullptr);
      const float angle = b.orientation(b.level(l), cands[i].x, cands[i].y);
      EXPECT_EQ(d->angle, angle);
      EXPECT_EQ(d->descriptor, b.describe(b.smoothed(l), cands[i].x, cands[i].y, angle));
      ++checked;
    }
  }
  EXPECT_GT(checked, 50);
}

}  // namespace
}  // namespace lumaslam::features
