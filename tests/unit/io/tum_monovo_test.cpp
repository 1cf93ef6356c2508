#include "io/tum_monovo.h"

#include <filesystem>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <zip.h>

#include "io/dataset.h"
#include "test_util.h"

namespace lumaslam::io {
namespace {

using ::testing::HasSubstr;

constexpr int kW = 32;
constexpr int kH = 24;

// Frame i: a horizontal ramp offset by 10*i, so frames are told apart by pixel (0,0).
cv::Mat frameImage(int i) {
  cv::Mat m(kH, kW, CV_8U);
  for (int y = 0; y < kH; ++y) {
    for (int x = 0; x < kW; ++x) {
      m.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(10 * i + x);
    }
  }
  return m;
}

std::string frameName(int i) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "%05d.png", i);
  return buf;
}

std::string timesText(int n, bool with_exposure) {
  std::string s = "# id t_s exposure_ms\n";
  for (int i = 0; i < n; ++i) {
    s += frameName(i).substr(0, 5) + " " + std::to_string(100 + i) + ".05";
    if (with_exposure) {
      s += " " + std::to_string(2 * (i + 1)) + ".5";
    }
    s += "\n";
  }
  return s;
}

constexpr const char* kCamera = "Pinhole 30 30 15.5 11.5 0\n32 24\nnone\n32 24\n";

void writeImagesFolder(const test::TempDir& dir, int n) {
  std::filesystem::create_directories(dir.file("images"));
  for (int i = 0; i < n; ++i) {
    ASSERT_TRUE(cv::imwrite(dir.file("images/" + frameName(i)), frameImage(i)));
  }
}

void writeImagesZip(const test::TempDir& dir, int n) {
  int err = 0;
  zip_t* z = zip_open(dir.file("images.zip").c_str(), ZIP_CREATE | ZIP_TRUNCATE, &err);
  ASSERT_NE(z, nullptr);
  std::vector<std::vector<uchar>> encoded(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    auto& bytes = encoded[static_cast<std::size_t>(i)];
    ASSERT_TRUE(cv::imencode(".png", frameImage(i), bytes));
    zip_source_t* src = zip_source_buffer(z, bytes.data(), bytes.size(), 0);
    ASSERT_NE(src, nullptr);
    ASSERT_GE(zip_file_add(z, frameName(i).c_str(), src, ZIP_FL_ENC_UTF_8), 0);
  }
  ASSERT_EQ(zip_close(z), 0);  // reads the buffers, which are still alive here
}

void writeTextFiles(const test::TempDir& dir, int n, bool with_exposure) {
  test::writeText(dir.file("times.txt"), timesText(n, with_exposure));
  test::writeText(dir.file("camera.txt"), kCamera);
}

Error openErr(const std::string& path) {
  auto ds = openDataset(path);
  EXPECT_FALSE(ds) << "expected an error opening " << path;
  return ds ? Error{} : ds.error();
}

void expectFramesLoad(Dataset& ds, int n) {
  ImageU8 img(ds.width(), ds.height());
  for (int i = 0; i < n; ++i) {
    auto r = ds.loadImage(static_cast<std::size_t>(i), img.view());
    ASSERT_TRUE(r) << r.error().message;
    EXPECT_EQ(img(0, 0), 10 * i) << "frame " << i;
    EXPECT_EQ(img(5, 3), 10 * i + 5) << "frame " << i;
  }
}

TEST(TimesFile, ThreeColumns) {
  auto t = parseTimesFile("00000 1.5 10\n00001 1.55 20.25\n", "times.txt");
  ASSERT_TRUE(t) << t.error().message;
  ASSERT_EQ(t->size(), 2U);
  EXPECT_EQ((*t)[0].id, "00000");
  EXPECT_EQ((*t)[0].t_ns, 1'500'000'000);
  EXPECT_EQ((*t)[1].t_ns, 1'550'000'000);
  EXPECT_DOUBLE_EQ(*(*t)[1].exposure_ms, 20.25);
}

TEST(TimesFile, TwoColumnsAndNanosecondPrecision) {
  auto t =
      parseTimesFile("# comment\n\n0 1403715273.262142976\n1 1403715273.312143104\n", "times.txt");
  ASSERT_TRUE(t) << t.error().message;
  ASSERT_EQ(t->size(), 2U);
  EXPECT_EQ((*t)[0].t_ns, 1403715273262142976);
  EXPECT_EQ((*t)[1].t_ns, 1403715273312143104);
  EXPECT_FALSE((*t)[0].exposure_ms);
  EXPECT_EQ((*t)[1].line, 4);
}

TEST(TimesFile, RejectsWrongColumnCount) {
  auto r = parseTimesFile("0 1.0 5\n1 1.1 5\n2 1.2 5 7\n", "times.txt");
  ASSERT_FALSE(r);
  EXPECT_THAT(r.error().message,
              HasSubstr("times.txt:3: expected 'id t_s [exposure_ms]' (2 or 3 columns), got 4"));
  auto one = parseTimesFile("0\n", "times.txt");
  ASSERT_FALSE(one);
  EXPECT_THAT(one.error().message, HasSubstr("times.txt:1:"));
}

TEST(TimesFile, RejectsMixedColumnCounts) {
  auto r = parseTimesFile("0 1.0 5\n1 1.1\n", "times.txt");
  ASSERT_FALSE(r);
  EXPECT_THAT(r.error().message, HasSubstr("times.txt:2: expected 3 columns like line 1, got 2"));
}

TEST(TimesFile, RejectsNonMonotonicTimestamps) {
  auto r = parseTimesFile("0 1.0\n1 1.1\n2 1.1\n", "times.txt");
  ASSERT_FALSE(r);
  EXPECT_THAT(r.error().message,
              HasSubstr("times.txt:3: timestamp 1.1 s is not after the previous one"));
  EXPECT_THAT(r.error().message, HasSubstr("strictly increase"));
  auto back = parseTimesFile("0 2.0\n1 1.0\n", "times.txt");
  ASSERT_FALSE(back);
  EXPECT_THAT(back.error().message, HasSubstr("times.txt:2:"));
}

TEST(TimesFile, RejectsBadNumbersAndDuplicateIds) {
  auto t = parseTimesFile("0 abc\n", "times.txt");
  ASSERT_FALSE(t);
  EXPECT_THAT(t.error().message, HasSubstr("times.txt:1: timestamp 'abc' is not a number"));
  auto e = parseTimesFile("0 1.0 5\n1 1.1 -3\n", "times.txt");
  ASSERT_FALSE(e);
  EXPECT_THAT(e.error().message,
              HasSubstr("times.txt:2: exposure '-3' ms is not a positive number"));
  auto d = parseTimesFile("7 1.0\n7 1.1\n", "times.txt");
  ASSERT_FALSE(d);
  EXPECT_THAT(d.error().message, HasSubstr("times.txt:2: id '7' repeats line 1"));
  auto empty = parseTimesFile("# nothing\n", "times.txt");
  ASSERT_FALSE(empty);
  EXPECT_THAT(empty.error().message, HasSubstr("times.txt: no frames"));
}

TEST(TimesFile, WriteReadRoundTrip) {
  test::TempDir dir;
  std::vector<TimesEntry> in = {{"00000", 1403715273262142976, 10.5, 0},
                                {"00001", 1403715273312143104, 11.25, 0}};
  ASSERT_TRUE(writeTimesFile(dir.file("times.txt"), in));
  auto out = readTimesFile(dir.file("times.txt"));
  ASSERT_TRUE(out);
  ASSERT_EQ(out->size(), 2U);
  EXPECT_EQ((*out)[1].t_ns, in[1].t_ns);
  EXPECT_EQ((*out)[1].exposure_ms, in[1].exposure_ms);
}

TEST(TumMonoVo, ImagesFolderWithExposures) {
  test::TempDir dir;
  writeImagesFolder(dir, 4);
  writeTextFiles(dir, 4, true);
  auto ds = openDataset(dir.path());
  ASSERT_TRUE(ds) << ds.error().message;
  EXPECT_EQ((*ds)->format(), DatasetFormat::TumMonoVo);
  EXPECT_EQ((*ds)->width(), kW);
  EXPECT_EQ((*ds)->height(), kH);
  const auto& frames = (*ds)->frames();
  ASSERT_EQ(frames.size(), 4U);
  EXPECT_EQ(frames[2].t_ns, 102'050'000'000);
  EXPECT_TRUE(frames[2].exposure_known);
  EXPECT_DOUBLE_EQ(frames[2].exposure_us, 6500.0);
  EXPECT_EQ(frames[2].name, "00002.png");
  EXPECT_FALSE((*ds)->photometric().inverse_response);
  EXPECT_FALSE((*ds)->photometric().vignette);
  expectFramesLoad(**ds, 4);
}

TEST(TumMonoVo, ImagesZipWithoutExposures) {
  test::TempDir dir;
  writeImagesZip(dir, 5);
  writeTextFiles(dir, 5, false);
  auto ds = openDataset(dir.path());
  ASSERT_TRUE(ds) << ds.error().message;
  const auto& frames = (*ds)->frames();
  ASSERT_EQ(frames.size(), 5U);
  EXPECT_FALSE(frames[0].exposure_known);
  EXPECT_EQ(frames[4].name, "00004.png");
  expectFramesLoad(**ds, 5);
  // Random access, backwards: the zip reader has no streaming assumption.
  ImageU8 img(kW, kH);
  ASSERT_TRUE((*ds)->loadImage(1, img.view()));
  EXPECT_EQ(img(0, 0), 10);
}

TEST(TumMonoVo, LoadsIntoStridedBuffer) {
  test::TempDir dir;
  writeImagesFolder(dir, 2);
  writeTextFiles(dir, 2, true);
  auto ds = openDataset(dir.path());
  ASSERT_TRUE(ds) << ds.error().message;
  std::vector<std::uint8_t> storage(static_cast<std::size_t>((kW + 8) * kH), 0);
  ImageView<std::uint8_t> view(storage.data(), kW, kH, kW + 8);
  ASSERT_TRUE((*ds)->loadImage(1, view));
  EXPECT_EQ(view(0, 5), 10);
  EXPECT_EQ(view(31, 23), 41);
  EXPECT_EQ(storage[static_cast<std::size_t>(kW)], 0) << "padding must stay untouched";
}

TEST(TumMonoVo, IdsMapToNumberedFiles) {
  // ids "0".."2" name files 00000.png.. by numeric value; times listed in id order.
  test::TempDir dir;
  writeImagesFolder(dir, 3);
  test::writeText(dir.file("times.txt"), "0 1.0 1\n1 1.1 1\n2 1.2 1\n");
  test::writeText(dir.file("camera.txt"), kCamera);
  auto ds = openDataset(dir.path());
  ASSERT_TRUE(ds) << ds.error().message;
  EXPECT_EQ((*ds)->frames()[2].name, "00002.png");
  expectFramesLoad(**ds, 3);
}

TEST(TumMonoVo, UnmatchedIdsFallBackToSortedOrder) {
  test::TempDir dir;
  writeImagesFolder(dir, 3);
  test::writeText(dir.file("times.txt"), "a 1.0\nb 1.1\nc 1.2\n");
  test::writeText(dir.file("camera.txt"), kCamera);
  auto ds = openDataset(dir.path());
  ASSERT_TRUE(ds) << ds.error().message;
  EXPECT_EQ((*ds)->frames()[1].name, "00001.png");
  expectFramesLoad(**ds, 3);
}

TEST(TumMonoVo, PhotometricFilesAreLoaded) {
  test::TempDir dir;
  writeImagesFolder(dir, 2);
  writeTextFiles(dir, 2, true);
  std::string pcalib;
  for (int i = 0; i < 256; ++i) {
    pcalib += std::to_string(i) + " ";
  }
  test::writeText(dir.file("pcalib.txt"), pcalib);
  ASSERT_TRUE(cv::imwrite(dir.file("vignette.png"), cv::Mat(kH, kW, CV_16U, cv::Scalar(30000))));
  auto ds = openDataset(dir.path());
  ASSERT_TRUE(ds) << ds.error().message;
  ASSERT_TRUE((*ds)->photometric().inverse_response);
  EXPECT_FLOAT_EQ((*(*ds)->photometric().inverse_response)[255], 255.0F);
  ASSERT_TRUE((*ds)->photometric().vignette);
  EXPECT_FLOAT_EQ((*(*ds)->photometric().vignette)(3, 3), 1.0F);
}

TEST(TumMonoVo, RejectsVignetteOfWrongSize) {
  test::TempDir dir;
  writeImagesFolder(dir, 2);
  writeTextFiles(dir, 2, true);
  ASSERT_TRUE(cv::imwrite(dir.file("vignette.png"), cv::Mat(10, 10, CV_16U, cv::Scalar(3))));
  const Error e = openErr(dir.path());
  EXPECT_EQ(e.kind, ErrorKind::Input);
  EXPECT_THAT(e.message, HasSubstr("vignette.png: size 10x10 does not match the camera's 32x24"));
}

TEST(TumMonoVo, RejectsBadPcalib) {
  test::TempDir dir;
  writeImagesFolder(dir, 2);
  writeTextFiles(dir, 2, true);
  test::writeText(dir.file("pcalib.txt"), "1 2 3\n");
  EXPECT_THAT(openErr(dir.path()).message, HasSubstr("pcalib.txt:1: expected 256 values, got 3"));
}

TEST(TumMonoVo, RejectsMissingImages) {
  test::TempDir dir;
  writeImagesFolder(dir, 3);
  writeTextFiles(dir, 5, true);  // times.txt lists 5 frames, images/ has 3
  const Error e = openErr(dir.path());
  EXPECT_EQ(e.kind, ErrorKind::Input);
  EXPECT_THAT(e.message, HasSubstr("times.txt lists 5 frames but"));
  EXPECT_THAT(e.message, HasSubstr("holds 3 images"));
  EXPECT_THAT(e.message, HasSubstr("2 frames have no image (first: id '00003', "));
  EXPECT_THAT(e.message, HasSubstr("times.txt:5)"));
}

TEST(TumMonoVo, RejectsExtraImages) {
  test::TempDir dir;
  writeImagesZip(dir, 4);
  writeTextFiles(dir, 3, false);
  const Error e = openErr(dir.path());
  EXPECT_THAT(
      e.message,
      HasSubstr("images.zip holds 4 images; 1 images are not in times.txt (first: 00003.png)"));
}

TEST(TumMonoVo, RejectsBadTimesThroughOpen) {
  test::TempDir dir;
  writeImagesFolder(dir, 3);
  test::writeText(dir.file("camera.txt"), kCamera);
  test::writeText(dir.file("times.txt"), "00000 1.0 1\n00001 0.9 1\n00002 1.2 1\n");
  EXPECT_THAT(openErr(dir.path()).message, HasSubstr("times.txt:2: timestamp 0.9 s is not after"));
}

TEST(TumMonoVo, RejectsBadCameraThroughOpen) {
  test::TempDir dir;
  writeImagesFolder(dir, 2);
  test::writeText(dir.file("times.txt"), timesText(2, true));
  test::writeText(dir.file("camera.txt"), "Pinhole 30 30 15.5 11.5 0\n32 24\nfoo\n32 24\n");
  EXPECT_THAT(openErr(dir.path()).message,
              HasSubstr("camera.txt:3: expected 'crop', 'full', 'none' or 5 numbers, got 'foo'"));
}

TEST(TumMonoVo, RejectsImageSizeOtherThanCamera) {
  test::TempDir dir;
  writeImagesFolder(dir, 2);
  test::writeText(dir.file("times.txt"), timesText(2, true));
  test::writeText(dir.file("camera.txt"), "Pinhole 30 30 15.5 11.5 0\n40 24\nnone\n40 24\n");
  const Error e = openErr(dir.path());
  EXPECT_THAT(e.message, HasSubstr("00000.png: image is 32x24, expected 40x24"));
  EXPECT_THAT(e.message, HasSubstr("camera.txt"));
}

TEST(TumMonoVo, ConvertsColourAndRejects16Bit) {
  test::TempDir dir;
  writeImagesFolder(dir, 3);
  writeTextFiles(dir, 3, true);
  ASSERT_TRUE(
      cv::imwrite(dir.file("images/00001.png"), cv::Mat(kH, kW, CV_8UC3, cv::Scalar(50, 50, 50))));
  ASSERT_TRUE(cv::imwrite(dir.file("images/00002.png"), cv::Mat(kH, kW, CV_16U, cv::Scalar(5000))));
  auto ds = openDataset(dir.path());
  ASSERT_TRUE(ds) << ds.error().message;
  ImageU8 img(kW, kH);
  ASSERT_TRUE((*ds)->loadImage(1, img.view()));
  EXPECT_EQ(img(4, 4), 50);
  auto r = (*ds)->loadImage(2, img.view());
  ASSERT_FALSE(r);
  EXPECT_THAT(r.error().message, HasSubstr("images/00002.png: 16-bit image"));
}

TEST(TumMonoVo, CorruptAndVanishedImagesNameTheFile) {
  test::TempDir dir;
  writeImagesFolder(dir, 3);
  writeTextFiles(dir, 3, true);
  auto ds = openDataset(dir.path());
  ASSERT_TRUE(ds) << ds.error().message;
  test::writeText(dir.file("images/00001.png"), "garbage");
  std::filesystem::remove(dir.file("images/00002.png"));
  ImageU8 img(kW, kH);
  auto corrupt = (*ds)->loadImage(1, img.view());
  ASSERT_FALSE(corrupt);
  EXPECT_THAT(corrupt.error().message, HasSubstr("images/00001.png: cannot decode"));
  auto gone = (*ds)->loadImage(2, img.view());
  ASSERT_FALSE(gone);
  EXPECT_THAT(gone.error().message, HasSubstr("images/00002.png: cannot open"));
  ImageU8 wrong(kW + 1, kH);
  EXPECT_FALSE((*ds)->loadImage(0, wrong.view()));
  EXPECT_FALSE((*ds)->loadImage(3, img.view()));
}

TEST(TumMonoVo, RejectsMissingPieces) {
  test::TempDir dir;
  test::writeText(dir.file("times.txt"), timesText(2, true));
  EXPECT_THAT(openErr(dir.path()).message, HasSubstr("camera.txt: missing"));
  test::writeText(dir.file("camera.txt"), kCamera);
  EXPECT_THAT(openErr(dir.path()).message, HasSubstr("no images/ folder and no images.zip"));
  test::writeText(dir.file("images.zip"), "not a zip");
  EXPECT_THAT(openErr(dir.path()).message, HasSubstr("images.zip: cannot open zip"));
}

TEST(OpenDataset, RejectsUnknownFolders) {
  test::TempDir dir;
  EXPECT_THAT(openErr(dir.path()).message, HasSubstr("not a dataset"));
  EXPECT_THAT(openErr(dir.file("missing")).message, HasSubstr("no such directory"));
}

}  // namespace
}  // namespace lumaslam::io
