// Presets, the written sequence (round trip through our own readers), determinism, and the
// writer's all-or-nothing behaviour.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include <gtest/gtest.h>

#include "io/dataset.h"
#include "io/photometric_files.h"
#include "io/trajectory.h"
#include "sim/simulator.h"

namespace lumaslam {
namespace {

namespace fs = std::filesystem;

fs::path tempDir(const std::string& name) {
  fs::path p = fs::path(testing::TempDir()) / name;
  fs::remove_all(p);
  return p;
}

sim::SimConfig small(const std::string& preset, std::uint64_t seed = 3, int frames = 30) {
  auto c = sim::presetConfig(preset, seed);
  EXPECT_TRUE(c) << preset;
  c->width = 160;
  c->height = 120;
  c->frames = frames;
  c->scene.texture_size = 256;
  c->response = "builtin";
  sim::finalizeConfig(*c);
  return *c;
}

TEST(Presets, MotionIsHandHeldLikeAndLoopsBack) {
  for (const auto& name : sim::presetNames()) {
    for (std::uint64_t seed : {1U, 2U, 3U}) {
      auto c = sim::presetConfig(name, seed);
      ASSERT_TRUE(c) << name;
      const sim::CameraPath path(c->motion, seed);
      const auto& st = path.stats();
      SCOPED_TRACE(name + " seed " + std::to_string(seed));
      EXPECT_GE(st.mean_speed, 0.3);
      EXPECT_LE(st.mean_speed, 1.5);
      EXPECT_LE(st.max_angular_rate_deg, 90.0 * 1.02);
      EXPECT_EQ(c->fps, 30.0);
      // Closed: the pose at T equals the pose at 0.
      const SE3d a = path.pose(0.0);
      const SE3d b = path.pose(path.duration());
      EXPECT_LT((a.translation() - b.translation()).norm(), 1e-9);
      EXPECT_LT((a.so3().inverse() * b.so3()).log().norm(), 1e-9);
    }
  }
  auto loop = sim::presetConfig("loop", 1);
  ASSERT_TRUE(loop);
  EXPECT_GT(loop->frames / loop->fps, 60.0);
  EXPECT_FALSE(sim::presetConfig("nope", 1));
}

TEST(Presets, CameraStaysInsideTheRoomAndClearOfTheFurniture) {
  for (const auto& name : sim::presetNames()) {
    auto s = sim::Simulator::create(small(name, 4, 60));
    ASSERT_TRUE(s) << name;
    const sim::Scene& scene = (*s)->scene();
    for (const auto& p : (*s)->path().samples(0.02)) {
      for (int a = 0; a < 3; ++a) {
        EXPECT_GT(p[static_cast<std::size_t>(a)], scene.room().lo[a] + 0.3F) << name;
        EXPECT_LT(p[static_cast<std::size_t>(a)], scene.room().hi[a] - 0.3F) << name;
      }
      for (const sim::Box& b : scene.boxes()) {
        float d2 = 0;
        for (int a = 0; a < 3; ++a) {
          const float d = std::max({b.lo[a] - p[static_cast<std::size_t>(a)], 0.0F,
                                    p[static_cast<std::size_t>(a)] - b.hi[a]});
          d2 += d * d;
        }
        EXPECT_GT(std::sqrt(d2), 0.4F) << name;
      }
    }
  }
}

TEST(Presets, ExposureBehaviour) {
  // const: one exposure; autoexp: the controller swings with the window.
  auto c = sim::Simulator::create(small("const", 1, 20));
  ASSERT_TRUE(c);
  ImageU8 img;
  const double e0 = (*c)->next(img).exposure_ms;
  for (int i = 1; i < 20; ++i) {
    EXPECT_EQ((*c)->next(img).exposure_ms, e0);
  }
  auto a = sim::Simulator::create(small("autoexp", 1, 300));
  ASSERT_TRUE(a);
  double lo = 1e9;
  double hi = 0;
  double mean_err = 0;
  for (int i = 0; i < 300; ++i) {
    const auto f = (*a)->next(img);
    lo = std::min(lo, f.exposure_ms);
    hi = std::max(hi, f.exposure_ms);
    mean_err += std::abs(f.mean_grey - 105.0) / 300.0;
  }
  EXPECT_GT(hi / lo, 1.5) << "the auto-exposure never swung";
  EXPECT_LT(mean_err, 30.0) << "the auto-exposure does not hold its target";
}

// Writing, then reading back through the project's own dataset reader and inverting the
// written pcalib.txt / vignette.png / exposures recovers the rendered irradiance to within
// quantisation (noise off).
TEST(Sequence, WrittenCalibrationInvertsTheRenderedRadiance) {
  const fs::path dir = tempDir("sim_roundtrip");
  sim::SimConfig cfg = small("autoexp", 8, 12);
  cfg.sensor.noise = false;
  auto summary = sim::writeSequence(cfg, dir.string(), {});
  ASSERT_TRUE(summary) << summary.error().message;
  EXPECT_EQ(summary->frames, 12);

  auto ds = io::openDataset(dir.string());
  ASSERT_TRUE(ds) << ds.error().message;
  ASSERT_EQ((*ds)->frames().size(), 12U);
  ASSERT_TRUE((*ds)->photometric().inverse_response);
  ASSERT_TRUE((*ds)->photometric().vignette);
  const auto& g = *(*ds)->photometric().inverse_response;
  const ImageF32& V = *(*ds)->photometric().vignette;

  // The truth: re-render the same sequence (deterministic) keeping the radiance.
  auto s = sim::Simulator::create(cfg);
  ASSERT_TRUE(s);
  ImageU8 rendered;
  ImageU8 loaded(cfg.width, cfg.height);
  ImageF32 radiance;
  const double k = cfg.sensor.sensitivity * cfg.sensor.gain;
  int checked = 0;
  for (std::size_t i = 0; i < 12; ++i) {
    const auto info = (*s)->next(rendered, &radiance);
    const auto& fr = (*ds)->frames()[i];
    ASSERT_TRUE(fr.exposure_known);
    EXPECT_NEAR(fr.exposure_us, info.exposure_ms * 1e3, 1e-3);
    ASSERT_TRUE((*ds)->loadImage(i, loaded.view()));
    for (int y = 0; y < cfg.height; y += 3) {
      for (int x = 0; x < cfg.width; x += 3) {
        const int m = loaded.view()(x, y);
        ASSERT_EQ(m, rendered.view()(x, y));
        if (m == 0 || m == 255) {
          continue;  // black or saturated: no information
        }
        // g is written in 0..255 (DSO); E = g / 255.
        const auto gm = [&](int j) { return static_cast<double>(g[static_cast<std::size_t>(j)]); };
        const auto vig = static_cast<double>(V.view()(x, y));
        const auto rad = static_cast<double>(radiance.view()(x, y));
        const double e_rec = gm(m) / 255.0;
        const double e_true = rad * vig * fr.exposure_us * 1e-3 * k;
        const double step = 0.5 / 255.0 * std::max(gm(m + 1) - gm(m), gm(m) - gm(m - 1));
        ASSERT_NEAR(e_rec, e_true, step + 1e-5) << "frame " << i << " pixel " << x << "," << y;
        // And the radiance itself, the quantity SLAM wants photometrically corrected:
        const double l_rec = e_rec / (vig * fr.exposure_us * 1e-3 * k);
        EXPECT_NEAR(l_rec, rad, (step + 1e-5) / (vig * fr.exposure_us * 1e-3 * k));
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 10000);

  // Ground truth: one pose per frame, at the frames' timestamps.
  auto gt = io::readTumTrajectory((dir / "groundtruth.txt").string());
  ASSERT_TRUE(gt);
  ASSERT_EQ(gt->size(), 12U);
  for (std::size_t i = 0; i < 12; ++i) {
    EXPECT_EQ((*gt)[i].t_ns, (*ds)->frames()[i].t_ns);
  }
  // truth.json names the parameters and the seed.
  std::ifstream tj(dir / "truth.json");
  const auto truth = nlohmann::json::parse(tj);
  EXPECT_EQ(truth["seed"], 8);
  EXPECT_EQ(truth["preset"], "autoexp");
  EXPECT_NEAR(truth["vignette"]["corner"].get<double>(), static_cast<double>(V.view()(0, 0)), 1e-4);
  EXPECT_GE(truth["vignette"]["corner"].get<double>(), 0.4);
  EXPECT_LE(truth["vignette"]["corner"].get<double>(), 0.7);
  fs::remove_all(dir);
}

TEST(Sequence, DeterministicBySeed) {
  auto render = [](std::uint64_t seed) {
    auto s = sim::Simulator::create(small("dark", seed, 3));
    EXPECT_TRUE(s);
    ImageU8 img;
    std::vector<std::uint8_t> all;
    for (int i = 0; i < 3; ++i) {
      (*s)->next(img);
      all.insert(all.end(), img.data(), img.data() + img.pixelCount());
    }
    return all;
  };
  const auto a = render(21);
  EXPECT_EQ(a, render(21));
  EXPECT_NE(a, render(22));
}

TEST(Sequence, RefusesANonEmptyFolderAndReplacesItWithForce) {
  const fs::path dir = tempDir("sim_exists");
  fs::create_directories(dir);
  std::ofstream(dir / "keep.txt") << "mine";
  auto r = sim::writeSequence(small("const", 1, 2), dir.string(), {});
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::Usage);
  EXPECT_NE(r.error().message.find("--force"), std::string::npos);
  EXPECT_TRUE(fs::exists(dir / "keep.txt"));
  sim::WriteOptions force;
  force.force = true;
  ASSERT_TRUE(sim::writeSequence(small("const", 1, 2), dir.string(), force));
  EXPECT_FALSE(fs::exists(dir / "keep.txt"));
  EXPECT_TRUE(fs::exists(dir / "truth.json"));
  fs::remove_all(dir);
}

TEST(Sequence, InterruptedRunLeavesNothingBehind) {
  const fs::path dir = tempDir("sim_interrupted");
  sim::WriteOptions opts;
  int polls = 0;
  opts.stop = [&polls] { return ++polls > 3; };
  auto r = sim::writeSequence(small("const", 1, 10), dir.string(), opts);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("interrupted after 3 of 10"), std::string::npos)
      << r.error().message;
  EXPECT_FALSE(fs::exists(dir));
  for (const auto& e : fs::directory_iterator(dir.parent_path())) {
    EXPECT_EQ(e.path().filename().string().find(".sim_interrupted.partial"), std::string::npos);
  }
}

TEST(Sequence, BadSettingsAreUsageErrors) {
  sim::SimConfig c = small("const");
  c.width = 8;
  auto s = sim::Simulator::create(c);
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().kind, ErrorKind::Usage);
  c = small("const");
  c.response = "/nonexistent/pcalib.txt";
  s = sim::Simulator::create(c);
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("/nonexistent/pcalib.txt"), std::string::npos);
}

}  // namespace
}  // namespace lumaslam
