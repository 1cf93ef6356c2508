// Response and vignette models, and the sensor chain's invertibility.
#include <cmath>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "photometric/response.h"
#include "photometric/vignette.h"
#include "sim/rng.h"
#include "sim/sensor.h"

namespace lumaslam {
namespace {

const std::string kEmor = std::string(LUMASLAM_SHARED_DATA_DIR) + "/emor/emor.txt";
const std::string kGamma = std::string(LUMASLAM_SHARED_DATA_DIR) + "/shuttum/params/cam1/gamma.txt";

void expectInverseOfForward(const photometric::Response& r) {
  // f is the exact inverse of the piecewise-linear g: g(f(E)) = E everywhere, f(g(M)) = M.
  for (int i = 0; i <= 1000; ++i) {
    const float e = static_cast<float>(i) / 1000.0F;
    EXPECT_NEAR(r.inverse(r.forward(e)), e, 2e-4F) << "E = " << e;
  }
  for (int m = 0; m < 256; ++m) {
    EXPECT_NEAR(r.forward(r.inverseTable()[static_cast<std::size_t>(m)]), m, 0.05F) << m;
  }
  const auto& g = r.inverseTable();
  EXPECT_FLOAT_EQ(g[0], 0.0F);
  EXPECT_FLOAT_EQ(g[255], 1.0F);
  for (std::size_t m = 1; m < 256; ++m) {
    EXPECT_GT(g[m], g[m - 1]) << m;
  }
}

TEST(Response, IdentityIsLinear) {
  const photometric::Response r;
  EXPECT_NEAR(r.forward(0.5F), 127.5F, 1e-3F);
  expectInverseOfForward(r);
}

TEST(Response, BuiltinIsMonotoneAndInvertible) {
  const auto r = photometric::Response::builtin();
  expectInverseOfForward(r);
  // A tone curve brightens mid-grey, as real cameras do, without crushing the highlights.
  EXPECT_GT(r.forward(0.18F), 0.5F * 255.0F);
  EXPECT_LT(r.forward(0.18F), 0.7F * 255.0F);
}

TEST(Response, FromInverseNormalisesAndRejectsBadCurves) {
  std::array<float, 256> g{};
  for (std::size_t m = 0; m < 256; ++m) {
    g[m] = 10.0F + 2.0F * std::pow(static_cast<float>(m) / 255.0F, 2.2F) * 255.0F;
  }
  auto r = photometric::Response::fromInverse(g, "test");
  ASSERT_TRUE(r) << r.error().message;
  expectInverseOfForward(*r);
  EXPECT_NEAR(r->pcalib()[128], 255.0F * std::pow(128.0F / 255.0F, 2.2F), 1e-2F);
  g[100] = g[99];
  auto bad = photometric::Response::fromInverse(g, "flat.txt");
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("flat.txt"), std::string::npos);
  EXPECT_NE(bad.error().message.find("100"), std::string::npos);
}

TEST(Response, RealShutTumCurve) {
  if (!std::filesystem::exists(kGamma)) {
    GTEST_SKIP() << kGamma << " missing: ../shared/data is not on this machine";
  }
  std::ifstream in(kGamma);
  std::array<float, 256> g{};
  for (auto& v : g) {
    ASSERT_TRUE(in >> v);
  }
  auto r = photometric::Response::fromInverse(g, kGamma);
  ASSERT_TRUE(r) << r.error().message;
  expectInverseOfForward(*r);
}

TEST(Response, EmorModelReadsAndDrawsValidCurves) {
  if (!std::filesystem::exists(kEmor)) {
    GTEST_SKIP() << kEmor << " missing: ../shared/data is not on this machine";
  }
  auto model = photometric::readEmor(kEmor);
  ASSERT_TRUE(model) << model.error().message;
  EXPECT_EQ(model->e.size(), 1024U);
  EXPECT_EQ(model->h.size(), 25U);
  // The mean curve: f0(0) = 0, f0(1) = 1.
  auto r0 = photometric::Response::fromEmor(*model, {});
  ASSERT_TRUE(r0) << r0.error().message;
  expectInverseOfForward(*r0);
  // f(E) matches f0 at the samples (to the 8-bit resolution of the table).
  for (std::size_t i = 0; i < model->e.size(); i += 97) {
    EXPECT_NEAR(r0->forward(static_cast<float>(model->e[i])), 255.0 * model->f0[i], 0.1) << i;
  }
  // Random small coefficients give valid curves; a huge one is rejected, not bent silently.
  sim::Rng rng(7);
  int valid = 0;
  for (int k = 0; k < 50; ++k) {
    const std::vector<double> c = {rng.normal(0, 1.0), rng.normal(0, 0.5), rng.normal(0, 0.25)};
    if (auto r = photometric::Response::fromEmor(*model, c)) {
      expectInverseOfForward(*r);
      ++valid;
    }
  }
  EXPECT_GT(valid, 40);
  EXPECT_FALSE(photometric::Response::fromEmor(*model, std::vector<double>{200.0}));
}

TEST(Response, EmorParserNamesTheProblem) {
  auto bad = photometric::parseEmor("E =\n0 0.5 1\nf0 =\n0 x 1\n", "bad_emor.txt");
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("bad_emor.txt:4"), std::string::npos) << bad.error().message;
}

TEST(Vignette, RadiusIsOneAtTheCornersAndImageMatchesModel) {
  const photometric::VignetteModel v{-0.3, -0.1, 0.05};
  ASSERT_TRUE(v.physical());
  const photometric::RadiusMap radius(64, 48);
  EXPECT_NEAR(radius(0, 0), 1.0, 1e-12);
  EXPECT_NEAR(radius(63, 47), 1.0, 1e-12);
  EXPECT_NEAR(radius(31.5, 23.5), 0.0, 1e-12);
  const ImageF32 img = photometric::vignetteImage(v, 64, 48);
  EXPECT_NEAR(img.view()(0, 0), v(1.0), 1e-6);
  EXPECT_NEAR(img.view()(10, 20), v(radius(10, 20)), 1e-6);
  EXPECT_LE(img.view()(0, 0), img.view()(20, 20));
}

TEST(Vignette, PhysicalRejectsIncreasingOrNegative) {
  EXPECT_FALSE((photometric::VignetteModel{0.2, 0, 0}.physical()));        // brightens
  EXPECT_FALSE((photometric::VignetteModel{-1.5, 0, 0}.physical()));       // negative at the corner
  EXPECT_FALSE((photometric::VignetteModel{-0.8, 1.5, -0.2}.physical()));  // bump
}

TEST(Sensor, NoiseFreeChainInvertsToWithinHalfAStep) {
  const auto response = photometric::Response::builtin();
  const photometric::VignetteModel v{-0.4, 0.0, 0.0};
  sim::SensorConfig cfg;
  cfg.noise = false;
  cfg.gain = 2.0;
  const sim::Sensor sensor(cfg, response, photometric::vignetteImage(v, 64, 48));
  ImageF32 radiance(64, 48);
  sim::Rng rng(3);
  for (std::size_t i = 0; i < radiance.pixelCount(); ++i) {
    radiance.data()[i] = static_cast<float>(rng.uniform(0.0, 1.5));
  }
  ImageU8 out;
  const double exposure = 12.5;
  sensor.expose(radiance, exposure, 1, out);
  const auto& g = response.inverseTable();
  int checked = 0;
  for (int y = 0; y < 48; ++y) {
    for (int x = 0; x < 64; ++x) {
      const int m = out.view()(x, y);
      if (m == 0 || m == 255) {
        continue;
      }
      const double truth =
          sensor.irradiance(static_cast<double>(radiance.view()(x, y)), x, y, exposure);
      const auto gm = [&](int i) { return static_cast<double>(g[static_cast<std::size_t>(i)]); };
      const double step = 0.5 * std::max(gm(m + 1) - gm(m), gm(m) - gm(m - 1));
      EXPECT_NEAR(gm(m), truth, step + 1e-5) << x << "," << y;
      ++checked;
    }
  }
  EXPECT_GT(checked, 1500);
}

TEST(Sensor, NoiseHasThePoissonGaussianVariance) {
  const photometric::Response linear;
  sim::SensorConfig cfg;
  cfg.full_well_e = 1000.0;
  cfg.read_noise_e = 5.0;
  const photometric::VignetteModel flat{};
  const sim::Sensor sensor(cfg, linear, photometric::vignetteImage(flat, 256, 256));
  ImageF32 radiance(256, 256);
  radiance.fill(1.0F);
  ImageU8 out;
  // E = 1 * 1 * e * sensitivity = 0.4: 400 electrons, sigma^2 = 400 + 25 -> sigma_E = 0.0206.
  const double exposure = 0.4 / cfg.sensitivity;
  const double mean = sensor.expose(radiance, exposure, 11, out);
  double var = 0.0;
  for (std::size_t i = 0; i < out.pixelCount(); ++i) {
    const double d = out.data()[i] - mean;
    var += d * d;
  }
  var /= static_cast<double>(out.pixelCount());
  const double expected_sigma = 255.0 * std::sqrt(425.0) / 1000.0;  // in grey levels
  EXPECT_NEAR(mean, 0.4 * 255.0, 0.1);
  // + 1/12 for the quantisation.
  EXPECT_NEAR(std::sqrt(var), std::sqrt(expected_sigma * expected_sigma + 1.0 / 12.0), 0.1);
}

}  // namespace
}  // namespace lumaslam
