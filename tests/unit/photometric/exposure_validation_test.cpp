// Exposure-ratio estimation and validation (eq. 3): k from correspondences within 1 %, the
// Validator's decisions on the truth and on a perturbed model, and its bookkeeping.
#include <cmath>

#include <gtest/gtest.h>

#include "photometric/exposure_estimation.h"
#include "photometric/validation.h"
#include "synthetic.h"

namespace lumaslam::photometric {
namespace {

using test::makePairs;
using test::SyntheticOptions;

SyntheticOptions movingPairs(std::uint64_t seed) {
  SyntheticOptions o;
  o.seed = seed;
  o.independent_radii = true;
  o.min_log_ratio = 0.0;
  o.max_log_ratio = 0.7;
  return o;
}

TEST(ExposureEstimation, RecoversTheRatioWithinOnePercent) {
  const Response response = Response::builtin();
  const VignetteModel vignette{-0.4, 0.05, 0.0};
  const auto data = makePairs(response, vignette, movingPairs(1));
  std::vector<double> workspace;
  double worst = 0.0;
  for (std::size_t s = 0; s < data.sets.size(); ++s) {
    auto est = estimateExposureRatio(data.sets[s].pairs, response, vignette,
                                     validationRatioOptions(), &workspace);
    ASSERT_TRUE(est) << est.error().message;
    const double err = std::abs(est->k / data.true_k[s] - 1.0);
    worst = std::max(worst, err);
    EXPECT_LE(err, 0.01) << "set " << s;
    EXPECT_GT(est->samples_used, 20U);
    EXPECT_LT(est->relative_standard_error, 0.01);
  }
  std::printf("exposure ratio: worst relative error %.3f %% over %zu pairs\n", 100.0 * worst,
              data.sets.size());
}

TEST(ExposureEstimation, NearCentreSamplesToleratePoorVignetteKnowledge) {
  // Without a vignette estimate (V = 1), the near-centre samples still give k within 1 %.
  const Response response = Response::builtin();
  const VignetteModel truth{-0.3, 0.0, 0.0};
  SyntheticOptions o = movingPairs(2);
  o.sets = 10;
  o.samples_per_set = 20000;
  const auto data = makePairs(response, truth, o);
  RatioOptions near;
  near.max_radius = 0.3;
  for (std::size_t s = 0; s < data.sets.size(); ++s) {
    auto est = estimateExposureRatio(data.sets[s].pairs, response, VignetteModel{}, near);
    ASSERT_TRUE(est) << est.error().message;
    EXPECT_LE(std::abs(est->k / data.true_k[s] - 1.0), 0.01) << "set " << s;
  }
}

TEST(ExposureEstimation, AveragesAgreeAndDegenerateInputIsAnError) {
  const Response response = Response::builtin();
  const auto data = makePairs(response, VignetteModel{}, movingPairs(3));
  for (const auto avg : {RatioAverage::TrimmedLogMean, RatioAverage::Median, RatioAverage::Mean}) {
    RatioOptions o;
    o.average = avg;
    o.max_radius = 1.0;
    auto est = estimateExposureRatio(data.sets[0].pairs, response, VignetteModel{}, o);
    ASSERT_TRUE(est);
    EXPECT_LE(std::abs(est->k / data.true_k[0] - 1.0), 0.01);
  }
  auto none = estimateExposureRatio({}, response, VignetteModel{});
  ASSERT_FALSE(none);
  EXPECT_EQ(none.error().kind, ErrorKind::Input);
  // All saturated.
  std::vector<PixelPair> clipped(100, PixelPair{255.0F, 255.0F, 0.1F, 0.1F});
  EXPECT_FALSE(estimateExposureRatio(clipped, response, VignetteModel{}));
}

TEST(Validation, TruthValidatesAndAPerturbedModelFails) {
  const Response response = Response::builtin();
  const VignetteModel vignette{-0.4, 0.0, 0.0};
  SyntheticOptions o = movingPairs(4);
  o.sets = 60;
  const auto data = makePairs(response, vignette, o);
  Validator truth_validator;
  // A wrong model: gamma-bent response and no vignette.
  std::array<float, 256> bent{};
  for (std::size_t m = 0; m < 256; ++m) {
    bent[m] = std::pow(response.inverseTable()[m], 0.8F) + 1e-6F * static_cast<float>(m);
  }
  auto wrong_response = Response::fromInverse(bent, "bent");
  ASSERT_TRUE(wrong_response);
  Validator wrong_validator;
  std::vector<double> ws;
  std::size_t validated_after = 0;
  for (std::size_t s = 0; s < data.sets.size(); ++s) {
    auto good = exposureRatioError(data.sets[s], response, vignette, validationRatioOptions(), &ws);
    ASSERT_TRUE(good) << good.error().message;
    EXPECT_LT(*good, 0.01);
    if (truth_validator.push(*good) == ValidationState::Validated && validated_after == 0) {
      validated_after = s + 1;
    }
    auto bad = exposureRatioError(data.sets[s], *wrong_response, VignetteModel{});
    wrong_validator.push(bad ? *bad : std::nan(""));
  }
  EXPECT_EQ(validated_after, 30U);
  EXPECT_EQ(truth_validator.state(), ValidationState::Validated);
  EXPECT_LT(truth_validator.medianError(), 0.005);
  EXPECT_EQ(wrong_validator.state(), ValidationState::Failed);
  EXPECT_GT(wrong_validator.medianError(), 0.03);
  // No metadata: an error, not a number.
  PairSet no_k = data.sets[0];
  no_k.k = std::nan("");
  EXPECT_FALSE(exposureRatioError(no_k, response, vignette));
}

TEST(Validator, CountsRunsLatchesAndResets) {
  ValidatorConfig cfg;
  cfg.threshold = 0.01;
  cfg.required_consecutive = 3;
  cfg.allowed_misses = 0;
  cfg.window = 4;
  cfg.failure_median = 0.05;
  Validator v(cfg);
  EXPECT_TRUE(std::isnan(v.medianError()));
  EXPECT_EQ(v.push(0.001), ValidationState::Collecting);
  EXPECT_EQ(v.push(0.02), ValidationState::Collecting);  // breaks the run
  EXPECT_EQ(v.consecutiveGood(), 0U);
  EXPECT_EQ(v.push(0.001), ValidationState::Collecting);
  EXPECT_EQ(v.push(0.002), ValidationState::Collecting);
  EXPECT_EQ(v.push(0.003), ValidationState::Validated);
  EXPECT_EQ(v.push(0.02), ValidationState::Validated);  // latched
  EXPECT_EQ(v.size(), 4U);
  // Persistent failure: the window's median goes above 5 %; NaN counts as bad.
  v.push(0.2);
  v.push(std::nan(""));
  EXPECT_EQ(v.push(0.3), ValidationState::Failed);
  EXPECT_EQ(v.push(0.0), ValidationState::Failed);  // latched until reset
  v.reset();
  EXPECT_EQ(v.state(), ValidationState::Collecting);
  EXPECT_EQ(v.size(), 0U);
  // One bad pair in a good window does not fail it.
  for (int i = 0; i < 3; ++i) {
    v.push(0.001);
  }
  EXPECT_EQ(v.push(1.0), ValidationState::Validated);
}

// allowed_misses: a run of required_consecutive pairs may hold that many bad ones; one more
// and it does not validate until the bad ones have left the last required_consecutive.
TEST(Validator, ToleratesTheConfiguredNumberOfBadPairsInTheRun) {
  ValidatorConfig cfg;
  cfg.threshold = 0.01;
  cfg.required_consecutive = 5;
  cfg.allowed_misses = 1;
  cfg.window = 10;
  cfg.failure_median = 0.5;
  Validator v(cfg);
  EXPECT_EQ(v.push(0.001), ValidationState::Collecting);
  EXPECT_EQ(v.push(0.02), ValidationState::Collecting);
  EXPECT_EQ(v.push(0.001), ValidationState::Collecting);
  EXPECT_EQ(v.push(0.001), ValidationState::Collecting);
  EXPECT_EQ(v.push(0.001), ValidationState::Validated);  // 4 of the last 5 good
  v.reset();
  for (const double e : {0.001, 0.02, 0.001, 0.03, 0.001}) {
    EXPECT_EQ(v.push(e), ValidationState::Collecting);  // 3 of 5: two misses
  }
  EXPECT_EQ(v.push(0.001), ValidationState::Collecting);  // the last 5 still hold 0.02 and 0.03
  EXPECT_EQ(v.push(0.001), ValidationState::Validated);   // only 0.03 left in the last 5
  // Without misses allowed the same stream needs 5 good in a row.
  cfg.allowed_misses = 0;
  Validator strict(cfg);
  for (const double e : {0.001, 0.02, 0.001, 0.001, 0.001, 0.001}) {
    EXPECT_EQ(strict.push(e), ValidationState::Collecting);
  }
  EXPECT_EQ(strict.push(0.001), ValidationState::Validated);
}

}  // namespace
}  // namespace lumaslam::photometric
