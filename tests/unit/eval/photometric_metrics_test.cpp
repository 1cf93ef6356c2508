#include "eval/photometric_metrics.h"

#include <cmath>
#include <utility>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace lumaslam::eval {
namespace {

// A gamma-like inverse response with g(0) = 0 and g(255) = 255.
io::InverseResponse gammaCurve() {
  io::InverseResponse g{};
  for (int k = 0; k < 256; ++k) {
    g[static_cast<std::size_t>(k)] = static_cast<float>(255.0 * std::pow(k / 255.0, 2.2));
  }
  return g;
}

ImageF32 radialVignette(int w, int h) {
  ImageF32 v(w, h);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const double r2 = (std::pow(x - 0.5 * (w - 1), 2) + std::pow(y - 0.5 * (h - 1), 2)) /
                        (0.25 * (w * w + h * h));
      v(x, y) = static_cast<float>(1.0 - 0.4 * r2);
    }
  }
  return v;
}

TEST(Response, IdenticalAndScaledCurvesHaveZeroError) {
  const io::InverseResponse g = gammaCurve();
  auto same = responseErrors(g, g);
  ASSERT_TRUE(same);
  EXPECT_DOUBLE_EQ(same->rmse_pct, 0.0);
  EXPECT_DOUBLE_EQ(same->rmse_affine_pct, 0.0);
  io::InverseResponse scaled = g;
  for (auto& v : scaled) {
    v *= 3.0F;  // the unobservable scale
  }
  auto s = responseErrors(scaled, g);
  ASSERT_TRUE(s);
  EXPECT_NEAR(s->rmse_pct, 0.0, 1e-5);
  EXPECT_NEAR(s->rmse_affine_pct, 0.0, 1e-5);
}

TEST(Response, KnownPerturbationGivesKnownRmse) {
  // 3 (g + 0.51) on the 254 inner values, ends untouched: after the scale normalisation every
  // inner value is off by 0.51/255 = 0.2 % and the ends by 0, so RMSE = 0.2 % * sqrt(254/256).
  const io::InverseResponse g = gammaCurve();
  io::InverseResponse e = g;
  for (std::size_t k = 1; k < 255; ++k) {
    e[k] += 0.51F;
  }
  for (auto& v : e) {
    v *= 3.0F;
  }
  // The perturbed curve must stay increasing for it to be a valid inverse response.
  for (std::size_t k = 1; k < 256; ++k) {
    ASSERT_GT(e[k], e[k - 1]) << k;
  }
  auto r = responseErrors(e, g);
  ASSERT_TRUE(r);
  const double expected = 0.2 * std::sqrt(254.0 / 256.0);
  EXPECT_NEAR(r->rmse_pct, expected, 1e-4);
  EXPECT_NEAR(r->rmse_affine_pct, expected, 1e-4);  // g(0) = 0 on both: the same normalisation
}

TEST(Response, AffineNormalisationForgivesAnOffset) {
  const io::InverseResponse g = gammaCurve();
  io::InverseResponse e = g;
  for (auto& v : e) {
    v += 20.0F;  // a black level
  }
  auto r = responseErrors(e, g);
  ASSERT_TRUE(r);
  EXPECT_GT(r->rmse_pct, 3.0);
  EXPECT_NEAR(r->rmse_affine_pct, 0.0, 1e-4);
}

TEST(Response, TheObservedRangeFigureForgivesTheExtrapolatedTopAndItsScale) {
  // The estimate follows the truth up to a factor 0.8 on levels 0..150 and then bends to
  // g(255) = 255: after g/g(255) the whole-range figure sees a 25 % scale error on the
  // observed part, the observed-range figure (best scale over 20..150) none.
  const io::InverseResponse g = gammaCurve();
  io::InverseResponse e = g;
  for (std::size_t k = 0; k <= 150; ++k) {
    e[k] = 0.8F * g[k];
  }
  for (std::size_t k = 151; k < 256; ++k) {
    const float t = static_cast<float>(k - 150) / 105.0F;
    e[k] = (1.0F - t) * 0.8F * g[k] + t * g[k];
  }
  auto whole = responseErrors(e, g);
  ASSERT_TRUE(whole);
  EXPECT_TRUE(std::isnan(whole->rmse_observed_pct));
  EXPECT_GT(whole->rmse_pct, 2.0);
  auto seen = responseErrors(e, g, 20, 150);
  ASSERT_TRUE(seen);
  EXPECT_DOUBLE_EQ(seen->rmse_pct, whole->rmse_pct);
  EXPECT_NEAR(seen->rmse_observed_pct, 0.0, 1e-4);
  EXPECT_EQ(seen->observed_lo, 20);
  EXPECT_EQ(seen->observed_hi, 150);
  // The same bend inside the range is seen: levels 20..200 include 151..200.
  auto wider = responseErrors(e, g, 20, 200);
  ASSERT_TRUE(wider);
  EXPECT_GT(wider->rmse_observed_pct, 1.0);
}

TEST(Response, TheObservedRangeIsInPercentOfWhatTheTruthSpansThere) {
  // +-0.5 grey levels alternating on levels 10..60 of a linear curve (nearly orthogonal to
  // the free scale): RMS 0.5 over a span of 50 levels is 1 %, not the 0.2 % of the whole
  // range, so a short observed range does not hide its error.
  io::InverseResponse g{};
  for (std::size_t k = 0; k < 256; ++k) {
    g[k] = static_cast<float>(k);
  }
  io::InverseResponse e = g;
  for (std::size_t k = 10; k <= 60; ++k) {
    e[k] += k % 2 == 0 ? 0.5F : -0.5F;
  }
  auto r = responseErrors(e, g, 10, 60);
  ASSERT_TRUE(r);
  EXPECT_NEAR(r->rmse_observed_pct, 1.0, 0.01);
}

TEST(Response, RejectsABadObservedRange) {
  const io::InverseResponse g = gammaCurve();
  for (const auto& [lo, hi] : {std::pair{10, 10}, std::pair{50, 20}, std::pair{0, 256}}) {
    auto r = responseErrors(g, g, lo, hi);
    ASSERT_FALSE(r) << lo << " " << hi;
    EXPECT_EQ(r.error().kind, ErrorKind::Input);
  }
  io::InverseResponse flat = g;
  for (std::size_t k = 0; k < 100; ++k) {
    flat[k] = 0.0F;
  }
  EXPECT_FALSE(responseErrors(g, flat, 10, 50));  // the truth spans nothing there
}

TEST(Response, RejectsDegenerateCurves) {
  io::InverseResponse zero{};
  auto r = responseErrors(zero, gammaCurve());
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::Input);
}

TEST(Vignette, IdenticalIsZeroAndAKnownPatchGivesItsRmse) {
  const ImageF32 truth = radialVignette(64, 48);
  const ImageF32 same = radialVignette(64, 48);
  auto z = vignetteRmsePct(same.view(), truth.view());
  ASSERT_TRUE(z);
  EXPECT_DOUBLE_EQ(*z, 0.0);
  // 0.1 off on one quarter of the pixels: RMSE = 0.1 * sqrt(1/4) = 5 %.
  ImageF32 est = radialVignette(64, 48);
  for (int y = 0; y < 24; ++y) {
    for (int x = 0; x < 32; ++x) {
      est(x, y) -= 0.1F;
    }
  }
  auto r = vignetteRmsePct(est.view(), truth.view());
  ASSERT_TRUE(r);
  EXPECT_NEAR(*r, 5.0, 1e-4);
}

TEST(Vignette, WithinARadiusCountsOnlyThePixelsInsideIt) {
  // A 10 % error on the pixels beyond R = 0.8 only: none within 0.8, all of it within 1.
  const ImageF32 v = radialVignette(64, 48);
  ImageF32 e = radialVignette(64, 48);
  const double cx = 31.5;
  const double cy = 23.5;
  const double corner = std::hypot(cx, cy);
  std::size_t outside = 0;
  for (int y = 0; y < 48; ++y) {
    for (int x = 0; x < 64; ++x) {
      if (std::hypot(x - cx, y - cy) > 0.8 * corner) {
        e(x, y) -= 0.1F;
        ++outside;
      }
    }
  }
  ASSERT_GT(outside, 0U);
  auto inside = vignetteRmseWithinPct(e.view(), v.view(), 0.8);
  ASSERT_TRUE(inside) << inside.error().message;
  EXPECT_NEAR(*inside, 0.0, 1e-9);
  auto whole = vignetteRmseWithinPct(e.view(), v.view(), 1.0);
  ASSERT_TRUE(whole);
  auto plain = vignetteRmsePct(e.view(), v.view());
  ASSERT_TRUE(plain);
  EXPECT_NEAR(*whole, *plain, 1e-6);  // R <= 1 is every pixel
  EXPECT_NEAR(*plain, 10.0 * std::sqrt(static_cast<double>(outside) / (64.0 * 48.0)), 1e-3);
  EXPECT_FALSE(vignetteRmseWithinPct(e.view(), v.view(), 0.0));
  EXPECT_FALSE(vignetteRmseWithinPct(e.view(), v.view(), 1.5));
  EXPECT_FALSE(vignetteRmseWithinPct(e.view(), radialVignette(32, 24).view(), 0.8));
}

TEST(Vignette, SizesMustMatch) {
  const ImageF32 a = radialVignette(64, 48);
  const ImageF32 b = radialVignette(32, 48);
  auto r = vignetteRmsePct(a.view(), b.view());
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::Input);
  EXPECT_THAT(r.error().message, ::testing::HasSubstr("64x48"));
}

TEST(Exposure, GlobalScaleIsFreeAndKnownRatiosGiveKnownRmse) {
  const std::vector<double> truth = {5.0, 8.0, 12.0, 20.0, 3.0, 30.0};
  std::vector<double> half;
  half.reserve(truth.size());
  for (const double e : truth) {
    half.push_back(0.5 * e);
  }
  auto s = exposureErrors(half, truth);
  ASSERT_TRUE(s);
  EXPECT_NEAR(s->scale, 2.0, 1e-12);
  EXPECT_NEAR(s->rmse_pct, 0.0, 1e-10);

  // Ratios exp(+a), exp(-a) alternating around a global 0.7: the log fit recovers 1/0.7 and
  // leaves errors e^a - 1 and e^-a - 1.
  const double a = 0.05;
  std::vector<double> est;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    est.push_back(0.7 * truth[i] * std::exp(i % 2 == 0 ? a : -a));
  }
  auto r = exposureErrors(est, truth);
  ASSERT_TRUE(r);
  EXPECT_NEAR(r->scale, 1.0 / 0.7, 1e-12);
  const double up = std::exp(a) - 1.0;
  const double down = std::exp(-a) - 1.0;
  EXPECT_NEAR(r->rmse_pct, 100.0 * std::sqrt(0.5 * (up * up + down * down)), 1e-10);
  EXPECT_NEAR(r->max_pct, 100.0 * up, 1e-10);
  EXPECT_EQ(r->count, truth.size());
}

TEST(Exposure, Errors) {
  const std::vector<double> truth = {1.0, 2.0};
  const std::vector<double> bad = {1.0, -2.0};
  EXPECT_FALSE(exposureErrors(bad, truth));
  EXPECT_FALSE(exposureErrors({}, {}));
  const std::vector<double> one = {1.0};
  EXPECT_FALSE(exposureErrors(one, truth));
}

}  // namespace
}  // namespace lumaslam::eval
