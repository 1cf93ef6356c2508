#include "v4l2/pixel_format.h"

#include <cctype>
#include <cstring>
#include <linux/videodev2.h>

namespace lumaslam::drivers::v4l2 {

std::uint32_t fourcc(PixelFormat f) {
  switch (f) {
    case PixelFormat::Grey:
      return V4L2_PIX_FMT_GREY;
    case PixelFormat::Y10:
      return V4L2_PIX_FMT_Y10;
    case PixelFormat::Y12:
      return V4L2_PIX_FMT_Y12;
    case PixelFormat::Y16:
      return V4L2_PIX_FMT_Y16;
    case PixelFormat::Yuyv:
      return V4L2_PIX_FMT_YUYV;
    case PixelFormat::Rgb24:
      return V4L2_PIX_FMT_RGB24;
    case PixelFormat::Bgr24:
      return V4L2_PIX_FMT_BGR24;
  }
  return 0;
}

std::optional<PixelFormat> fromFourcc(std::uint32_t code) {
  for (PixelFormat f : kAllFormats) {
    if (fourcc(f) == code) {
      return f;
    }
  }
  return std::nullopt;
}

std::string fourccString(std::uint32_t code) {
  std::string s(4, ' ');
  for (int i = 0; i < 4; ++i) {
    const auto c = static_cast<unsigned char>((code >> (8 * i)) & 0xFFU);
    s[static_cast<std::size_t>(i)] = std::isprint(c) != 0 ? static_cast<char>(c) : '?';
  }
  return s;
}

std::optional<PixelFormat> parsePixelFormat(std::string_view name) {
  std::string up;
  for (char c : name) {
    up.push_back(static_cast<char>(std::toupper(static_cast<unsigned char>(c))));
  }
  for (PixelFormat f : kAllFormats) {
    if (up == toString(f)) {
      return f;
    }
  }
  return std::nullopt;
}

const char* toString(PixelFormat f) {
  switch (f) {
    case PixelFormat::Grey:
      return "GREY";
    case PixelFormat::Y10:
      return "Y10";
    case PixelFormat::Y12:
      return "Y12";
    case PixelFormat::Y16:
      return "Y16";
    case PixelFormat::Yuyv:
      return "YUYV";
    case PixelFormat::Rgb24:
      return "RGB24";
    case PixelFormat::Bgr24:
      return "BGR24";
  }
  return "?";
}

int bytesPerPixel(PixelFormat f) {
  switch (f) {
    case PixelFormat::Grey:
      return 1;
    case PixelFormat::Rgb24:
    case PixelFormat::Bgr24:
      return 3;
    default:
      return 2;
  }
}

namespace {

// 16-bit little-endian words with `bits` significant bits (in the low bits, as V4L2 defines
// Y10/Y12/Y16) -> their top 8 bits.
void wordsToGrey8(const std::uint8_t* row, int width, int bits, std::uint8_t* out) {
  const int shift = bits - 8;
  for (std::size_t x = 0; x < static_cast<std::size_t>(width); ++x) {
    const auto v =
        static_cast<unsigned>(row[2 * x]) | (static_cast<unsigned>(row[2 * x + 1]) << 8U);
    const unsigned g = v >> static_cast<unsigned>(shift);
    out[x] = static_cast<std::uint8_t>(g > 255U ? 255U : g);
  }
}

// 8-bit colour triples (r, g, b at byte offsets ri, gi, bi) -> BT.601 luma, rounded.
void rgbToGrey8(const std::uint8_t* row, int width, int ri, int gi, int bi, std::uint8_t* out) {
  for (std::size_t x = 0; x < static_cast<std::size_t>(width); ++x) {
    const std::uint8_t* p = row + 3 * x;
    out[x] = static_cast<std::uint8_t>((77U * p[ri] + 150U * p[gi] + 29U * p[bi] + 128U) >> 8U);
  }
}

}  // namespace

bool toGrey8(PixelFormat f, const std::uint8_t* src, std::size_t bytes_used,
             std::size_t bytes_per_line, ImageView<std::uint8_t> dst) {
  const int w = dst.width();
  const int h = dst.height();
  const auto row_bytes = static_cast<std::size_t>(w) * static_cast<std::size_t>(bytesPerPixel(f));
  if (src == nullptr || w <= 0 || h <= 0 || bytes_per_line < row_bytes) {
    return false;
  }
  // The last row needs only its pixels, not the full stride.
  const std::size_t needed = bytes_per_line * static_cast<std::size_t>(h - 1) + row_bytes;
  if (bytes_used < needed) {
    return false;
  }
  for (int y = 0; y < h; ++y) {
    const std::uint8_t* row = src + bytes_per_line * static_cast<std::size_t>(y);
    std::uint8_t* out = dst.row(y);
    switch (f) {
      case PixelFormat::Grey:
        std::memcpy(out, row, static_cast<std::size_t>(w));
        break;
      case PixelFormat::Y10:
        wordsToGrey8(row, w, 10, out);
        break;
      case PixelFormat::Y12:
        wordsToGrey8(row, w, 12, out);
        break;
      case PixelFormat::Y16:
        wordsToGrey8(row, w, 16, out);
        break;
      case PixelFormat::Yuyv:
        for (std::size_t x = 0; x < static_cast<std::size_t>(w); ++x) {
          out[x] = row[2 * x];
        }
        break;
      case PixelFormat::Rgb24:
        rgbToGrey8(row, w, 0, 1, 2, out);
        break;
      case PixelFormat::Bgr24:
        rgbToGrey8(row, w, 2, 1, 0, out);
        break;
    }
  }
  return true;
}

}  // namespace lumaslam::drivers::v4l2
