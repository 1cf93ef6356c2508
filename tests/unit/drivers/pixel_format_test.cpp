// drivers/v4l2/pixel_format: every supported layout converts to the expected 8-bit plane, strides
// and short buffers are honoured, and the names round-trip.
#include "v4l2/pixel_format.h"

#include <cstdint>
#include <linux/videodev2.h>
#include <vector>

#include <gtest/gtest.h>

namespace lumaslam::drivers::v4l2 {
namespace {

constexpr int kW = 7;  // odd: no accidental pairing of YUYV samples across rows
constexpr int kH = 3;

std::uint8_t expected(int x, int y) {
  return static_cast<std::uint8_t>(x * 31 + y * 57 + 3);
}

// A buffer of format f holding expected(x, y) (as its format represents it), rows `stride` bytes.
std::vector<std::uint8_t> makeBuffer(PixelFormat f, std::size_t stride) {
  std::vector<std::uint8_t> b(stride * kH, 0xEE);
  for (int y = 0; y < kH; ++y) {
    std::uint8_t* row = b.data() + stride * static_cast<std::size_t>(y);
    for (std::size_t x = 0; x < static_cast<std::size_t>(kW); ++x) {
      const unsigned v = expected(static_cast<int>(x), y);
      switch (f) {
        case PixelFormat::Grey:
          row[x] = static_cast<std::uint8_t>(v);
          break;
        case PixelFormat::Y10:
        case PixelFormat::Y12:
        case PixelFormat::Y16: {
          const int bits = f == PixelFormat::Y10 ? 10 : f == PixelFormat::Y12 ? 12 : 16;
          // the 8 bits on top, then low bits that must not leak into the result
          const unsigned w = (v << static_cast<unsigned>(bits - 8)) |
                             ((1U << static_cast<unsigned>(bits - 8)) - 1U);
          row[2 * x] = static_cast<std::uint8_t>(w & 0xFFU);
          row[2 * x + 1] = static_cast<std::uint8_t>(w >> 8U);
          break;
        }
        case PixelFormat::Yuyv:
          row[2 * x] = static_cast<std::uint8_t>(v);
          row[2 * x + 1] = static_cast<std::uint8_t>(x % 2 == 0 ? 0x10 : 0xF0);  // U / V
          break;
        case PixelFormat::Rgb24:
        case PixelFormat::Bgr24:  // grey: R = G = B, whose luma is exact
          row[3 * x] = row[3 * x + 1] = row[3 * x + 2] = static_cast<std::uint8_t>(v);
          break;
      }
    }
  }
  return b;
}

TEST(PixelFormat, EveryFormatGivesTheGreyPlaneWithPaddedRows) {
  for (PixelFormat f : kAllFormats) {
    SCOPED_TRACE(toString(f));
    const std::size_t stride = static_cast<std::size_t>(kW * bytesPerPixel(f)) + 5;  // padded
    const std::vector<std::uint8_t> buf = makeBuffer(f, stride);
    Image<std::uint8_t> out(kW, kH);
    ASSERT_TRUE(toGrey8(f, buf.data(), buf.size(), stride, out.view()));
    for (int y = 0; y < kH; ++y) {
      for (int x = 0; x < kW; ++x) {
        EXPECT_EQ(out(x, y), expected(x, y)) << x << "," << y;
      }
    }
  }
}

TEST(PixelFormat, AShortBufferIsRefusedAndNothingWritten) {
  for (PixelFormat f : kAllFormats) {
    SCOPED_TRACE(toString(f));
    const auto stride = static_cast<std::size_t>(kW) * static_cast<std::size_t>(bytesPerPixel(f));
    const std::vector<std::uint8_t> buf = makeBuffer(f, stride);
    Image<std::uint8_t> out(kW, kH);
    for (int y = 0; y < kH; ++y) {
      for (int x = 0; x < kW; ++x) {
        out(x, y) = 0x5A;
      }
    }
    EXPECT_FALSE(toGrey8(f, buf.data(), buf.size() - 1, stride, out.view()));
    EXPECT_FALSE(toGrey8(f, buf.data(), buf.size(), stride - 1, out.view()));  // stride < row
    EXPECT_FALSE(toGrey8(f, nullptr, buf.size(), stride, out.view()));
    EXPECT_EQ(out(0, 0), 0x5A);
    EXPECT_EQ(out(kW - 1, kH - 1), 0x5A);
    // The last row needs its pixels only, not a full padded stride.
    const std::vector<std::uint8_t> padded = makeBuffer(f, stride + 8);
    EXPECT_TRUE(toGrey8(f, padded.data(), padded.size() - 8, stride + 8, out.view()));
  }
}

TEST(PixelFormat, ColourBecomesBt601LumaInEitherByteOrder) {
  // One pixel each of red, green, blue, as R,G,B bytes and as B,G,R bytes.
  const std::uint8_t rgb[] = {255, 0, 0, 0, 255, 0, 0, 0, 255};
  const std::uint8_t bgr[] = {0, 0, 255, 0, 255, 0, 255, 0, 0};
  Image<std::uint8_t> a(3, 1);
  Image<std::uint8_t> b(3, 1);
  ASSERT_TRUE(toGrey8(PixelFormat::Rgb24, rgb, sizeof rgb, sizeof rgb, a.view()));
  ASSERT_TRUE(toGrey8(PixelFormat::Bgr24, bgr, sizeof bgr, sizeof bgr, b.view()));
  // 0.299 / 0.587 / 0.114 of 255, in 1/256 steps.
  EXPECT_EQ(a(0, 0), 77);
  EXPECT_EQ(a(1, 0), 149);  // 150 * 255 / 256 = 149.4
  EXPECT_EQ(a(2, 0), 29);
  for (int x = 0; x < 3; ++x) {
    EXPECT_EQ(a(x, 0), b(x, 0)) << x;
  }
  // "auto" never picks colour: a grey format of the device always wins.
  for (PixelFormat f : kAutoOrder) {
    EXPECT_NE(f, PixelFormat::Rgb24);
    EXPECT_NE(f, PixelFormat::Bgr24);
  }
}

TEST(PixelFormat, NamesAndFourccsRoundTrip) {
  for (PixelFormat f : kAllFormats) {
    EXPECT_EQ(fromFourcc(fourcc(f)), f);
    EXPECT_EQ(parsePixelFormat(toString(f)), f);
  }
  EXPECT_EQ(parsePixelFormat("grey"), PixelFormat::Grey);
  EXPECT_EQ(parsePixelFormat("y16"), PixelFormat::Y16);
  EXPECT_FALSE(parsePixelFormat("MJPG"));
  EXPECT_FALSE(parsePixelFormat(""));
  EXPECT_FALSE(fromFourcc(V4L2_PIX_FMT_MJPEG));
  EXPECT_FALSE(fromFourcc(V4L2_PIX_FMT_NV12));
  EXPECT_EQ(fourccString(V4L2_PIX_FMT_GREY), "GREY");
  EXPECT_EQ(fourccString(V4L2_PIX_FMT_Y10), "Y10 ");
  EXPECT_EQ(fourccString(0x01024341U), "AC??");
}

}  // namespace
}  // namespace lumaslam::drivers::v4l2
