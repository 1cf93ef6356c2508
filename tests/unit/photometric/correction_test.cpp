// The rectification kernel (photometric/correction.h) against the equation it implements,
// I'(x) = scale * 255 * g[M(x)] / V(x), at widths that exercise both the 8-pixel blocks and the
// row tail, and the round trip through the forward model: rendering E -> M = f(e E V) and
// rectifying gives back 255 E within the 8-bit quantisation (LUT o inverse = id).
#include "photometric/correction.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>

#include <gtest/gtest.h>

#include "photometric/response.h"
#include "photometric/vignette.h"

namespace lumaslam::photometric {
namespace {

ImageU8 rampFrame(int w, int h) {
  ImageU8 f(w, h);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      f(x, y) = static_cast<std::uint8_t>((x * 7 + y * 13) % 256);
    }
  }
  return f;
}

class RectifyWidths : public ::testing::TestWithParam<int> {};

TEST_P(RectifyWidths, EqualsTheEquationAtEveryPixel) {
  const int w = GetParam();
  const int h = 5;
  const ImageU8 in = rampFrame(w, h);
  const Response r = Response::builtin();
  const VignetteModel v{-0.3, 0.05, -0.1};
  CorrectionTables t;
  t.reserve(w, h);
  ASSERT_TRUE(bake(r, &v, w, h, t).has_value());
  ImageF32 out(w, h);
  const float scale = 0.8F;
  rectify(in.view(), t, scale, out.view());
  const RadiusMap radius(w, h);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const double expect = static_cast<double>(scale) * 255.0 *
                            static_cast<double>(r.inverseTable()[in(x, y)]) / v(radius(x, y));
      // The 4.12 fixed-point map: relative step 2.4e-4 at 1/V = 1.
      EXPECT_NEAR(out(x, y), expect, 3e-4 * expect + 1e-6) << x << "," << y;
    }
  }
  // Without a vignette: exactly the scaled LUT.
  t.has_vignette = false;
  rectify(in.view(), t, scale, out.view());
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      EXPECT_FLOAT_EQ(out(x, y), scale * 255.0F * r.inverseTable()[in(x, y)]);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(BlocksAndTails, RectifyWidths, ::testing::Values(1, 7, 8, 9, 37, 640));

// A level at or above saturated_from keeps its scale-1 value (times 1/V); every other level is
// exposure-scaled as before. copyTables carries the setting with the tables.
TEST(Rectify, ClippedLevelsAreNotExposureScaled) {
  const int w = 16;
  const int h = 16;
  ImageU8 in(w, h);
  for (int i = 0; i < w * h; ++i) {
    in.data()[i] = static_cast<std::uint8_t>(i);  // every level once
  }
  const Response r = Response::builtin();
  const VignetteModel v{-0.3, 0.05, -0.1};
  CorrectionTables t;
  t.reserve(w, h);
  ASSERT_TRUE(bake(r, &v, w, h, t).has_value());
  t.saturated_from = 250;
  CorrectionTables copy;
  copy.reserve(w, h);
  copyTables(t, copy);
  EXPECT_EQ(copy.saturated_from, 250);
  const float scale = 2.5F;
  ImageF32 out(w, h);
  ImageF32 unscaled(w, h);
  rectify(in.view(), copy, scale, out.view());
  rectify(in.view(), copy, 1.0F, unscaled.view());
  int clipped = 0;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      if (in(x, y) >= 250) {
        EXPECT_FLOAT_EQ(out(x, y), unscaled(x, y)) << static_cast<int>(in(x, y));
        ++clipped;
      } else {
        EXPECT_FLOAT_EQ(out(x, y), scale * unscaled(x, y)) << static_cast<int>(in(x, y));
      }
    }
  }
  EXPECT_EQ(clipped, 6);
  // 256 (the default): nothing is exempt.
  copy.saturated_from = 256;
  rectify(in.view(), copy, scale, out.view());
  EXPECT_FLOAT_EQ(out(w - 1, h - 1), scale * unscaled(w - 1, h - 1));
}

TEST(Rectify, InvertsTheForwardModelWithinQuantisation) {
  const int w = 64;
  const int h = 48;
  const Response r = Response::builtin();
  const VignetteModel v{-0.4, 0.1, -0.05};
  const RadiusMap radius(w, h);
  const double exposure = 0.7;
  ImageU8 in(w, h);
  ImageF32 radiance(w, h);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const double e = 0.05 + 0.9 * ((x + 3 * y) % 50) / 49.0;
      radiance(x, y) = static_cast<float>(e);
      const auto m =
          static_cast<double>(r.forward(static_cast<float>(exposure * e * v(radius(x, y)))));
      in(x, y) = static_cast<std::uint8_t>(std::lround(m));
    }
  }
  CorrectionTables t;
  t.reserve(w, h);
  ASSERT_TRUE(bake(r, &v, w, h, t).has_value());
  ImageF32 out(w, h);
  rectify(in.view(), t, static_cast<float>(1.0 / exposure), out.view());
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const auto e = static_cast<double>(radiance(x, y));
      const auto m =
          static_cast<double>(r.forward(static_cast<float>(exposure * e * v(radius(x, y)))));
      // The 8-bit step around this level (rounding moves M by at most half of it), in
      // irradiance, scaled back to radiance; plus the fixed-point map's relative step.
      const double m0 = std::max(0.0, m - 0.5);
      const double m1 = std::min(255.0, m + 0.5);
      const double step = static_cast<double>(r.inverse(static_cast<float>(m1)) -
                                              r.inverse(static_cast<float>(m0))) /
                          (exposure * v(radius(x, y)));
      EXPECT_NEAR(static_cast<double>(out(x, y)) / 255.0, e, step + 3e-4 * e) << x << "," << y;
    }
  }
}

// correctionChange: what a new calibration does to corrected images beyond a common scale.
std::array<float, 256> gammaTable(double gamma, double scale = 1.0) {
  std::array<float, 256> g{};
  for (std::size_t m = 0; m < g.size(); ++m) {
    g[m] = static_cast<float>(scale * std::pow(static_cast<double>(m) / 255.0, gamma));
  }
  return g;
}

TEST(CorrectionChange, IsZeroForTheSameTablesAndForACommonScale) {
  const VignetteModel v{-0.3, 0.05, -0.02};
  EXPECT_EQ(correctionChange(gammaTable(2.2), v, gammaTable(2.2), v), 0.0);
  // A scale of g is a scale of every corrected pixel: the affine brightness takes it.
  EXPECT_LT(correctionChange(gammaTable(2.2), v, gammaTable(2.2, 1.7), v), 1e-6);
}

TEST(CorrectionChange, GrowsWithTheChangeAndIsSymmetric) {
  const VignetteModel v{-0.3, 0.05, -0.02};
  const double small = correctionChange(gammaTable(2.2), v, gammaTable(2.2 * 1.02), v);
  const double large = correctionChange(gammaTable(2.2), v, gammaTable(2.2 * 1.04), v);
  EXPECT_GT(small, 0.0);
  EXPECT_NEAR(large / small, 2.0, 0.05);  // log(g^(1+d) / g) = d log g: linear in d
  EXPECT_DOUBLE_EQ(correctionChange(gammaTable(2.2 * 1.02), v, gammaTable(2.2), v), small);
  // Changing g^gamma by d changes levels by d * log g: its spread over 8..247 at gamma 2.2.
  double s = 0.0;
  double s2 = 0.0;
  for (int m = 8; m <= 247; ++m) {
    const double d = 2.2 * 0.02 * std::log(m / 255.0);
    s += d;
    s2 += d * d;
  }
  const double n = 240.0;
  EXPECT_NEAR(small, std::sqrt(s2 / n - (s / n) * (s / n)), 1e-4);
}

TEST(CorrectionChange, SeesAVignetteChangeAndNotItsAbsence) {
  const std::array<float, 256> g = gammaTable(1.0);
  const VignetteModel none{};
  const VignetteModel mild{-0.1, 0.0, 0.0};
  const VignetteModel strong{-0.3, 0.0, 0.0};
  const double d_mild = correctionChange(g, none, g, mild);
  const double d_strong = correctionChange(g, none, g, strong);
  EXPECT_GT(d_mild, 0.01);
  EXPECT_GT(d_strong, 2.5 * d_mild);
  EXPECT_EQ(correctionChange(g, mild, g, mild), 0.0);
}

}  // namespace
}  // namespace lumaslam::photometric
