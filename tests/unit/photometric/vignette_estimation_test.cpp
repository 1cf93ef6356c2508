// Vignette estimator on synthetic pairs with large radial displacement: accuracy (RMSE of V over
// R in [0, 1] <= 1 %), a physical model on any input, errors on degenerate input.
#include "photometric/vignette_estimation.h"

#include <algorithm>
#include <cstdio>
#include <vector>

#include <gtest/gtest.h>

#include "synthetic.h"

namespace lumaslam::photometric {
namespace {

using test::makePairs;
using test::SyntheticOptions;

SyntheticOptions vignettePairs(std::uint64_t seed) {
  SyntheticOptions o;
  o.seed = seed;
  o.independent_radii = true;
  o.min_log_ratio = 0.0;  // any exposure ratio, including 1
  o.max_log_ratio = 0.5;
  return o;
}

TEST(VignetteEstimation, RecoversPhysicalVignettesWithTheTrueResponse) {
  const std::vector<VignetteModel> truths = {
      {-0.3, 0.0, 0.0}, {-0.5, 0.1, -0.05}, {-0.8, 0.3, -0.1}, {-0.1, -0.2, 0.05}};
  const Response response = Response::builtin();
  for (std::size_t t = 0; t < truths.size(); ++t) {
    ASSERT_TRUE(truths[t].physical()) << t;
    const auto data = makePairs(response, truths[t], vignettePairs(10 + t));
    auto fit = estimateVignette(data.sets, response);
    ASSERT_TRUE(fit) << fit.error().message;
    EXPECT_TRUE(fit->model.physical());
    const double rmse = vignetteRmse(fit->model, truths[t]);
    std::printf("vignette %zu: RMSE %.3f %% (v = %.3f %.3f %.3f)\n", t, 100.0 * rmse, fit->model.v1,
                fit->model.v2, fit->model.v3);
    EXPECT_LE(rmse, 0.01) << "truth " << t;
  }
}

// A grey level of noise moves g(M) the more, relative to g, the darker the pixel: on a scene with
// many dark samples (radiances down to 0.3 % of the brightest) and 2.5 grey levels of noise, the
// fit that weighs each sample by its expected noise is closer to the truth than the one that
// counts every sample as a relative error.
TEST(VignetteEstimation, WeighingSamplesByTheirNoiseHelpsOnDarkNoisySamples) {
  const VignetteModel truth{-0.5, 0.1, -0.05};
  const Response response = Response::builtin();
  double sum_uniform = 0.0;
  double sum_noise = 0.0;
  int better = 0;
  constexpr int kSeeds = 8;
  for (int seed = 0; seed < kSeeds; ++seed) {
    SyntheticOptions o = vignettePairs(200 + static_cast<std::uint64_t>(seed));
    o.noise = 2.5;
    o.sets = 20;
    o.samples_per_set = 200;
    const auto data = makePairs(response, truth, o);
    VignetteEstimationOptions uniform;
    uniform.weight_by_noise = false;
    VignetteEstimationOptions weighted;
    weighted.weight_by_noise = true;
    auto a = estimateVignette(data.sets, response, uniform);
    auto b = estimateVignette(data.sets, response, weighted);
    ASSERT_TRUE(a && b);
    EXPECT_TRUE(b->model.physical());
    const double ea = vignetteRmse(a->model, truth);
    const double eb = vignetteRmse(b->model, truth);
    std::printf("seed %d: RMSE uniform %.3f %%, weighted by noise %.3f %%\n", seed, 100.0 * ea,
                100.0 * eb);
    sum_uniform += ea;
    sum_noise += eb;
    better += eb < ea ? 1 : 0;
  }
  EXPECT_LT(sum_noise, 0.8 * sum_uniform);
  EXPECT_GE(better, kSeeds * 3 / 4);
}

// The same pair sets without the samples beyond max_radius (as if no feature sat near the
// corners). `kept` holds the pairs the returned sets point into.
std::vector<PairSet> within(const std::vector<PairSet>& sets, float max_radius,
                            std::vector<std::vector<PixelPair>>& kept) {
  kept.assign(sets.size(), {});
  std::vector<PairSet> inner = sets;
  for (std::size_t i = 0; i < sets.size(); ++i) {
    for (const PixelPair& p : sets[i].pairs) {
      if (std::max(p.r1, p.r2) <= max_radius) {
        kept[i].push_back(p);
      }
    }
    inner[i].pairs = kept[i];
  }
  return inner;
}

// observed_radius: how far out the samples reach (99 % of them), so that a caller can say
// where V is extrapolated.
TEST(VignetteEstimation, SaysHowFarOutItsSamplesReach) {
  const Response response = Response::builtin();
  const VignetteModel truth{-0.5, 0.1, -0.05};
  const auto data = makePairs(response, truth, vignettePairs(21));
  auto all = estimateVignette(data.sets, response);
  ASSERT_TRUE(all) << all.error().message;
  EXPECT_GE(all->observed_radius, 0.95);  // radii drawn over [0, 1]
  EXPECT_LE(all->observed_radius, 1.0);
  std::vector<std::vector<PixelPair>> kept;
  auto part = estimateVignette(within(data.sets, 0.6F, kept), response);
  ASSERT_TRUE(part) << part.error().message;
  EXPECT_LE(part->observed_radius, 0.6 + 0.005);
  EXPECT_GE(part->observed_radius, 0.55);
}

// R^6 is fitted only when the samples reach full_model_radius; short of it v3 = 0 and the two
// terms left still fit where the samples are (the truth's own R^6 is small there).
TEST(VignetteEstimation, FitsTheR6TermOnlyWhenTheSamplesReachTheCorners) {
  const Response response = Response::builtin();
  const VignetteModel truth{-0.5, 0.1, -0.05};
  const auto data = makePairs(response, truth, vignettePairs(22));
  auto all = estimateVignette(data.sets, response);
  ASSERT_TRUE(all) << all.error().message;
  EXPECT_EQ(all->terms, 3);
  EXPECT_NE(all->model.v3, 0.0);
  EXPECT_LE(vignetteRmse(all->model, truth), 0.01);

  std::vector<std::vector<PixelPair>> kept;
  const std::vector<PairSet> inner = within(data.sets, 0.75F, kept);
  auto two = estimateVignette(inner, response);
  ASSERT_TRUE(two) << two.error().message;
  EXPECT_LT(two->observed_radius, VignetteEstimationOptions{}.full_model_radius);
  EXPECT_EQ(two->terms, 2);
  EXPECT_EQ(two->model.v3, 0.0);
  EXPECT_TRUE(two->model.physical());
  const double inside = vignetteRmse(two->model, truth, two->observed_radius);
  std::printf("2 terms within R <= %.2f: RMSE %.3f %%, whole range %.3f %%\n", two->observed_radius,
              100.0 * inside, 100.0 * vignetteRmse(two->model, truth));
  EXPECT_LE(inside, 0.005);

  // The option forces the full model on the same samples.
  VignetteEstimationOptions always;
  always.full_model_radius = 0.0;
  auto three = estimateVignette(inner, response, always);
  ASSERT_TRUE(three) << three.error().message;
  EXPECT_EQ(three->terms, 3);
  EXPECT_NE(three->model.v3, 0.0);
  always.full_model_radius = -1.0;
  EXPECT_FALSE(estimateVignette(inner, response, always));
}

TEST(VignetteEstimation, NoVignetteGivesAFlatModel) {
  const Response response = Response::builtin();
  const auto data = makePairs(response, VignetteModel{}, vignettePairs(3));
  auto fit = estimateVignette(data.sets, response);
  ASSERT_TRUE(fit) << fit.error().message;
  EXPECT_TRUE(fit->model.physical());
  EXPECT_LE(vignetteRmse(fit->model, VignetteModel{}), 0.01);
}

TEST(VignetteEstimation, AlwaysPhysicalOnAdversarialInput) {
  const Response response = Response::builtin();
  // A brightening "vignette" in the data, heavy outliers, pure garbage: still physical.
  const auto brightening = makePairs(response, VignetteModel{0.4, 0.0, 0.0}, vignettePairs(4));
  SyntheticOptions noisy = vignettePairs(5);
  noisy.outlier_fraction = 0.3;
  noisy.noise = 4.0;
  const auto outliers = makePairs(response, VignetteModel{-0.4, 0.0, 0.0}, noisy);
  sim::Rng rng(6);
  std::vector<PixelPair> garbage(500);
  for (auto& p : garbage) {
    p = {static_cast<float>(rng.below(256)), static_cast<float>(rng.below(256)),
         static_cast<float>(rng.uniform()), static_cast<float>(rng.uniform())};
  }
  const std::vector<PairSet> garbage_sets = {PairSet{0, 1, 1.3, garbage}};
  for (const auto* sets : {&brightening.sets, &outliers.sets, &garbage_sets}) {
    auto fit = estimateVignette(*sets, response);
    ASSERT_TRUE(fit) << fit.error().message;
    EXPECT_TRUE(fit->model.physical())
        << fit->model.v1 << " " << fit->model.v2 << " " << fit->model.v3;
  }
  // A few outliers are absorbed by the L1 fit (to 1.5 %: measured 1.3 % with 2 % garbage).
  SyntheticOptions some = vignettePairs(7);
  some.outlier_fraction = 0.02;
  const auto data = makePairs(response, VignetteModel{-0.4, 0.0, 0.0}, some);
  auto fit = estimateVignette(data.sets, response);
  ASSERT_TRUE(fit);
  EXPECT_LE(vignetteRmse(fit->model, VignetteModel{-0.4, 0.0, 0.0}), 0.015);
}

TEST(VignetteEstimation, DegenerateInputIsAnError) {
  const Response response = Response::builtin();
  auto none = estimateVignette({}, response);
  ASSERT_FALSE(none);
  EXPECT_EQ(none.error().kind, ErrorKind::Input);
  // No radial displacement: the vignette cancels, nothing to fit.
  SyntheticOptions still;
  still.radial_jitter = 0.0;
  const auto data = makePairs(response, VignetteModel{-0.3, 0, 0}, still);
  auto fit = estimateVignette(data.sets, response);
  ASSERT_FALSE(fit);
  EXPECT_NE(fit.error().message.find("radial displacement"), std::string::npos);
  // Unknown exposure ratios.
  auto unknown = makePairs(response, VignetteModel{-0.3, 0, 0}, vignettePairs(8));
  for (auto& s : unknown.sets) {
    s.k = std::nan("");
  }
  EXPECT_FALSE(estimateVignette(unknown.sets, response));
}

}  // namespace
}  // namespace lumaslam::photometric
