// Real-data check on the static HDR exposure stacks of ../shared/data/hdr: the response
// estimated from each stack (on its run of consistently exposed images) maps every pixel's
// exposures to one irradiance more consistently than a linear, a gamma-2.2 or the fitted
// quadratic response. Skips when the data is missing.
#include "photometric/hdr_consistency.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "photometric/response_estimation.h"
#include "sim/rng.h"
#include "synthetic.h"

namespace lumaslam::photometric {
namespace {

using test::sharedData;

std::string readAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return std::move(ss).str();
}

TEST(ImageList, ParsesAndRejects) {
  auto list = parseImageList("# Filename exposure 1/shutter\nA.png 0.5 2\n B.png  1   1 \n", "l");
  ASSERT_TRUE(list) << list.error().message;
  ASSERT_EQ(list->size(), 2U);
  EXPECT_EQ((*list)[1].file, "B.png");
  EXPECT_DOUBLE_EQ((*list)[0].exposure, 0.5);
  auto bad = parseImageList("A.png x\nB.png 1\n", "bad_list.txt");
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("bad_list.txt:1"), std::string::npos);
  EXPECT_FALSE(parseImageList("A.png 1\n", "one.txt"));
}

// The stacks are real, and three of them hold images whose listed exposure did not take effect
// (3-4 consecutive images of one brightness, listed 2x apart: the camera at a shutter or
// auto-ISO limit). fitExposureStack keeps the longest run whose adjacent images pass the
// estimator's sign test and whose steps show their listed ratio under the fitted response;
// every response is fitted and scored on that run.
TEST(HdrConsistency, OnItsConsistentRunOurResponseBeatsLinearGammaAndQuadratic) {
  const std::string emor_path = sharedData("emor/emor.txt");
  const std::string inv_path = sharedData("emor/invemor.txt");
  LUMASLAM_REQUIRE_SHARED_FILE(emor_path);
  LUMASLAM_REQUIRE_SHARED_FILE(inv_path);
  auto emor = readEmor(emor_path);
  ASSERT_TRUE(emor) << emor.error().message;
  auto inv = readInvEmor(inv_path);
  ASSERT_TRUE(inv) << inv.error().message;
  std::array<float, 256> gamma{};
  for (std::size_t m = 0; m < 256; ++m) {
    gamma[m] = std::pow(static_cast<float>(m) / 255.0F, 2.2F) + 1e-7F * static_cast<float>(m);
  }
  auto gamma22 = Response::fromInverse(gamma, "gamma 2.2");
  ASSERT_TRUE(gamma22);
  const Response linear;
  for (const char* scene : {"desktop", "living_room1", "street", "taipei"}) {
    const std::string dir = sharedData(std::string("hdr/") + scene);
    LUMASLAM_REQUIRE_SHARED_FILE(dir + "/image_list.txt");
    auto list = parseImageList(readAll(dir + "/image_list.txt"), dir + "/image_list.txt");
    ASSERT_TRUE(list) << list.error().message;
    std::vector<cv::Mat> mats;
    std::vector<ImageView<const std::uint8_t>> all;
    std::vector<double> all_exposures;
    for (const StackEntry& e : *list) {
      mats.push_back(cv::imread(dir + "/" + e.file, cv::IMREAD_GRAYSCALE));
      ASSERT_FALSE(mats.back().empty()) << dir << "/" << e.file;
      all_exposures.push_back(e.exposure);
    }
    all.reserve(mats.size());
    for (const cv::Mat& m : mats) {
      all.emplace_back(m.ptr<std::uint8_t>(), m.cols, m.rows, static_cast<std::ptrdiff_t>(m.step));
    }
    auto stack = fitExposureStack(all, all_exposures, *emor);
    ASSERT_TRUE(stack) << scene << ": " << stack.error().message;
    const ExposureRun& run = stack->run;
    std::string dropped;
    for (std::size_t s = 0; s < run.step_scores.size(); ++s) {
      if (!run.step_passes[s]) {
        dropped += fmt::format(" {}->{} ({:.2f})", (*list)[run.order[s]].file,
                               (*list)[run.order[s + 1]].file, run.step_scores[s]);
      }
    }
    std::string steps;
    for (const double e : stack->step_log_errors) {
      steps += fmt::format(" {:+.3f}", e);
    }
    std::vector<ImageView<const std::uint8_t>> views;
    std::vector<double> exposures;
    for (const std::size_t i : stack->images) {
      views.push_back(all[i]);
      exposures.push_back(all_exposures[i]);
    }
    EXPECT_GE(views.size(), 3U) << scene;
    for (const double e : stack->step_log_errors) {
      EXPECT_LE(std::abs(e), StackFitOptions{}.max_step_log_error) << scene;
    }
    auto samples = sampleExposureStack(views, exposures);
    ASSERT_TRUE(samples) << samples.error().message;
    EXPECT_EQ(countOrderRejectedSets(samples->sets), 0U) << scene;
    const ResponseFit* fit = &stack->fit;  // forward EMoR: the calibrator's default
    auto inverse = estimateResponse(samples->sets, {}, &*inv);
    ResponseEstimationOptions quad_opt;
    quad_opt.model = ResponseModelKind::Quadratic;
    auto quad = estimateResponse(samples->sets, quad_opt);
    ASSERT_TRUE(inverse && quad) << scene;
    auto ours = responseConsistency(views, exposures, fit->response);
    auto ours_inv = responseConsistency(views, exposures, inverse->response);
    auto ours_quad = responseConsistency(views, exposures, quad->response);
    auto lin = responseConsistency(views, exposures, linear);
    auto gam = responseConsistency(views, exposures, *gamma22);
    ASSERT_TRUE(ours && ours_inv && ours_quad && lin && gam);
    std::printf(
        "%-13s %zu of %zu images (%g..%g s; sign test failed on:%s; %zu cut for their "
        "ratio; steps' log ratio error:%s)\n"
        "              log-consistency RMS: EMoR %.4f  inverse EMoR %.4f  quadratic %.4f  "
        "linear %.4f  gamma2.2 %.4f  (%zu pixels, %zu fit samples)\n",
        scene, views.size(), all.size(), exposures.front(), exposures.back(),
        dropped.empty() ? " none" : dropped.c_str(), stack->cuts, steps.c_str(), ours->rms_log,
        ours_inv->rms_log, ours_quad->rms_log, lin->rms_log, gam->rms_log, ours->pixels_used,
        fit->samples_used);
    EXPECT_LT(ours->rms_log, ours_quad->rms_log) << scene;
    EXPECT_LT(ours->rms_log, 0.8 * lin->rms_log) << scene;
    EXPECT_LT(ours->rms_log, 0.8 * gam->rms_log) << scene;
  }
}

// A synthetic stack, 64x48, response f, 0.7 grey levels of noise: images rendered at `real`
// exposures (to be listed with other values); radiances log-uniform over 1:256, the brightest
// reaching saturation at exposure `full`.
struct SyntheticStack {
  std::vector<std::vector<std::uint8_t>> pixels;
  std::vector<ImageView<const std::uint8_t>> views;
};
SyntheticStack renderStack(const Response& f, const std::vector<double>& real, double full) {
  const int w = 64;
  const int h = 48;
  SyntheticStack out;
  out.pixels.assign(real.size(), std::vector<std::uint8_t>(static_cast<std::size_t>(w * h)));
  sim::Rng rng(5);
  std::vector<double> radiance(static_cast<std::size_t>(w * h));
  for (double& r : radiance) {
    r = std::exp(rng.uniform(std::log(1.0 / 256.0), 0.0)) / full;
  }
  for (std::size_t i = 0; i < real.size(); ++i) {
    for (std::size_t p = 0; p < radiance.size(); ++p) {
      out.pixels[i][p] =
          static_cast<std::uint8_t>(test::renderPixel(f, radiance[p] * real[i], 0.7, rng));
    }
    out.views.emplace_back(out.pixels[i].data(), w, h, w);
  }
  return out;
}

// Rendered at 1, 2, 4, 8, 8, 32 but listed as 1, 2, 4, 8, 16, 32 (the exposure did not take
// effect at "16"): the "8 -> 16" step fails the sign test, "16 -> 32" (really 4x) passes, and
// the run is the longer part, the first four.
TEST(HdrConsistency, TheRunStopsAtAnExposureThatDidNotTakeEffect) {
  const Response linear;
  const SyntheticStack stack = renderStack(linear, {1, 2, 4, 8, 8, 32}, 32.0);
  const std::vector<double> listed = {1, 2, 4, 8, 16, 32};
  StackSamplingOptions sampling;
  sampling.pixels = 2000;
  auto run = consistentExposureRun(stack.views, listed, sampling);
  ASSERT_TRUE(run) << run.error().message;
  ASSERT_EQ(run->step_passes.size(), 5U);
  EXPECT_FALSE(run->step_passes[3]) << run->step_scores[3];
  EXPECT_LT(std::abs(run->step_scores[3]), 0.3);
  for (const std::size_t s : {0U, 1U, 2U, 4U}) {
    EXPECT_TRUE(run->step_passes[s]) << "step " << s << ": " << run->step_scores[s];
  }
  EXPECT_EQ(run->images, (std::vector<std::size_t>{0, 1, 2, 3}));
}

// An EMoR response, rendered at 1, 2, 4, 8, 11, 22, listed as 1, 2, 4, 8, 16, 32: every step is
// brighter, so the sign test passes all of them, but "8 -> 16" shows 1.375x. The ratio check cuts
// it and the response is refitted on the first four images, close to the truth; fitted on all six
// it is not.
TEST(HdrConsistency, AStepThatShowsAnotherRatioThanListedIsCut) {
  const std::string emor_path = sharedData("emor/emor.txt");
  LUMASLAM_REQUIRE_SHARED_FILE(emor_path);
  auto emor = readEmor(emor_path);
  ASSERT_TRUE(emor) << emor.error().message;
  const Response truth = test::randomEmorResponses(*emor, 1, 17).front();
  const SyntheticStack stack = renderStack(truth, {1, 2, 4, 8, 11, 22}, 8.0);
  const std::vector<double> listed = {1, 2, 4, 8, 16, 32};
  StackFitOptions options;
  options.sampling.pixels = 3000;
  auto fit = fitExposureStack(stack.views, listed, *emor, options);
  ASSERT_TRUE(fit) << fit.error().message;
  EXPECT_EQ(fit->run.images.size(), 6U);  // the sign test passes every step
  EXPECT_EQ(fit->cuts, 1U);
  EXPECT_EQ(fit->images, (std::vector<std::size_t>{0, 1, 2, 3}));
  auto all = sampleExposureStack(stack.views, listed, options.sampling);
  ASSERT_TRUE(all);
  auto unguarded = estimateForwardEmorResponse(all->sets, *emor);
  ASSERT_TRUE(unguarded);
  const double e_fit = responseRmse(fit->fit.response, truth);
  const double e_all = responseRmse(unguarded->response, truth);
  std::printf("response RMSE: %.2f %% after the cut, %.2f %% on all six images\n", 100.0 * e_fit,
              100.0 * e_all);
  EXPECT_LT(e_fit, 0.02);
  EXPECT_GT(e_all, 2.0 * e_fit);
}

}  // namespace
}  // namespace lumaslam::photometric
