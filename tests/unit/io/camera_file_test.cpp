#include "io/camera_file.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "test_util.h"

namespace lumaslam::io {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

constexpr double kTol = 1e-9;

CameraSpec parseOk(std::string_view text) {
  auto r = parseCameraFile(text, "camera.txt");
  EXPECT_TRUE(r) << (r ? "" : r.error().message);
  return r ? *r : CameraSpec{};
}

std::string parseErr(std::string_view text) {
  auto r = parseCameraFile(text, "camera.txt");
  EXPECT_FALSE(r) << "expected an error for:\n" << text;
  if (r) {
    return "";
  }
  EXPECT_EQ(r.error().kind, ErrorKind::Input);
  return r.error().message;
}

TEST(CameraFile, PinholeAbsolute) {
  const CameraSpec c = parseOk("Pinhole 458.6 457.3 367.2 248.4 0\n752 480\nnone\n752 480\n");
  EXPECT_EQ(c.model, CameraModelKind::Pinhole);
  EXPECT_THAT(c.params, ElementsAre(458.6, 457.3, 367.2, 248.4));
  EXPECT_EQ(c.width, 752);
  EXPECT_EQ(c.height, 480);
  EXPECT_EQ(c.rectify, RectifyMode::None);
  EXPECT_EQ(c.output_width, 752);
  EXPECT_EQ(c.output_height, 480);
}

TEST(CameraFile, PinholeWithoutTrailingZeroAndCrlf) {
  const CameraSpec c = parseOk("Pinhole 400 400 320 240\r\n640 480\r\ncrop\r\n640 480\r\n\r\n");
  EXPECT_EQ(c.model, CameraModelKind::Pinhole);
  EXPECT_EQ(c.params.size(), 4U);
  EXPECT_EQ(c.rectify, RectifyMode::Crop);
}

TEST(CameraFile, RelativeIntrinsicsUseDsoPixelCentreConvention) {
  // TUM monoVO's sequence_01 style: relative FOV intrinsics.
  const CameraSpec c = parseOk(
      "FOV 0.349153000000000 0.436593000000000 0.493140000000000 0.499021000000000 "
      "0.933271000000000\n1280 1024\ncrop\n640 480\n");
  EXPECT_EQ(c.model, CameraModelKind::Fov);
  ASSERT_EQ(c.params.size(), 5U);
  EXPECT_NEAR(c.params[0], 0.349153 * 1280, kTol);
  EXPECT_NEAR(c.params[1], 0.436593 * 1024, kTol);
  EXPECT_NEAR(c.params[2], 0.49314 * 1280 - 0.5, kTol);
  EXPECT_NEAR(c.params[3], 0.499021 * 1024 - 0.5, kTol);
  EXPECT_NEAR(c.params[4], 0.933271, kTol);
  EXPECT_EQ(c.output_width, 640);
  EXPECT_EQ(c.output_height, 480);
}

TEST(CameraFile, LegacyFiveNumbersIsFovOrPinhole) {
  const CameraSpec fov = parseOk("0.35 0.44 0.49 0.5 0.93\n1280 1024\ncrop\n640 480\n");
  EXPECT_EQ(fov.model, CameraModelKind::Fov);
  const CameraSpec pin = parseOk("0.35 0.44 0.49 0.5 0\n1280 1024\nnone\n1280 1024\n");
  EXPECT_EQ(pin.model, CameraModelKind::Pinhole);
  EXPECT_EQ(pin.params.size(), 4U);
  EXPECT_NEAR(pin.params[2], 0.49 * 1280 - 0.5, kTol);
}

TEST(CameraFile, LegacyEightNumbersIsRadTan) {
  const CameraSpec c =
      parseOk("458 457 367 248 -0.28 0.07 0.0002 0.00002\n752 480\ncrop\n752 480\n");
  EXPECT_EQ(c.model, CameraModelKind::RadTan);
  EXPECT_EQ(c.params.size(), 8U);
}

TEST(CameraFile, NamedFovWithZeroOmegaBecomesPinhole) {
  const CameraSpec c = parseOk("FOV 400 400 320 240 0\n640 480\nnone\n640 480\n");
  EXPECT_EQ(c.model, CameraModelKind::Pinhole);
  EXPECT_EQ(c.params.size(), 4U);
}

TEST(CameraFile, RadTanEightAndNine) {
  const CameraSpec c8 = parseOk(
      "RadTan 458.654 457.296 367.215 248.375 -0.28340811 0.07395907 0.00019359 1.76187114e-05\n"
      "752 480\ncrop\n752 480\n");
  EXPECT_EQ(c8.model, CameraModelKind::RadTan);
  EXPECT_THAT(c8.params, ElementsAre(458.654, 457.296, 367.215, 248.375, -0.28340811, 0.07395907,
                                     0.00019359, 1.76187114e-05));
  const CameraSpec c9 =
      parseOk("RadTan 400 400 320 240 -0.2 0.05 0.001 0.001 0.01\n640 480\nfull\n640 480\n");
  EXPECT_EQ(c9.params.size(), 9U);
  EXPECT_EQ(c9.rectify, RectifyMode::Full);
}

TEST(CameraFile, KannalaBrandtAndEquiDistant) {
  for (const char* name : {"KannalaBrandt", "EquiDistant"}) {
    const CameraSpec c = parseOk(std::string(name) +
                                 " 190.97 190.97 254.93 256.89 0.0034 0.0007 -0.0020 0.0002\n"
                                 "512 512\ncrop\n512 512\n");
    EXPECT_EQ(c.model, CameraModelKind::KannalaBrandt) << name;
    EXPECT_EQ(c.params.size(), 8U);
  }
}

TEST(CameraFile, ExplicitOutputRelativeAndAbsolute) {
  const CameraSpec rel =
      parseOk("Pinhole 400 400 320 240 0\n640 480\n0.5 0.6 0.5 0.5 0\n320 240\n");
  EXPECT_EQ(rel.rectify, RectifyMode::Explicit);
  ASSERT_EQ(rel.output_params.size(), 4U);
  EXPECT_NEAR(rel.output_params[0], 0.5 * 320, kTol);  // relative to the OUTPUT size
  EXPECT_NEAR(rel.output_params[1], 0.6 * 240, kTol);
  EXPECT_NEAR(rel.output_params[2], 0.5 * 320 - 0.5, kTol);
  EXPECT_NEAR(rel.output_params[3], 0.5 * 240 - 0.5, kTol);
  const CameraSpec abs =
      parseOk("Pinhole 400 400 320 240 0\n640 480\n200 200 159.5 119.5 0\n320 240\n");
  EXPECT_THAT(abs.output_params, ElementsAre(200, 200, 159.5, 119.5));
}

TEST(CameraFile, RejectsBadLine3) {
  const std::string msg = parseErr("Pinhole 400 400 320 240 0\n640 480\nfoo\n640 480\n");
  EXPECT_THAT(msg,
              HasSubstr("camera.txt:3: expected 'crop', 'full', 'none' or 5 numbers, got 'foo'"));
  EXPECT_THAT(parseErr("Pinhole 400 400 320 240 0\n640 480\n1 2 3\n640 480\n"),
              HasSubstr("camera.txt:3:"));
  EXPECT_THAT(parseErr("Pinhole 400 400 320 240 0\n640 480\n200 200 160 120 7\n640 480\n"),
              HasSubstr("camera.txt:3: the explicit output pinhole's 5th value must be 0"));
}

TEST(CameraFile, RejectsNoneWithDistortion) {
  EXPECT_THAT(parseErr("RadTan 400 400 320 240 -0.2 0.05 0 0\n640 480\nnone\n640 480\n"),
              HasSubstr("camera.txt:3: 'none'"));
}

TEST(CameraFile, RejectsUnknownModel) {
  EXPECT_THAT(parseErr("Fisheye 400 400 320 240 0\n640 480\ncrop\n640 480\n"),
              HasSubstr("camera.txt:1: unknown camera model 'Fisheye'"));
}

TEST(CameraFile, RejectsWrongParameterCount) {
  EXPECT_THAT(
      parseErr("RadTan 400 400 320 240 0.1\n640 480\ncrop\n640 480\n"),
      HasSubstr("camera.txt:1: RadTan expects 'fx fy cx cy k1 k2 p1 p2 [k3]', got 5 values"));
  EXPECT_THAT(parseErr("FOV 400 400 320 240\n640 480\ncrop\n640 480\n"),
              HasSubstr("camera.txt:1: FOV expects"));
  EXPECT_THAT(parseErr("400 400 320 240\n640 480\ncrop\n640 480\n"),
              HasSubstr("camera.txt:1: expected a model name"));
  EXPECT_THAT(parseErr("Pinhole 400 400 320 240 0.9\n640 480\ncrop\n640 480\n"),
              HasSubstr("camera.txt:1: Pinhole's 5th value must be 0"));
}

TEST(CameraFile, RejectsNonNumericParameter) {
  EXPECT_THAT(parseErr("Pinhole 400 abc 320 240 0\n640 480\ncrop\n640 480\n"),
              HasSubstr("camera.txt:1: value 2 'abc' is not a finite number"));
  EXPECT_THAT(parseErr("Pinhole 400 nan 320 240 0\n640 480\ncrop\n640 480\n"),
              HasSubstr("camera.txt:1: value 2 'nan'"));
}

TEST(CameraFile, RejectsBadSizes) {
  EXPECT_THAT(parseErr("Pinhole 400 400 320 240 0\n640\ncrop\n640 480\n"),
              HasSubstr("camera.txt:2: expected input size 'width height'"));
  EXPECT_THAT(parseErr("Pinhole 400 400 320 240 0\n640 -480\ncrop\n640 480\n"),
              HasSubstr("camera.txt:2: input size 640x-480 must be positive"));
  EXPECT_THAT(parseErr("Pinhole 400 400 320 240 0\n640 480\ncrop\n640 480.5\n"),
              HasSubstr("camera.txt:4: expected output size"));
}

TEST(CameraFile, RejectsMissingAndExtraLines) {
  EXPECT_THAT(parseErr("Pinhole 400 400 320 240 0\n640 480\ncrop\n"),
              HasSubstr("camera.txt:4: missing line 4"));
  EXPECT_THAT(parseErr(""), HasSubstr("camera.txt:1: missing line 1"));
  EXPECT_THAT(parseErr("Pinhole 400 400 320 240 0\n640 480\ncrop\n640 480\nextra\n"),
              HasSubstr("camera.txt:5: unexpected extra line"));
}

TEST(CameraFile, RejectsNonPositiveFocalLength) {
  EXPECT_THAT(parseErr("Pinhole -400 400 320 240 0\n640 480\ncrop\n640 480\n"),
              HasSubstr("camera.txt:1: focal lengths must be positive"));
}

TEST(CameraFile, WriteReadRoundTrip) {
  test::TempDir dir;
  CameraSpec spec;
  spec.model = CameraModelKind::RadTan;
  spec.params = {458.654,     457.296,    367.215,    248.375,
                 -0.28340811, 0.07395907, 0.00019359, 1.76187114e-05};
  spec.width = 752;
  spec.height = 480;
  spec.rectify = RectifyMode::Explicit;
  spec.output_params = {300.1, 300.2, 319.5, 239.5};
  spec.output_width = 640;
  spec.output_height = 480;
  const std::string path = dir.file("camera.txt");
  ASSERT_TRUE(writeCameraFile(path, spec));
  auto back = readCameraFile(path);
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_EQ(back->model, spec.model);
  EXPECT_EQ(back->params, spec.params);  // shortest round-trip decimals: exact
  EXPECT_EQ(back->width, spec.width);
  EXPECT_EQ(back->height, spec.height);
  EXPECT_EQ(back->rectify, spec.rectify);
  EXPECT_EQ(back->output_params, spec.output_params);
  EXPECT_EQ(back->output_width, 640);

  for (const auto model :
       {CameraModelKind::Pinhole, CameraModelKind::Fov, CameraModelKind::KannalaBrandt}) {
    CameraSpec s;
    s.model = model;
    s.params.assign(static_cast<std::size_t>(cameraParamCount(model)), 0.01);
    s.params[0] = 400;
    s.params[1] = 401;
    s.params[2] = 320;
    s.params[3] = 240;
    s.width = 640;
    s.height = 480;
    s.rectify = model == CameraModelKind::Pinhole ? RectifyMode::None : RectifyMode::Crop;
    ASSERT_TRUE(writeCameraFile(path, s));
    auto r = readCameraFile(path);
    ASSERT_TRUE(r) << r.error().message;
    EXPECT_EQ(r->model, model);
    EXPECT_EQ(r->params, s.params);
    EXPECT_EQ(r->rectify, s.rectify);
    EXPECT_EQ(r->output_width, 640);
  }
}

TEST(CameraFile, WriterRejectsSpecsTheReaderWouldMisread) {
  CameraSpec s;
  s.model = CameraModelKind::RadTan;
  s.params = {400, 400, 320, 240};
  s.width = 640;
  s.height = 480;
  EXPECT_FALSE(formatCameraFile(s));
  s.model = CameraModelKind::Pinhole;
  s.params = {400, 400, 0.5, 0.5};
  EXPECT_FALSE(formatCameraFile(s));
}

TEST(CameraFile, MissingFileNamesPath) {
  auto r = readCameraFile("/nonexistent/camera.txt");
  ASSERT_FALSE(r);
  EXPECT_THAT(r.error().message, HasSubstr("/nonexistent/camera.txt: cannot open"));
}

}  // namespace
}  // namespace lumaslam::io
