// Textures, scene intersection and the renderer's geometry against the ground-truth files.
#include <cmath>
#include <filesystem>
#include <random>

#include <gtest/gtest.h>

#include "core/camera.h"
#include "io/camera_file.h"
#include "io/trajectory.h"
#include "sim/rng.h"
#include "sim/simulator.h"
#include "sim/texture.h"

namespace lumaslam {
namespace {

namespace fs = std::filesystem;

sim::SimConfig smallConfig(const std::string& preset, std::uint64_t seed = 5) {
  auto c = sim::presetConfig(preset, seed);
  EXPECT_TRUE(c);
  c->width = 160;
  c->height = 120;
  c->frames = 45;
  c->scene.texture_size = 256;
  c->response = "builtin";
  sim::finalizeConfig(*c);
  return *c;
}

TEST(Texture, MipLevelsAreBlockAveragesAndSamplingIsPeriodic) {
  sim::MipTexture tex(sim::generateTexture(sim::TextureKind::DeadLeaves, 64, 0.004, 9));
  ASSERT_EQ(tex.levels(), 7);
  // Level 2 texel (3, 5) is the mean of the 4x4 level-0 block (to the 16-bit storage step).
  double sum = 0;
  for (int y = 20; y < 24; ++y) {
    for (int x = 12; x < 16; ++x) {
      sum += static_cast<double>(tex.texel(0, x, y));
    }
  }
  EXPECT_NEAR(tex.texel(2, 3, 5), sum / 16.0, 2e-5);
  // Bilinear at a texel centre returns the texel; shifting by the period changes nothing.
  EXPECT_NEAR(tex.sample(12.5F, 20.5F, 0.0F), tex.texel(0, 12, 20), 1e-6);
  EXPECT_NEAR(tex.sample(12.3F + 64.0F, 20.7F + 128.0F, 1.3F), tex.sample(12.3F, 20.7F, 1.3F),
              1e-5);
  // The coarsest level is the mean of the whole texture.
  double all = 0;
  for (int y = 0; y < 64; ++y) {
    for (int x = 0; x < 64; ++x) {
      all += static_cast<double>(tex.texel(0, x, y));
    }
  }
  EXPECT_NEAR(tex.sample(5.0F, 7.0F, 20.0F), all / (64.0 * 64.0), 2e-5);
}

TEST(Texture, EveryKindStaysInTheAlbedoRangeAndPlainIsNearlyFlat) {
  for (auto kind : {sim::TextureKind::DeadLeaves, sim::TextureKind::Noise, sim::TextureKind::Bricks,
                    sim::TextureKind::Tiles, sim::TextureKind::Poster, sim::TextureKind::Plain}) {
    const ImageF32 t = sim::generateTexture(kind, 128, 0.004, 1);
    float lo = 1;
    float hi = 0;
    for (std::size_t i = 0; i < t.pixelCount(); ++i) {
      lo = std::min(lo, t.data()[i]);
      hi = std::max(hi, t.data()[i]);
    }
    EXPECT_GE(lo, 0.03F) << sim::textureKindName(kind);
    EXPECT_LE(hi, 0.95F) << sim::textureKindName(kind);
    if (kind == sim::TextureKind::Plain) {
      EXPECT_LT(hi - lo, 0.05F);
    } else {
      EXPECT_GT(hi - lo, 0.2F) << sim::textureKindName(kind);
    }
  }
}

// A scene point seen through pixel (u, v) at a written ground-truth pose projects back to
// (u, v) with the written camera.txt: renderer, groundtruth.txt and camera.txt agree.
TEST(Render, SeenPointsProjectWhereGroundTruthAndCameraFileSay) {
  const fs::path dir = fs::path(testing::TempDir()) / "sim_geometry";
  fs::remove_all(dir);
  sim::SimConfig cfg = smallConfig("const");
  ASSERT_TRUE(sim::writeSequence(cfg, dir.string(), {}));
  auto gt = io::readTumTrajectory((dir / "groundtruth.txt").string());
  ASSERT_TRUE(gt) << gt.error().message;
  ASSERT_EQ(gt->size(), 45U);
  auto spec = io::readCameraFile((dir / "camera.txt").string());
  ASSERT_TRUE(spec) << spec.error().message;
  auto camera = makeCamera(*spec);
  ASSERT_TRUE(camera) << camera.error().message;

  auto simulator = sim::Simulator::create(cfg);
  ASSERT_TRUE(simulator);
  sim::Rng rng(1);
  for (std::size_t i = 0; i < gt->size(); i += 11) {
    const io::StampedPose& p = (*gt)[i];
    const SE3d T_world_cam(p.q, p.t);
    for (int k = 0; k < 50; ++k) {
      const double u = rng.uniform(0, 159);
      const double v = rng.uniform(0, 119);
      const Eigen::Vector3d pw = (*simulator)->renderer().pointAt(T_world_cam, u, v);
      const Eigen::Vector3d pc = T_world_cam.inverse() * pw;
      Eigen::Vector2d uv;
      ASSERT_TRUE(camera->project(pc, &uv));
      EXPECT_NEAR(uv.x(), u, 2e-3) << "frame " << i;
      EXPECT_NEAR(uv.y(), v, 2e-3) << "frame " << i;
      // Indoor depth range and inside the room.
      EXPECT_GT(pc.z(), 0.05);
      EXPECT_LT(pc.norm(), 20.0);
    }
  }
  fs::remove_all(dir);
}

// The rendered image content moves with the ground-truth motion: the radiance at pixel x of
// frame a equals the radiance at the projection of x's scene point into frame b (Lambertian
// scene), and a wrong pose breaks that.
TEST(Render, ImageContentIsConsistentWithTheGroundTruthMotion) {
  sim::SimConfig cfg = smallConfig("const");
  cfg.render.edge_supersampling = false;
  auto s = sim::Simulator::create(cfg);
  ASSERT_TRUE(s);
  std::vector<ImageF32> radiance(10);
  std::vector<SE3d> poses;
  poses.reserve(10);
  ImageU8 frame;
  for (int i = 0; i < 10; ++i) {
    poses.push_back((*s)->next(frame, &radiance[static_cast<std::size_t>(i)]).T_world_cam);
  }
  const auto& k = (*s)->intrinsics();
  auto bilinear = [](const ImageF32& img, double x, double y) {
    const int x0 = static_cast<int>(std::floor(x));
    const int y0 = static_cast<int>(std::floor(y));
    const double wx = x - x0;
    const double wy = y - y0;
    const auto vv = img.view();
    const auto v = [&](int px, int py) { return static_cast<double>(vv(px, py)); };
    return (1 - wy) * ((1 - wx) * v(x0, y0) + wx * v(x0 + 1, y0)) +
           wy * ((1 - wx) * v(x0, y0 + 1) + wx * v(x0 + 1, y0 + 1));
  };
  auto median_error = [&](int a, const SE3d& pose_b, int b) {
    std::vector<double> errs;
    sim::Rng rng(2);
    for (int n = 0; n < 2000; ++n) {
      const int u = 8 + static_cast<int>(rng.below(static_cast<std::uint32_t>(k.width - 16)));
      const int v = 8 + static_cast<int>(rng.below(static_cast<std::uint32_t>(k.height - 16)));
      const Eigen::Vector3d pw = (*s)->renderer().pointAt(poses[static_cast<std::size_t>(a)], u, v);
      const Eigen::Vector3d pc = pose_b.inverse() * pw;
      const double ub = k.fx * pc.x() / pc.z() + k.cx;
      const double vb = k.fy * pc.y() / pc.z() + k.cy;
      if (pc.z() < 0.1 || ub < 1 || vb < 1 || ub > k.width - 2 || vb > k.height - 2) {
        continue;
      }
      const double la = static_cast<double>(radiance[static_cast<std::size_t>(a)].view()(u, v));
      errs.push_back(std::abs(bilinear(radiance[static_cast<std::size_t>(b)], ub, vb) - la) /
                     std::max(la, 1e-3));
    }
    EXPECT_GT(errs.size(), 500U);
    std::nth_element(errs.begin(), errs.begin() + static_cast<long>(errs.size() / 2), errs.end());
    return errs[errs.size() / 2];
  };
  const double right = median_error(0, poses[4], 4);
  const double wrong = median_error(0, poses[9], 4);
  EXPECT_LT(right, 0.03);
  EXPECT_GT(wrong, 3 * right);
}

TEST(Render, MotionBlurAveragesSubFramesOnlyWhenMoving) {
  sim::SimConfig cfg = smallConfig("fast");
  auto s = sim::Simulator::create(cfg);
  ASSERT_TRUE(s);
  ImageF32 sharp;
  ImageF32 blurred;
  const int n_sharp = (*s)->renderer().render((*s)->path(), 0.5, 0.0, sharp);
  // 40 ms at this small size: several pixels of motion.
  const int n_blur = (*s)->renderer().render((*s)->path(), 0.5, 0.040, blurred);
  EXPECT_EQ(n_sharp, 1);
  EXPECT_GE(n_blur, 2);
  // Blur lowers the high-frequency energy (sum of squared horizontal differences).
  auto energy = [](const ImageF32& img) {
    double e = 0;
    const auto v = img.view();
    for (int y = 0; y < img.height(); ++y) {
      for (int x = 1; x < img.width(); ++x) {
        const double d = static_cast<double>(v(x, y) - v(x - 1, y));
        e += d * d;
      }
    }
    return e;
  };
  EXPECT_LT(energy(blurred), 0.9 * energy(sharp));
}

// Rolling shutter: the centre row is exposed at the frame's timestamp (the ground-truth pose),
// so it matches the global-shutter render; rows far from it see the camera elsewhere.
TEST(Render, RollingShutterCentreRowIsTheGroundTruthPose) {
  sim::SimConfig cfg = smallConfig("fast");
  cfg.height = 121;  // an odd height has an exact centre row
  cfg.render.edge_supersampling = false;
  auto s = sim::Simulator::create(cfg);
  ASSERT_TRUE(s);
  sim::RenderSettings rs = cfg.render;
  rs.motion_blur = false;
  sim::Renderer global((*s)->scene(), (*s)->intrinsics(), rs);
  rs.line_time_s = 100e-6;
  sim::Renderer rolling((*s)->scene(), (*s)->intrinsics(), rs);
  ImageF32 a;
  ImageF32 b;
  global.render((*s)->path(), 0.7, 0.0, a);
  rolling.render((*s)->path(), 0.7, 0.0, b);
  auto row_diff = [&](int y) {
    double d = 0;
    for (int x = 0; x < a.width(); ++x) {
      d += std::abs(static_cast<double>(a.view()(x, y) - b.view()(x, y)));
    }
    return d / a.width();
  };
  EXPECT_EQ(row_diff(60), 0.0);
  EXPECT_GT(row_diff(0), 1e-3);
  EXPECT_GT(row_diff(120), 1e-3);
}

}  // namespace
}  // namespace lumaslam
