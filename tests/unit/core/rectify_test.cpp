// Rectification: output pinhole per mode, the identity case, sub-pixel geometry of a rectified
// synthetic image, and invalid-pixel handling.

#include "core/rectify.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "camera_test_util.h"

namespace lumaslam {
namespace {

using test::makeSpec;
using test::realisticSpecs;

Camera cameraNamed(const std::string& name) {
  for (const auto& s : realisticSpecs()) {
    if (s.name == name) {
      return *makeCamera(s.spec);
    }
  }
  ADD_FAILURE() << "no spec " << name;
  return {};
}

TEST(Rectify, PinholeNoneIsIdentity) {
  CameraSpec spec = makeSpec(CameraModelKind::Pinhole, {500, 505, 319.5, 239.5}, 640, 480);
  spec.rectify = RectifyMode::None;
  auto rect = Rectifier::create(spec);
  ASSERT_TRUE(rect.has_value()) << rect.error().message;
  EXPECT_EQ(rect->output().params(), Eigen::Vector4d(500, 505, 319.5, 239.5));
  EXPECT_EQ(rect->validCount(), 640U * 480U);

  ImageU8 in(640, 480);
  std::mt19937 rng(1);
  for (int y = 0; y < 480; ++y) {
    for (int x = 0; x < 640; ++x) {
      in(x, y) = static_cast<std::uint8_t>(rng() & 0xFF);
    }
  }
  ImageU8 out(640, 480);
  rect->remap(in.view(), out.view());
  EXPECT_EQ(std::memcmp(in.data(), out.data(), in.pixelCount()), 0);

  ImageF32 outf(640, 480);
  rect->remap(in.view(), outf.view());
  double worst = 0;
  for (int y = 0; y < 480; ++y) {
    for (int x = 0; x < 640; ++x) {
      worst = std::max(worst, std::abs(static_cast<double>(outf(x, y)) - in(x, y)));
    }
  }
  EXPECT_LT(worst, 1e-3);
}

// Renders a distorted image of Gaussian blobs whose centres are the ideal pinhole projections of
// known 3D points, rectifies it, and finds the blobs again by their intensity centroids.
void checkBlobGeometry(const std::string& name, RectifyMode mode) {
  SCOPED_TRACE(name);
  const Camera cam = cameraNamed(name);
  auto rect = Rectifier::create(cam, mode);
  ASSERT_TRUE(rect.has_value()) << rect.error().message;
  const PinholeModel<double>& K = rect->output();

  constexpr double kSigma = 3.0;  // output pixels
  constexpr int kRadius = 12;
  // Blob centres on a grid, kept where the whole blob window is valid and where the output does
  // not oversample the input (a fisheye crop's edges spread one input pixel
  // over several output pixels, and no interpolation can restore detail finer than the input).
  const auto map_x = rect->mapX();
  const auto map_y = rect->mapY();
  const auto valid = rect->validMask();
  const auto usable = [&](int cx, int cy) {
    for (int y = cy - kRadius - 1; y <= cy + kRadius + 1; ++y) {
      for (int x = cx - kRadius - 1; x <= cx + kRadius + 1; ++x) {
        if (valid(x, y) == 0) {
          return false;
        }
      }
    }
    const float sx =
        std::hypot(map_x(cx + 1, cy) - map_x(cx, cy), map_y(cx + 1, cy) - map_y(cx, cy));
    const float sy =
        std::hypot(map_x(cx, cy + 1) - map_x(cx, cy), map_y(cx, cy + 1) - map_y(cx, cy));
    return std::min(sx, sy) > 0.9F;
  };
  std::vector<Eigen::Vector2d> ideal;
  const int margin = kRadius + 2;
  for (int gy = 0; gy < 7; ++gy) {
    for (int gx = 0; gx < 9; ++gx) {
      // Sub-pixel centres, so that the test does not only probe integer positions.
      const Eigen::Vector2d c(margin + 0.37 + gx * (K.width() - 2.0 * margin - 1) / 8.0,
                              margin + 0.61 + gy * (K.height() - 2.0 * margin - 1) / 6.0);
      if (!usable(static_cast<int>(std::lround(c.x())), static_cast<int>(std::lround(c.y())))) {
        continue;
      }
      // A 3D point at depth 4 on that ray: its ideal projection must be c.
      const Eigen::Vector3d p(4.0 * (c.x() - K.cx()) / K.fx(), 4.0 * (c.y() - K.cy()) / K.fy(),
                              4.0);
      ideal.push_back(*K.project(p));
      ASSERT_LT((ideal.back() - c).norm(), 1e-9);
    }
  }
  ASSERT_GE(ideal.size(), 12U);
  // Distorted input: each input pixel's ray, expressed in output pixels, evaluated on the blobs.
  ImageF32 in(cam.width(), cam.height());
  for (int v = 0; v < cam.height(); ++v) {
    for (int u = 0; u < cam.width(); ++u) {
      Eigen::Vector3d b;
      double value = 0.0;
      if (cam.unproject(Eigen::Vector2d(u, v), &b) && b.z() > 1e-3) {
        const Eigen::Vector2d q(K.fx() * b.x() / b.z() + K.cx(), K.fy() * b.y() / b.z() + K.cy());
        for (const auto& c : ideal) {
          const double d2 = (q - c).squaredNorm();
          if (d2 < 100 * kSigma * kSigma) {
            value += std::exp(-d2 / (2 * kSigma * kSigma));
          }
        }
      }
      in(u, v) = static_cast<float>(value);
    }
  }
  ImageF32 out(K.width(), K.height());
  rect->remap(in.view(), out.view());
  double worst = 0.0;
  for (const auto& c : ideal) {
    const int cx = static_cast<int>(std::lround(c.x()));
    const int cy = static_cast<int>(std::lround(c.y()));
    double sw = 0;
    double sx = 0;
    double sy = 0;
    for (int y = cy - kRadius; y <= cy + kRadius; ++y) {
      for (int x = cx - kRadius; x <= cx + kRadius; ++x) {
        const double w = static_cast<double>(out(x, y));
        ASSERT_FALSE(std::isnan(w)) << "blob reaches an invalid pixel";
        sw += w;
        sx += w * x;
        sy += w * y;
      }
    }
    const Eigen::Vector2d found(sx / sw, sy / sw);
    worst = std::max(worst, (found - c).norm());
  }
  EXPECT_LT(worst, 0.05);
}

TEST(Rectify, RadTanBlobsLandOnIdealProjections) {
  checkBlobGeometry("EurocRadTan", RectifyMode::Crop);
}
TEST(Rectify, RadTanK3BlobsLandOnIdealProjectionsFull) {
  checkBlobGeometry("RadTanK3", RectifyMode::Full);
}
TEST(Rectify, FovBlobsLandOnIdealProjections) {
  checkBlobGeometry("MonoVoFov", RectifyMode::Crop);
}
TEST(Rectify, KannalaBrandtBlobsLandOnIdealProjections) {
  checkBlobGeometry("TumViKannalaBrandt", RectifyMode::Crop);
}

TEST(Rectify, CropHasNoInvalidPixels) {
  for (const auto& s : realisticSpecs()) {
    SCOPED_TRACE(s.name);
    const Camera cam = *makeCamera(s.spec);
    auto rect = Rectifier::create(cam, RectifyMode::Crop);
    ASSERT_TRUE(rect.has_value()) << rect.error().message;
    EXPECT_EQ(rect->validCount(), static_cast<std::size_t>(cam.width()) * cam.height());
    // Crop must not be needlessly small: the output still covers most of the input's focal
    // length range (a too-eager shrink would show as a much larger output focal length).
    EXPECT_LT(rect->output().fx(), 2.0 * cam.fx());
  }
}

TEST(Rectify, CropIsTightForBarrelDistortion) {
  // One more pixel column on either side would leave the valid area: shrinking the crop's
  // field of view by 1 % is fully valid, growing it by 1 % is not.
  const Camera cam = cameraNamed("EurocRadTan");
  const auto K = *computeRectifiedPinhole(cam, RectifyMode::Crop, 0, 0);
  const auto scaled = [&](double f) {
    Eigen::Vector4d k = K.params();
    k[0] *= f;
    k[1] *= f;
    k[2] = (K.cx() - (K.width() - 1) / 2.0) * f + (K.width() - 1) / 2.0;
    k[3] = (K.cy() - (K.height() - 1) / 2.0) * f + (K.height() - 1) / 2.0;
    return *Rectifier::create(cam, PinholeModel<double>(K.width(), K.height(), k));
  };
  const std::size_t all = static_cast<std::size_t>(K.width()) * K.height();
  EXPECT_EQ(scaled(1.01).validCount(), all);
  EXPECT_LT(scaled(0.99).validCount(), all);
}

TEST(Rectify, FullContainsEveryInputCorner) {
  for (const auto& s : realisticSpecs()) {
    SCOPED_TRACE(s.name);
    const Camera cam = *makeCamera(s.spec);
    const double w = cam.width() - 1;
    const double h = cam.height() - 1;
    const std::vector<Eigen::Vector2d> corners = {Eigen::Vector2d(0, 0), Eigen::Vector2d(w, 0),
                                                  Eigen::Vector2d(0, h), Eigen::Vector2d(w, h)};
    bool beyond_90 = false;
    for (const auto& c : corners) {
      const auto b = cam.unproject(c);
      beyond_90 = beyond_90 || !b || b->z() <= 0.0;
    }
    auto rect = Rectifier::create(cam, RectifyMode::Full);
    if (beyond_90) {
      // ShutTUM's FOV lens and TUM VI's fisheye see beyond 90 degrees at the corners.
      ASSERT_FALSE(rect.has_value());
      EXPECT_EQ(rect.error().kind, ErrorKind::Input);
      EXPECT_NE(rect.error().message.find("Full"), std::string::npos);
      continue;
    }
    ASSERT_TRUE(rect.has_value()) << rect.error().message;
    for (const auto& corner : corners) {
      const auto q = rect->output().project(*cam.unproject(corner));
      ASSERT_TRUE(q.has_value());
      EXPECT_TRUE(rect->output().isInImage(*q, -1e-6)) << q->transpose();
      // ... and the output pixel there samples that very corner.
      const int u = static_cast<int>(std::lround(q->x()));
      const int v = static_cast<int>(std::lround(q->y()));
      if (rect->validMask()(u, v) != 0) {
        EXPECT_LT(std::hypot(static_cast<double>(rect->mapX()(u, v)) - corner.x(),
                             static_cast<double>(rect->mapY()(u, v)) - corner.y()),
                  3.0);
      }
    }
    // Distorted cameras leave invalid borders in Full mode.
    if (cam.kind() != CameraModelKind::Pinhole) {
      EXPECT_LT(rect->validCount(), static_cast<std::size_t>(cam.width()) * cam.height());
    }
  }
}

TEST(Rectify, FullIsImpossibleBeyondNinetyDegrees) {
  auto rect = Rectifier::create(cameraNamed("ShutTumFov"), RectifyMode::Full);
  ASSERT_FALSE(rect.has_value());
  EXPECT_EQ(rect.error().kind, ErrorKind::Input);
  EXPECT_NE(rect.error().message.find("Full"), std::string::npos);
}

TEST(Rectify, ExplicitOutputFromSpec) {
  CameraSpec spec = realisticSpecs()[1].spec;
  spec.rectify = RectifyMode::Explicit;
  spec.output_params = {300, 300, 319.5, 239.5};
  spec.output_width = 640;
  spec.output_height = 480;
  auto rect = Rectifier::create(spec);
  ASSERT_TRUE(rect.has_value()) << rect.error().message;
  EXPECT_EQ(rect->width(), 640);
  EXPECT_EQ(rect->output().params(), Eigen::Vector4d(300, 300, 319.5, 239.5));

  spec.output_params = {300, 300};
  auto bad = Rectifier::create(spec);
  ASSERT_FALSE(bad.has_value());
  EXPECT_EQ(bad.error().kind, ErrorKind::Input);
}

TEST(Rectify, InvalidPixelsAreMarked) {
  const Camera cam = cameraNamed("EurocRadTan");
  // A wide explicit output that certainly sees beyond the input.
  auto rect = Rectifier::create(cam, RectifyMode::Explicit, 640, 480,
                                std::array<double, 4>{150, 150, 319.5, 239.5});
  ASSERT_TRUE(rect.has_value());
  ImageU8 in(cam.width(), cam.height());
  in.fill(200);
  ImageU8 out(640, 480);
  ImageF32 outf(640, 480);
  rect->remap(in.view(), out.view());
  rect->remap(in.view(), outf.view());
  const auto mask = rect->validMask();
  std::size_t valid = 0;
  for (int y = 0; y < 480; ++y) {
    for (int x = 0; x < 640; ++x) {
      if (mask(x, y) != 0) {
        ++valid;
        EXPECT_EQ(out(x, y), 200);
        EXPECT_FLOAT_EQ(outf(x, y), 200.0F);
        EXPECT_FALSE(std::isnan(rect->mapX()(x, y)));
      } else {
        EXPECT_EQ(out(x, y), 0);
        EXPECT_TRUE(std::isnan(outf(x, y)));
        EXPECT_TRUE(std::isnan(rect->mapX()(x, y)));
      }
    }
  }
  EXPECT_EQ(valid, rect->validCount());
  EXPECT_GT(valid, 0U);
  EXPECT_LT(valid, 640U * 480U);
}

TEST(Rectify, RemapHonoursInputStride) {
  const Camera cam = cameraNamed("EurocRadTan");
  auto rect = Rectifier::create(cam, RectifyMode::Crop);
  ASSERT_TRUE(rect.has_value());
  const int w = cam.width();
  const int h = cam.height();
  std::vector<float> padded(static_cast<std::size_t>(w + 16) * h);
  ImageF32 dense(w, h);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const float v = static_cast<float>(x * 3 + y);
      padded[static_cast<std::size_t>(y) * (w + 16) + x] = v;
      dense(x, y) = v;
    }
  }
  ImageF32 a(rect->width(), rect->height());
  ImageF32 b(rect->width(), rect->height());
  rect->remap(ImageView<const float>(padded.data(), w, h, w + 16), a.view());
  rect->remap(dense.view(), b.view());
  EXPECT_EQ(std::memcmp(a.data(), b.data(), a.pixelCount() * sizeof(float)), 0);
}

}  // namespace
}  // namespace lumaslam
