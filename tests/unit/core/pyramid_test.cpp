// ImagePyramid: level sizes, box-mean properties and allocation-free rebuilds.

#include "core/pyramid.h"

#include <cstdint>
#include <random>

#include <gtest/gtest.h>

namespace lumaslam {
namespace {

template <typename T>
double mean(ImageView<const T> im) {
  double s = 0;
  for (int y = 0; y < im.height(); ++y) {
    for (int x = 0; x < im.width(); ++x) {
      s += static_cast<double>(im(x, y));
    }
  }
  return s / static_cast<double>(im.pixelCount());
}

TEST(Pyramid, LevelSizesHalveAndDropOddRows) {
  PyramidF32 p;
  p.allocate(640, 480, 5);
  ASSERT_EQ(p.levels(), 5);
  for (int l = 0; l < 5; ++l) {
    EXPECT_EQ(p.level(l).width(), 640 >> l);
    EXPECT_EQ(p.level(l).height(), 480 >> l);
  }
  p.allocate(641, 481, 2);
  ASSERT_EQ(p.levels(), 2);
  EXPECT_EQ(p.level(1).width(), 320);
  EXPECT_EQ(p.level(1).height(), 240);
}

TEST(Pyramid, LevelCountIsClampedByCoarsestSize) {
  PyramidF32 p;
  p.allocate(100, 60, 8);  // 100x60, 50x30, 25x15; 12x7 would be below 8 rows
  EXPECT_EQ(p.levels(), 3);
  p.allocate(640, 480, 20);
  EXPECT_EQ(p.levels(), ImagePyramid<float>::kMaxLevels - 2);  // 10x7 is the first too small
  p.allocate(640, 480, 0);
  EXPECT_EQ(p.levels(), 1);
}

TEST(Pyramid, ConstantImageStaysConstant) {
  for (const float c : {0.0F, 17.25F, 255.0F}) {
    ImageF32 src(640, 480);
    src.fill(c);
    PyramidF32 p;
    p.allocate(640, 480, 6);
    p.build(src.view());
    for (int l = 0; l < p.levels(); ++l) {
      const auto im = p.level(l);
      for (int y = 0; y < im.height(); ++y) {
        for (int x = 0; x < im.width(); ++x) {
          ASSERT_EQ(im(x, y), c) << "level " << l;
        }
      }
    }
  }
  ImageU8 src8(64, 48);
  src8.fill(201);
  ImagePyramid<std::uint8_t> p8;
  p8.allocate(64, 48, 3);
  p8.build(src8.view());
  EXPECT_EQ(p8.level(2)(3, 3), 201);
}

TEST(Pyramid, MeanIsPreservedOnEvenSizes) {
  ImageF32 src(640, 480);
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(0.0F, 255.0F);
  for (int y = 0; y < 480; ++y) {
    for (int x = 0; x < 640; ++x) {
      src(x, y) = u(rng);
    }
  }
  PyramidF32 p;
  p.allocate(640, 480, 5);  // 640x480 .. 40x30: every parent level is even
  p.build(src.view());
  const double m0 = mean<float>(p.level(0));
  EXPECT_NEAR(m0, mean<float>(src.view()), 1e-9);
  for (int l = 1; l < p.levels(); ++l) {
    EXPECT_NEAR(mean<float>(p.level(l)), m0, 1e-4 * m0) << "level " << l;
  }
  // And each coarse pixel is the mean of its 2x2 block.
  const auto l0 = p.level(0);
  const auto l1 = p.level(1);
  EXPECT_FLOAT_EQ(l1(7, 9), 0.25F * (l0(14, 18) + l0(15, 18) + l0(14, 19) + l0(15, 19)));
}

TEST(Pyramid, Uint8MeanIsPreservedToRounding) {
  ImageU8 src(640, 480);
  std::mt19937 rng(9);
  for (int y = 0; y < 480; ++y) {
    for (int x = 0; x < 640; ++x) {
      src(x, y) = static_cast<std::uint8_t>(rng() & 0xFF);
    }
  }
  ImagePyramid<std::uint8_t> p;
  p.allocate(640, 480, 4);
  p.build(src.view());
  // Truncating the 2x2 mean would bias every level down by ~0.375 grey levels; rounding half up
  // leaves +0.125.
  for (int l = 1; l < p.levels(); ++l) {
    EXPECT_NEAR(mean<std::uint8_t>(p.level(l)), mean<std::uint8_t>(p.level(l - 1)), 0.2);
  }
}

TEST(Pyramid, BuildDoesNotReallocate) {
  PyramidF32 p;
  p.allocate(640, 480, 5);
  std::vector<const float*> before;
  before.reserve(static_cast<std::size_t>(p.levels()));
  for (int l = 0; l < p.levels(); ++l) {
    before.push_back(p.level(l).data());
  }
  ImageF32 src(640, 480);
  for (int i = 0; i < 3; ++i) {
    src.fill(static_cast<float>(i));
    p.build(src.view());
    for (int l = 0; l < p.levels(); ++l) {
      EXPECT_EQ(p.level(l).data(), before[static_cast<std::size_t>(l)]);
    }
  }
  // Re-allocating the same or a smaller size keeps the buffers too.
  p.allocate(320, 240, 3);
  EXPECT_EQ(p.level(0).data(), before[0]);
}

TEST(Pyramid, BuildCopiesAStridedSource) {
  std::vector<float> padded(static_cast<std::size_t>(40) * 16, -1.0F);
  for (int y = 0; y < 16; ++y) {
    for (int x = 0; x < 32; ++x) {
      padded[static_cast<std::size_t>(y) * 40 + x] = static_cast<float>(x + 100 * y);
    }
  }
  PyramidF32 p;
  p.allocate(32, 16, 2);
  p.build(ImageView<const float>(padded.data(), 32, 16, 40));
  EXPECT_EQ(p.level(0)(31, 15), 31.0F + 1500.0F);
  EXPECT_EQ(p.level(1)(15, 7), 0.25F * (30 + 31 + 30 + 31) + 100.0F * 14.5F);
}

}  // namespace
}  // namespace lumaslam
