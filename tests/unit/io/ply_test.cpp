#include "io/ply.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "test_util.h"

namespace lumaslam::io {
namespace {

using ::testing::HasSubstr;

PointCloud sampleCloud(std::size_t n, bool normals, bool colours) {
  PointCloud c;
  for (std::size_t i = 0; i < n; ++i) {
    const auto f = static_cast<float>(i);
    c.positions.emplace_back(f * 0.5F, -f, 1e-3F * f);
    c.intensities.push_back(static_cast<std::uint8_t>(i % 256));
    if (normals) {
      c.normals.emplace_back(0.0F, 0.6F, 0.8F);
    }
    if (colours) {
      c.colours.push_back({static_cast<std::uint8_t>(i), 2, 3});
    }
  }
  return c;
}

void expectEqual(const PointCloud& a, const PointCloud& b) {
  EXPECT_EQ(a.positions, b.positions);
  EXPECT_EQ(a.intensities, b.intensities);
  EXPECT_EQ(a.normals, b.normals);
  EXPECT_EQ(a.colours, b.colours);
}

TEST(Ply, RoundTripPlain) {
  test::TempDir dir;
  const PointCloud in = sampleCloud(10000, false, false);  // more than one write block
  ASSERT_TRUE(writePly(dir.file("map.ply"), in));
  const std::string raw = test::readAll(dir.file("map.ply"));
  EXPECT_EQ(raw.rfind("ply\nformat binary_little_endian 1.0\n", 0), 0U);
  EXPECT_THAT(raw, HasSubstr("element vertex 10000\nproperty float x\nproperty float y\n"
                             "property float z\nproperty uchar intensity\nend_header\n"));
  EXPECT_EQ(raw.size(), raw.find("end_header\n") + 11 + std::size_t{10000} * 13);
  auto out = readPly(dir.file("map.ply"));
  ASSERT_TRUE(out) << out.error().message;
  expectEqual(in, *out);
}

TEST(Ply, RoundTripWithNormalsAndColours) {
  test::TempDir dir;
  const PointCloud in = sampleCloud(100, true, true);
  ASSERT_TRUE(writePly(dir.file("map.ply"), in));
  auto out = readPly(dir.file("map.ply"));
  ASSERT_TRUE(out) << out.error().message;
  expectEqual(in, *out);
}

TEST(Ply, EmptyCloud) {
  test::TempDir dir;
  ASSERT_TRUE(writePly(dir.file("map.ply"), PointCloud{}));
  auto out = readPly(dir.file("map.ply"));
  ASSERT_TRUE(out);
  EXPECT_TRUE(out->positions.empty());
}

TEST(Ply, WriterRejectsMismatchedArrays) {
  test::TempDir dir;
  PointCloud c = sampleCloud(3, false, false);
  c.intensities.pop_back();
  EXPECT_FALSE(writePly(dir.file("map.ply"), c));
  EXPECT_FALSE(std::filesystem::exists(dir.file("map.ply")));
}

TEST(Ply, ReaderErrors) {
  test::TempDir dir;
  test::writeText(dir.file("a.ply"), "ply\nformat ascii 1.0\nelement vertex 0\nend_header\n");
  auto ascii = readPly(dir.file("a.ply"));
  ASSERT_FALSE(ascii);
  EXPECT_THAT(ascii.error().message, HasSubstr("a.ply:2: only 'format binary_little_endian 1.0'"));
  test::writeText(dir.file("b.ply"),
                  "ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\n"
                  "property float y\nproperty float z\nend_header\nshort");
  auto truncated = readPly(dir.file("b.ply"));
  ASSERT_FALSE(truncated);
  EXPECT_THAT(truncated.error().message,
              HasSubstr("b.ply: body holds 5 bytes, the header announces 2 vertices of 12 bytes"));
  test::writeText(dir.file("c.txt"), "hello");
  EXPECT_FALSE(readPly(dir.file("c.txt")));
}

}  // namespace
}  // namespace lumaslam::io
