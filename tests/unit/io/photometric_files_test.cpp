#include "io/photometric_files.h"

#include <cmath>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "test_util.h"

namespace lumaslam::io {
namespace {

using ::testing::HasSubstr;

std::string linearCurve(int count, char sep = ' ') {
  std::string s;
  for (int i = 0; i < count; ++i) {
    s += std::to_string(i);
    s += sep;
  }
  return s;
}

TEST(Pcalib, ParsesOneLineAndMultiLine) {
  auto one = parsePcalib(linearCurve(256) + "\n", "pcalib.txt");
  ASSERT_TRUE(one) << one.error().message;
  EXPECT_FLOAT_EQ((*one)[0], 0.0F);
  EXPECT_FLOAT_EQ((*one)[255], 255.0F);
  auto multi = parsePcalib(linearCurve(256, '\n'), "pcalib.txt");
  ASSERT_TRUE(multi);
  EXPECT_EQ(*one, *multi);
}

TEST(Pcalib, RejectsWrongCount) {
  auto few = parsePcalib(linearCurve(255), "pcalib.txt");
  ASSERT_FALSE(few);
  EXPECT_THAT(few.error().message, HasSubstr("pcalib.txt:1: expected 256 values, got 255"));
  auto many = parsePcalib(linearCurve(257, '\n'), "pcalib.txt");
  ASSERT_FALSE(many);
  EXPECT_THAT(many.error().message, HasSubstr("pcalib.txt:257: more than 256 values"));
  auto none = parsePcalib("", "pcalib.txt");
  ASSERT_FALSE(none);
  EXPECT_THAT(none.error().message, HasSubstr("pcalib.txt:1: expected 256 values, got 0"));
}

TEST(Pcalib, RejectsNonNumeric) {
  std::string text = linearCurve(10) + "\n12 x3 " + linearCurve(244);
  auto r = parsePcalib(text, "pcalib.txt");
  ASSERT_FALSE(r);
  EXPECT_THAT(r.error().message, HasSubstr("pcalib.txt:2: value 11 'x3' is not a finite number"));
}

TEST(Pcalib, RejectsNonIncreasing) {
  std::string text;
  for (int i = 0; i < 256; ++i) {
    text += std::to_string(i == 100 ? 98 : i) + " ";
  }
  auto r = parsePcalib(text, "pcalib.txt");
  ASSERT_FALSE(r);
  EXPECT_THAT(r.error().message,
              HasSubstr("pcalib.txt:1: value 100 (98) is not greater than value 99 (99)"));
  EXPECT_THAT(r.error().message, HasSubstr("strictly increasing"));
}

TEST(Pcalib, RealShutTumCurve) {
  const std::string path = test::sharedData("shuttum/params/cam1/gamma.txt");
  LUMASLAM_REQUIRE_SHARED_FILE(path);
  for (int cam = 1; cam <= 4; ++cam) {
    auto g =
        readPcalib(test::sharedData("shuttum/params/cam" + std::to_string(cam) + "/gamma.txt"));
    ASSERT_TRUE(g) << g.error().message;
    for (std::size_t i = 1; i < 256; ++i) {
      EXPECT_GT((*g)[i], (*g)[i - 1]);
    }
    // ShutTUM's curve is not normalised to start at 0: it starts at ~0.38 and ends at 255.
    EXPECT_GT((*g)[0], 0.0F);
    EXPECT_FLOAT_EQ((*g)[255], 255.0F);
  }
  auto g = readPcalib(path);
  ASSERT_TRUE(g);
  EXPECT_NEAR((*g)[0], 0.382901635154887, 1e-6);
}

TEST(Pcalib, WriteReadRoundTrip) {
  test::TempDir dir;
  InverseResponse g{};
  for (std::size_t i = 0; i < 256; ++i) {
    g[i] = 255.0F * std::pow(static_cast<float>(i) / 255.0F, 2.2F) + 0.001F * static_cast<float>(i);
  }
  const std::string path = dir.file("pcalib.txt");
  ASSERT_TRUE(writePcalib(path, g));
  auto back = readPcalib(path);
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_EQ(*back, g);
  g[7] = g[6];
  EXPECT_FALSE(writePcalib(path, g));
}

TEST(Vignette, Reads16BitAndScalesToOne) {
  test::TempDir dir;
  cv::Mat m(4, 6, CV_16U, cv::Scalar(20000));
  m.at<std::uint16_t>(1, 2) = 40000;
  const std::string path = dir.file("vignette.png");
  ASSERT_TRUE(cv::imwrite(path, m));
  auto v = readVignette(path, 6, 4);
  ASSERT_TRUE(v) << v.error().message;
  EXPECT_EQ(v->width(), 6);
  EXPECT_EQ(v->height(), 4);
  EXPECT_FLOAT_EQ((*v)(2, 1), 1.0F);
  EXPECT_FLOAT_EQ((*v)(0, 0), 0.5F);
}

TEST(Vignette, Reads8Bit) {
  test::TempDir dir;
  cv::Mat m(3, 3, CV_8U, cv::Scalar(100));
  m.at<std::uint8_t>(1, 1) = 200;
  const std::string path = dir.file("vignette.png");
  ASSERT_TRUE(cv::imwrite(path, m));
  auto v = readVignette(path);
  ASSERT_TRUE(v);
  EXPECT_FLOAT_EQ((*v)(1, 1), 1.0F);
  EXPECT_FLOAT_EQ((*v)(0, 2), 0.5F);
}

TEST(Vignette, RejectsSizeMismatchNamingBothSizes) {
  test::TempDir dir;
  const std::string path = dir.file("vignette.png");
  ASSERT_TRUE(cv::imwrite(path, cv::Mat(480, 640, CV_16U, cv::Scalar(1000))));
  auto v = readVignette(path, 752, 480);
  ASSERT_FALSE(v);
  EXPECT_EQ(v.error().kind, ErrorKind::Input);
  EXPECT_THAT(v.error().message,
              HasSubstr("vignette.png: size 640x480 does not match the camera's 752x480"));
}

TEST(Vignette, RejectsColour) {
  test::TempDir dir;
  const std::string path = dir.file("vignette.png");
  ASSERT_TRUE(cv::imwrite(path, cv::Mat(4, 4, CV_8UC3, cv::Scalar(10, 20, 30))));
  auto v = readVignette(path);
  ASSERT_FALSE(v);
  EXPECT_THAT(v.error().message, HasSubstr("vignette.png: expected a grey image, got 3 channels"));
}

TEST(Vignette, RejectsAllZeroCorruptAndMissing) {
  test::TempDir dir;
  const std::string path = dir.file("vignette.png");
  ASSERT_TRUE(cv::imwrite(path, cv::Mat(4, 4, CV_8U, cv::Scalar(0))));
  auto zero = readVignette(path);
  ASSERT_FALSE(zero);
  EXPECT_THAT(zero.error().message, HasSubstr("vignette.png: all pixels are 0"));
  test::writeText(path, "not a png");
  auto corrupt = readVignette(path);
  ASSERT_FALSE(corrupt);
  EXPECT_THAT(corrupt.error().message, HasSubstr("vignette.png: cannot decode"));
  auto missing = readVignette(dir.file("nope.png"));
  ASSERT_FALSE(missing);
  EXPECT_THAT(missing.error().message, HasSubstr("nope.png: no such file"));
}

TEST(Vignette, RealShutTumVignette) {
  const std::string path = test::sharedData("shuttum/params/cam1/vignette.png");
  LUMASLAM_REQUIRE_SHARED_FILE(path);
  auto v = readVignette(path, 1280, 1024);
  ASSERT_TRUE(v) << v.error().message;
  float max_v = 0.0F;
  float min_v = 2.0F;
  for (int y = 0; y < v->height(); ++y) {
    for (int x = 0; x < v->width(); ++x) {
      max_v = std::max(max_v, (*v)(x, y));
      min_v = std::min(min_v, (*v)(x, y));
    }
  }
  EXPECT_FLOAT_EQ(max_v, 1.0F);
  EXPECT_GE(min_v, 0.0F);
  // A real lens darkens the corners relative to the centre.
  EXPECT_LT((*v)(0, 0), (*v)(640, 512));
  auto wrong = readVignette(path, 752, 480);
  ASSERT_FALSE(wrong);
  EXPECT_THAT(wrong.error().message,
              HasSubstr("size 1280x1024 does not match the camera's 752x480"));
}

TEST(Vignette, WriteReadRoundTrip16Bit) {
  test::TempDir dir;
  ImageF32 v(32, 16);
  for (int y = 0; y < 16; ++y) {
    for (int x = 0; x < 32; ++x) {
      const float r2 = static_cast<float>((x - 16) * (x - 16) + (y - 8) * (y - 8)) / 320.0F;
      v(x, y) = 0.8F * (1.0F - 0.4F * r2);
    }
  }
  const std::string path = dir.file("vignette.png");
  ASSERT_TRUE(writeVignette(path, v.view()));
  const cv::Mat raw = cv::imread(path, cv::IMREAD_UNCHANGED);
  EXPECT_EQ(raw.depth(), CV_16U);
  auto back = readVignette(path, 32, 16);
  ASSERT_TRUE(back);
  for (int y = 0; y < 16; ++y) {
    for (int x = 0; x < 32; ++x) {
      EXPECT_NEAR((*back)(x, y), v(x, y) / 0.8F, 1.5 / 65535.0);
    }
  }
  v(3, 3) = -1.0F;
  EXPECT_FALSE(writeVignette(path, v.view()));
}

}  // namespace
}  // namespace lumaslam::io
