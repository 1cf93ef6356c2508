#include "io/euroc.h"

#include <filesystem>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "io/dataset.h"
#include "test_util.h"

namespace lumaslam::io {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

constexpr const char* kSensorYaml = R"(%YAML:1.0
# General sensor definitions.
sensor_type: camera
rate_hz: 20
resolution: [16, 8]
camera_model: pinhole
intrinsics: [458.654, 457.296, 367.215, 248.375] #fu, fv, cu, cv
distortion_model: radial-tangential
distortion_coefficients: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]
)";

// A small EuRoC cam0 folder with n 16x8 frames; returns the cam0 path.
std::string makeCam(const test::TempDir& dir, int n, const std::string& yaml = kSensorYaml) {
  std::string cam = dir.file("mav0/cam0");
  std::filesystem::create_directories(cam + "/data");
  std::string csv = "#timestamp [ns],filename\n";
  for (int i = 0; i < n; ++i) {
    const std::string ts = std::to_string(1403715273262142976LL + 50'000'000LL * i);
    csv += ts;
    csv += ",";
    csv += ts;
    csv += ".png\n";
    const std::string png =
        cam + "/data/" + ts;  // NOLINT(performance-inefficient-string-concatenation)
    EXPECT_TRUE(cv::imwrite(png + ".png", cv::Mat(8, 16, CV_8U, cv::Scalar(i))));
  }
  test::writeText(cam + "/data.csv", csv);
  test::writeText(cam + "/sensor.yaml", yaml);
  return cam;
}

Error openErr(const std::string& path) {
  auto ds = openDataset(path);
  EXPECT_FALSE(ds) << "expected an error opening " << path;
  return ds ? Error{} : ds.error();
}

TEST(EurocSensorYaml, ParsesRadTan) {
  auto c = parseEurocSensorYaml(kSensorYaml, "sensor.yaml");
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_EQ(c->model, CameraModelKind::RadTan);
  EXPECT_THAT(c->params, ElementsAre(458.654, 457.296, 367.215, 248.375, -0.28340811, 0.07395907,
                                     0.00019359, 1.76187114e-05));
  EXPECT_EQ(c->width, 16);
  EXPECT_EQ(c->height, 8);
  EXPECT_EQ(c->rectify, RectifyMode::Crop);
}

TEST(EurocSensorYaml, EquidistantAndNone) {
  std::string yaml = kSensorYaml;
  yaml.replace(yaml.find("radial-tangential"), 17, "equidistant");
  auto kb = parseEurocSensorYaml(yaml, "sensor.yaml");
  ASSERT_TRUE(kb) << kb.error().message;
  EXPECT_EQ(kb->model, CameraModelKind::KannalaBrandt);
  auto pin = parseEurocSensorYaml("resolution: [4, 4]\nintrinsics: [1, 1, 2, 2]\n", "sensor.yaml");
  ASSERT_TRUE(pin) << pin.error().message;
  EXPECT_EQ(pin->model, CameraModelKind::Pinhole);
  EXPECT_EQ(pin->rectify, RectifyMode::None);
}

TEST(EurocSensorYaml, ErrorsNameFileAndLine) {
  std::string yaml = kSensorYaml;
  yaml.replace(yaml.find("[458.654, 457.296, 367.215, 248.375]"), 36, "[458.654, 457.296]");
  auto few = parseEurocSensorYaml(yaml, "sensor.yaml");
  ASSERT_FALSE(few);
  EXPECT_THAT(few.error().message,
              HasSubstr("sensor.yaml:7: 'intrinsics' must be a list of 4 numbers"));

  auto missing = parseEurocSensorYaml("intrinsics: [1, 1, 2, 2]\n", "sensor.yaml");
  ASSERT_FALSE(missing);
  EXPECT_THAT(missing.error().message, HasSubstr("sensor.yaml: missing 'resolution'"));

  auto bad_yaml = parseEurocSensorYaml("%YAML:1.0\nresolution: [1, 2\nfoo: bar\n", "sensor.yaml");
  ASSERT_FALSE(bad_yaml);
  EXPECT_THAT(bad_yaml.error().message, HasSubstr("sensor.yaml:"));
  EXPECT_THAT(bad_yaml.error().message, HasSubstr("invalid YAML"));

  std::string dist = kSensorYaml;
  dist.replace(dist.find("radial-tangential"), 17, "fisheye-magic");
  auto unk = parseEurocSensorYaml(dist, "sensor.yaml");
  ASSERT_FALSE(unk);
  EXPECT_THAT(unk.error().message,
              HasSubstr("sensor.yaml:8: distortion_model 'fisheye-magic' is not supported"));

  auto nonnum =
      parseEurocSensorYaml("resolution: [a, 4]\nintrinsics: [1, 1, 2, 2]\n", "sensor.yaml");
  ASSERT_FALSE(nonnum);
  EXPECT_THAT(nonnum.error().message,
              HasSubstr("sensor.yaml:1: 'resolution' holds a value that is not a number"));
}

TEST(Euroc, OpensEveryLayout) {
  test::TempDir dir;
  const std::string cam = makeCam(dir, 3);
  for (const std::string& p : {dir.path(), dir.file("mav0"), cam, cam + "/"}) {
    auto ds = openDataset(p);
    ASSERT_TRUE(ds) << p << ": " << ds.error().message;
    EXPECT_EQ((*ds)->format(), DatasetFormat::EurocAsl);
    ASSERT_EQ((*ds)->frames().size(), 3U);
    EXPECT_FALSE((*ds)->frames()[0].exposure_known);
    EXPECT_EQ((*ds)->frames()[1].t_ns, 1403715273312142976);
    ImageU8 img(16, 8);
    ASSERT_TRUE((*ds)->loadImage(2, img.view()));
    EXPECT_EQ(img(3, 3), 2);
  }
}

TEST(Euroc, RejectsMissingImages) {
  test::TempDir dir;
  const std::string cam = makeCam(dir, 5);
  std::filesystem::remove(cam + "/data/1403715273362142976.png");
  std::filesystem::remove(cam + "/data/1403715273462142976.png");
  const Error e = openErr(dir.path());
  EXPECT_EQ(e.kind, ErrorKind::Input);
  EXPECT_THAT(e.message, HasSubstr("2 of 5 images listed in data.csv are missing"));
  EXPECT_THAT(e.message, HasSubstr("first: 1403715273362142976.png"));
  EXPECT_THAT(e.message, HasSubstr("data.csv:4"));
}

TEST(Euroc, RejectsBadCsv) {
  test::TempDir dir;
  const std::string cam = makeCam(dir, 2);
  test::writeText(cam + "/data.csv", "#timestamp [ns],filename\n1,a.png\n2,b.png,extra\n");
  EXPECT_THAT(openErr(dir.path()).message,
              HasSubstr("data.csv:3: expected 2 columns 'timestamp [ns],filename', got 3"));
  test::writeText(cam + "/data.csv", "#timestamp [ns],filename\n5,a.png\n5,b.png\n");
  EXPECT_THAT(openErr(dir.path()).message,
              HasSubstr("data.csv:3: timestamp 5 ns is not after the previous one"));
  test::writeText(cam + "/data.csv", "#timestamp [ns],filename\n1.5,a.png\n");
  EXPECT_THAT(openErr(dir.path()).message,
              HasSubstr("data.csv:2: timestamp '1.5' is not a non-negative integer"));
}

TEST(Euroc, RejectsImageSizeOtherThanSensorYaml) {
  test::TempDir dir;
  std::string yaml = kSensorYaml;
  yaml.replace(yaml.find("[16, 8]"), 7, "[752, 480]");
  makeCam(dir, 2, yaml);
  const Error e = openErr(dir.path());
  EXPECT_THAT(e.message, HasSubstr(".png: image is 16x8, expected 752x480"));
  EXPECT_THAT(e.message, HasSubstr("sensor.yaml"));
}

TEST(Euroc, RealV101Static) {
  const std::string root = test::sharedData("euroc_v101_static");
  LUMASLAM_REQUIRE_SHARED_FILE(root + "/mav0/cam0/data.csv");
  auto ds = openDataset(root);
  ASSERT_TRUE(ds) << ds.error().message;
  Dataset& d = **ds;
  EXPECT_EQ(d.format(), DatasetFormat::EurocAsl);
  EXPECT_EQ(d.width(), 752);
  EXPECT_EQ(d.height(), 480);
  ASSERT_EQ(d.frames().size(), 95U);
  EXPECT_EQ(d.frames()[0].t_ns, 1403715273262142976);
  EXPECT_EQ(d.frames()[0].name, "1403715273262142976.png");
  EXPECT_EQ(d.camera().model, CameraModelKind::RadTan);
  EXPECT_THAT(d.camera().params, ElementsAre(458.654, 457.296, 367.215, 248.375, -0.28340811,
                                             0.07395907, 0.00019359, 1.76187114e-05));
  EXPECT_EQ(d.camera().rectify, RectifyMode::Crop);
  EXPECT_FALSE(d.photometric().inverse_response);
  ImageU8 img(752, 480);
  for (std::size_t i : {std::size_t{0}, std::size_t{47}, std::size_t{94}}) {
    auto r = d.loadImage(i, img.view());
    ASSERT_TRUE(r) << r.error().message;
  }
  // The frame is a real image, not a constant.
  int lo = 255;
  int hi = 0;
  for (int y = 0; y < 480; y += 7) {
    for (int x = 0; x < 752; x += 7) {
      lo = std::min<int>(lo, img(x, y));
      hi = std::max<int>(hi, img(x, y));
    }
  }
  EXPECT_GT(hi - lo, 50);
  // The same folder through the mav0 and cam0 entry points.
  EXPECT_TRUE(openDataset(root + "/mav0"));
  EXPECT_TRUE(openDataset(root + "/mav0/cam0"));
}

}  // namespace
}  // namespace lumaslam::io
