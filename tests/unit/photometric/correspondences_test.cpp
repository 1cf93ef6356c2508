// Correspondence filtering on two rendered images of a translated texture with known exposure
// ratio: each rejection reason fires on the matches planted for it, the good matches survive,
// and the emitted samples satisfy g(M1) = k g(M2).
#include "photometric/correspondences.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

#include <gtest/gtest.h>

#include "photometric/response.h"

namespace lumaslam::photometric {
namespace {

constexpr int kW = 320;
constexpr int kH = 240;
constexpr float kTx = 6.3F;
constexpr float kTy = 2.1F;
constexpr double kRatio = 1.5;  // e1 / e2

double radiance(double x, double y) {
  return 0.3 + 0.2 * std::sin(0.3 * x) * std::cos(0.25 * y) + 0.1 * std::sin(0.05 * x + 0.07 * y);
}

struct Scene {
  Response response = Response::builtin();
  ImageU8 image1{kW, kH};
  ImageU8 image2{kW, kH};
  Scene() {
    for (int y = 0; y < kH; ++y) {
      for (int x = 0; x < kW; ++x) {
        const double l1 = radiance(x, y);
        const double l2 = radiance(x - static_cast<double>(kTx), y - static_cast<double>(kTy));
        image1.view()(x, y) = static_cast<std::uint8_t>(
            std::lround(response.forward(static_cast<float>(kRatio * l1))));
        image2.view()(x, y) =
            static_cast<std::uint8_t>(std::lround(response.forward(static_cast<float>(l2))));
      }
    }
    // A blown-out window in frame 1.
    for (int y = 100; y < 140; ++y) {
      for (int x = 200; x < 240; ++x) {
        image1.view()(x, y) = 255;
      }
    }
  }
};

std::vector<KeypointMatch> goodMatches() {
  std::vector<KeypointMatch> m;
  for (int y = 20; y < kH - 20; y += 12) {
    for (int x = 20; x < kW - 20; x += 12) {
      const auto fx = static_cast<float>(x) + 0.37F;
      const auto fy = static_cast<float>(y) + 0.61F;
      m.push_back({fx, fy, fx + kTx, fy + kTy});
    }
  }
  return m;
}

bool inWindow(const KeypointMatch& m) {
  return m.x1 >= 196.0F && m.x1 < 244.0F && m.y1 >= 96.0F && m.y1 < 144.0F;
}

class CorrespondencesBySampleMode : public ::testing::TestWithParam<SampleMode> {};

TEST_P(CorrespondencesBySampleMode, EachRejectionFiresAndGoodMatchesSurvive) {
  const Scene scene;
  CorrespondenceOptions opt;
  opt.sample = GetParam();
  const bool flat = opt.sample == SampleMode::Flat;
  std::vector<KeypointMatch> matches = goodMatches();
  const std::size_t good = matches.size();
  const auto in_window =
      static_cast<std::size_t>(std::count_if(matches.begin(), matches.end(), inWindow));
  // Planted: 4 at the border, 5 displacement outliers, 6 moving against their block's flow.
  matches.push_back({0.2F, 50.0F, 6.5F, 52.1F});
  matches.push_back({100.0F, 0.8F, 106.3F, 2.9F});
  matches.push_back({100.0F, 100.0F, static_cast<float>(kW) - 1.0F, 100.0F});
  matches.push_back({std::nanf(""), 10.0F, 10.0F, 10.0F});
  for (int i = 0; i < 5; ++i) {
    const auto x = 40.0F + 30.0F * static_cast<float>(i);
    matches.push_back({x, 60.0F, x + 70.0F, 20.0F});
  }
  for (int i = 0; i < 6; ++i) {
    const auto x = 30.0F + 40.0F * static_cast<float>(i);
    matches.push_back({x, 180.0F, x - kTx, 180.0F + kTy});  // same speed, reversed x
  }
  std::vector<PixelPair> out(matches.size() * 9);
  CorrespondenceWorkspace ws;
  const CorrespondenceStats stats = filterCorrespondences(
      matches, scene.image1.view(), scene.image2.view(), kRatio, out, opt, &ws);
  EXPECT_EQ(stats.input, matches.size());
  EXPECT_EQ(stats.border, 4U);
  EXPECT_EQ(stats.displacement_outliers, 5U);
  EXPECT_EQ(stats.direction_outliers, 6U);
  EXPECT_GE(stats.black_or_saturated, in_window);
  EXPECT_EQ(stats.order_contradictions, 0U);
  // Sub-pixel refinement (on by default) may drop a few good matches it cannot align.
  EXPECT_EQ(stats.accepted + stats.black_or_saturated + stats.refine_failures + stats.not_flat,
            good);
  EXPECT_LE(stats.refine_failures, good / 20);
  EXPECT_EQ(stats.input, stats.accepted + stats.border + stats.displacement_outliers +
                             stats.direction_outliers + stats.black_or_saturated +
                             stats.order_contradictions + stats.refine_failures + stats.not_flat +
                             stats.out_of_capacity);
  if (flat) {
    EXPECT_LE(stats.pairs_written, 9 * stats.accepted);
    EXPECT_GE(stats.pairs_written, 3 * stats.accepted);
    EXPECT_GT(stats.accepted, good / 2);
  } else {
    EXPECT_EQ(stats.not_flat, 0U);
    EXPECT_EQ(stats.pairs_written, 9 * stats.accepted);
  }
  // The samples are photometrically consistent: g(M1) / g(M2) ~ k, radii match positions.
  std::vector<double> ratios;
  const RadiusMap radius(kW, kH);
  for (std::size_t i = 0; i < stats.pairs_written; ++i) {
    const PixelPair& p = out[i];
    EXPECT_GT(p.m1, 3.0F);
    EXPECT_LT(p.m1, 252.0F);
    EXPECT_GE(p.r1, 0.0F);
    EXPECT_LE(p.r1, 1.0F);
    ratios.push_back(static_cast<double>(scene.response.inverse(p.m1)) /
                     static_cast<double>(scene.response.inverse(p.m2)));
  }
  std::nth_element(ratios.begin(), ratios.begin() + static_cast<std::ptrdiff_t>(ratios.size() / 2),
                   ratios.end());
  EXPECT_NEAR(ratios[ratios.size() / 2], kRatio, 0.02 * kRatio);
  if (!flat) {
    EXPECT_NEAR(static_cast<double>(out[4].r1),
                radius(static_cast<double>(matches[0].x1), static_cast<double>(matches[0].y1)),
                1e-5);  // patch centre of match 0
  }
}

INSTANTIATE_TEST_SUITE_P(Modes, CorrespondencesBySampleMode,
                         ::testing::Values(SampleMode::Patch, SampleMode::Flat),
                         [](const ::testing::TestParamInfo<SampleMode>& mode) {
                           return mode.param == SampleMode::Flat ? "Flat" : "Patch";
                         });

// The reason for flat sampling: with the frame-2 position a fraction of a pixel off (as a
// tracker leaves it without refinement), samples on the keypoint's gradients disagree with the
// truth by several grey levels, flat samples next to it barely.
TEST(Correspondences, FlatSamplesAreInsensitiveToAPositionError) {
  const Scene scene;
  std::vector<KeypointMatch> matches = goodMatches();
  for (KeypointMatch& m : matches) {
    m.x2 += 0.35F;
    m.y2 -= 0.25F;
  }
  const auto spread = [&](SampleMode mode, bool average = false) {
    CorrespondenceOptions opt;
    opt.sample = mode;
    opt.flat_average = average;
    opt.refine = false;
    std::vector<PixelPair> out(matches.size() * samplesPerMatch(opt));
    const auto stats =
        filterCorrespondences(matches, scene.image1.view(), scene.image2.view(), kRatio, out, opt);
    EXPECT_GT(stats.accepted, matches.size() / 3);
    // Error of M1 against its prediction from M2 with the true response: f(k g(M2)).
    double ss = 0.0;
    for (std::size_t i = 0; i < stats.pairs_written; ++i) {
      const double pred = static_cast<double>(
          scene.response.forward(static_cast<float>(kRatio) * scene.response.inverse(out[i].m2)));
      ss += (static_cast<double>(out[i].m1) - pred) * (static_cast<double>(out[i].m1) - pred);
    }
    return std::sqrt(ss / static_cast<double>(std::max<std::size_t>(stats.pairs_written, 1)));
  };
  const double patch = spread(SampleMode::Patch);
  const double flat = spread(SampleMode::Flat);
  const double mean = spread(SampleMode::Flat, true);
  std::printf(
      "grey RMS vs truth with a 0.43 px position error: patch %.2f, flat %.2f, flat mean %.2f\n",
      patch, flat, mean);
  EXPECT_LT(mean, 0.4 * patch) << "patch " << patch << " flat mean " << mean;
  EXPECT_GT(patch, 1.5) << "the planted position error should show on the patch samples";
  EXPECT_LT(flat, 0.4 * patch) << "patch " << patch << " flat " << flat;
}

// Frame 2 is frame 1 magnified 1.2x and turned 3 degrees about the image centre (the camera
// approached the scene and rolled), with the exposure ratio kRatio. A window matched by a shift
// pairs pixels away from the keypoint with other scene points; matched by a similarity it pairs
// the same points.
TEST(Correspondences, SimilarityRefinementPairsTheSamePointsUnderMagnification) {
  constexpr double kScale = 1.2;
  const double theta = 3.0 * std::numbers::pi / 180.0;
  const double cx = 0.5 * (kW - 1);
  const double cy = 0.5 * (kH - 1);
  const Response response = Response::builtin();
  ImageU8 image1(kW, kH);
  ImageU8 image2(kW, kH);
  const auto to2 = [&](double x, double y, double& u, double& v) {
    u = cx + kScale * (std::cos(theta) * (x - cx) - std::sin(theta) * (y - cy));
    v = cy + kScale * (std::sin(theta) * (x - cx) + std::cos(theta) * (y - cy));
  };
  for (int y = 0; y < kH; ++y) {
    for (int x = 0; x < kW; ++x) {
      // Frame 2's pixel (x, y) sees frame 1's point to2^-1(x, y).
      const double dx = (x - cx) / kScale;
      const double dy = (y - cy) / kScale;
      const double x1 = cx + std::cos(theta) * dx + std::sin(theta) * dy;
      const double y1 = cy - std::sin(theta) * dx + std::cos(theta) * dy;
      image1.view()(x, y) = static_cast<std::uint8_t>(
          std::lround(response.forward(static_cast<float>(kRatio * radiance(x, y)))));
      image2.view()(x, y) = static_cast<std::uint8_t>(
          std::lround(response.forward(static_cast<float>(radiance(x1, y1)))));
    }
  }
  std::vector<KeypointMatch> matches;
  for (int y = 30; y < kH - 30; y += 10) {
    for (int x = 40; x < kW - 40; x += 10) {
      double u = 0.0;
      double v = 0.0;
      to2(x + 0.37, y + 0.61, u, v);
      if (u < 20.0 || v < 20.0 || u > kW - 21.0 || v > kH - 21.0) {
        continue;
      }
      // The tracker's position, a few tenths of a pixel off.
      matches.push_back({static_cast<float>(x) + 0.37F, static_cast<float>(y) + 0.61F,
                         static_cast<float>(u) + 0.3F, static_cast<float>(v) - 0.2F});
    }
  }
  const auto run = [&](bool similarity, std::size_t& accepted) {
    CorrespondenceOptions opt;
    opt.refine_similarity = similarity;
    opt.sigma_factor = 10.0;  // the displacement grows with the distance to the centre
    opt.angle_tolerance_deg = 180.0;
    std::vector<PixelPair> out(matches.size() * samplesPerMatch(opt));
    const auto stats =
        filterCorrespondences(matches, image1.view(), image2.view(), kRatio, out, opt);
    accepted = stats.accepted;
    double ss = 0.0;
    for (std::size_t i = 0; i < stats.pairs_written; ++i) {
      const double pred = static_cast<double>(
          response.forward(static_cast<float>(kRatio) * response.inverse(out[i].m2)));
      ss += (static_cast<double>(out[i].m1) - pred) * (static_cast<double>(out[i].m1) - pred);
    }
    return std::sqrt(ss / static_cast<double>(std::max<std::size_t>(stats.pairs_written, 1)));
  };
  std::size_t shift_accepted = 0;
  std::size_t sim_accepted = 0;
  const double shift = run(false, shift_accepted);
  const double sim = run(true, sim_accepted);
  std::printf(
      "grey RMS vs truth under 1.2x magnification: shift %.2f (%zu matches), similarity "
      "%.2f (%zu of %zu)\n",
      shift, shift_accepted, sim, sim_accepted, matches.size());
  EXPECT_GT(sim_accepted, matches.size() / 2);
  EXPECT_LT(sim, 0.5 * shift) << "shift " << shift << " similarity " << sim;
  EXPECT_LT(sim, 1.0);
}

TEST(Correspondences, OrderContradictingTheExposureRatioIsRejected) {
  const Scene scene;
  const std::vector<KeypointMatch> matches = goodMatches();
  std::vector<KeypointMatch> swapped;
  swapped.reserve(matches.size());
  for (const auto& m : matches) {
    swapped.push_back({m.x2, m.y2, m.x1, m.y1});
  }
  std::vector<PixelPair> out(matches.size() * 25);
  CorrespondenceOptions opt;
  opt.sample = SampleMode::Patch;
  opt.patch_radius = 2;
  // Frame 2 is the darker one, but we claim k = 1.5 for (2, 1): every usable patch contradicts.
  const auto stats =
      filterCorrespondences(swapped, scene.image2.view(), scene.image1.view(), kRatio, out, opt);
  EXPECT_EQ(stats.accepted, 0U);
  EXPECT_GT(stats.order_contradictions, matches.size() / 2);
  // Unknown ratio: no order test.
  const auto unknown = filterCorrespondences(swapped, scene.image2.view(), scene.image1.view(),
                                             std::nan(""), out, opt);
  EXPECT_EQ(unknown.order_contradictions, 0U);
  EXPECT_EQ(unknown.pairs_written, 25 * unknown.accepted);
}

TEST(Correspondences, OutputCapacityIsRespected) {
  const Scene scene;
  const std::vector<KeypointMatch> matches = goodMatches();
  std::vector<PixelPair> out(9 * 10 + 5);
  CorrespondenceOptions patch;
  patch.sample = SampleMode::Patch;
  const auto stats =
      filterCorrespondences(matches, scene.image1.view(), scene.image2.view(), kRatio, out, patch);
  EXPECT_EQ(stats.accepted, 10U);
  EXPECT_EQ(stats.pairs_written, 90U);
  EXPECT_GT(stats.out_of_capacity, 0U);
  const auto flat =
      filterCorrespondences(matches, scene.image1.view(), scene.image2.view(), kRatio, out);
  EXPECT_LE(flat.pairs_written, out.size());
  EXPECT_GT(flat.out_of_capacity, 0U);
  // Nothing in, nothing out.
  const auto empty =
      filterCorrespondences({}, scene.image1.view(), scene.image2.view(), kRatio, out);
  EXPECT_EQ(empty.input, 0U);
  EXPECT_EQ(empty.pairs_written, 0U);
}

}  // namespace
}  // namespace lumaslam::photometric
