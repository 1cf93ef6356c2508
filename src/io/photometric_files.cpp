#include "io/photometric_files.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "io/atomic_file.h"
#include "io/text_util.h"

namespace lumaslam::io {

using detail::quoteToken;

Result<InverseResponse> parsePcalib(std::string_view text, const std::string& name) {
  InverseResponse g{};
  std::size_t count = 0;
  int last_line = 0;
  for (const auto& line : detail::splitLines(text)) {
    for (const auto token : detail::splitWhitespace(line.text)) {
      const std::string at = name + ":" + std::to_string(line.number);
      double v = 0.0;
      if (!detail::parseDouble(token, v) || !std::isfinite(v)) {
        return inputError(at + ": value " + std::to_string(count) + " " + quoteToken(token) +
                          " is not a finite number");
      }
      if (count >= g.size()) {
        return inputError(at + ": more than 256 values (pcalib.txt holds g(0)..g(255))");
      }
      g[count] = static_cast<float>(v);
      // Checked on the stored float: two doubles that round to one float are not increasing.
      if (count > 0 && !(g[count] > g[count - 1])) {
        return inputError(at + ": value " + std::to_string(count) + " (" +
                          detail::formatDouble(g[count]) + ") is not greater than value " +
                          std::to_string(count - 1) + " (" + detail::formatDouble(g[count - 1]) +
                          "): the inverse response must be strictly increasing");
      }
      ++count;
      last_line = line.number;
    }
  }
  if (count != g.size()) {
    return inputError(name + ":" + std::to_string(std::max(last_line, 1)) +
                      ": expected 256 values, got " + std::to_string(count));
  }
  return g;
}

Result<InverseResponse> readPcalib(const std::string& path) {
  auto text = detail::readTextFile(path);
  if (!text) {
    return tl::unexpected(text.error());
  }
  return parsePcalib(*text, path);
}

Result<void> writePcalib(const std::string& path, const InverseResponse& g) {
  std::string out;
  for (std::size_t i = 0; i < g.size(); ++i) {
    if (!std::isfinite(g[i]) || (i > 0 && !(g[i] > g[i - 1]))) {
      return makeError(ErrorKind::Internal, path + ": refusing to write a non-finite or " +
                                                "non-increasing inverse response (value " +
                                                std::to_string(i) + ")");
    }
    if (i > 0) {
      out += ' ';
    }
    detail::appendDouble(out, static_cast<double>(g[i]));
  }
  out += '\n';
  return writeFileAtomic(path, out);
}

Result<ImageF32> readVignette(const std::string& path, int expected_width, int expected_height) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    return inputError(path + ": no such file");
  }
  cv::Mat m;
  try {
    m = cv::imread(path, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    return inputError(path + ": cannot decode: " + e.what());
  }
  if (m.empty()) {
    return inputError(path + ": cannot decode (not a PNG/JPEG image or corrupt)");
  }
  if (m.channels() != 1) {
    return inputError(path + ": expected a grey image, got " + std::to_string(m.channels()) +
                      " channels (a vignette has one)");
  }
  if (m.depth() != CV_8U && m.depth() != CV_16U) {
    return inputError(path + ": expected 8- or 16-bit pixels");
  }
  if (expected_width > 0 && expected_height > 0 &&
      (m.cols != expected_width || m.rows != expected_height)) {
    return inputError(path + ": size " + std::to_string(m.cols) + "x" + std::to_string(m.rows) +
                      " does not match the camera's " + std::to_string(expected_width) + "x" +
                      std::to_string(expected_height));
  }
  double max_value = 0.0;
  cv::minMaxLoc(m, nullptr, &max_value);
  if (max_value <= 0.0) {
    return inputError(path + ": all pixels are 0 (a vignette needs a positive maximum)");
  }
  ImageF32 v(m.cols, m.rows);
  const auto scale = static_cast<float>(1.0 / max_value);
  for (int y = 0; y < m.rows; ++y) {
    float* dst = v.view().row(y);
    if (m.depth() == CV_8U) {
      const auto* src = m.ptr<std::uint8_t>(y);
      for (int x = 0; x < m.cols; ++x) {
        dst[x] = static_cast<float>(src[x]) * scale;
      }
    } else {
      const auto* src = m.ptr<std::uint16_t>(y);
      for (int x = 0; x < m.cols; ++x) {
        dst[x] = static_cast<float>(src[x]) * scale;
      }
    }
  }
  return v;
}

Result<void> writeVignette(const std::string& path, ImageView<const float> v) {
  if (v.empty()) {
    return makeError(ErrorKind::Internal, path + ": refusing to write an empty vignette");
  }
  float max_value = 0.0F;
  for (int y = 0; y < v.height(); ++y) {
    for (int x = 0; x < v.width(); ++x) {
      const float p = v(x, y);
      if (!std::isfinite(p) || p < 0.0F) {
        return makeError(ErrorKind::Internal,
                         path +
                             ": refusing to write a vignette with a negative or non-finite "
                             "value at (" +
                             std::to_string(x) + ", " + std::to_string(y) + ")");
      }
      max_value = std::max(max_value, p);
    }
  }
  if (max_value <= 0.0F) {
    return makeError(ErrorKind::Internal, path + ": refusing to write an all-zero vignette");
  }
  cv::Mat m(v.height(), v.width(), CV_16U);
  const float scale = 65535.0F / max_value;
  for (int y = 0; y < v.height(); ++y) {
    auto* dst = m.ptr<std::uint16_t>(y);
    for (int x = 0; x < v.width(); ++x) {
      dst[x] = static_cast<std::uint16_t>(std::lround(std::min(65535.0F, v(x, y) * scale)));
    }
  }
  std::vector<uchar> bytes;
  try {
    if (!cv::imencode(".png", m, bytes)) {
      return makeError(ErrorKind::Internal, path + ": PNG encoding failed");
    }
  } catch (const cv::Exception& e) {
    return makeError(ErrorKind::Internal, path + ": PNG encoding failed: " + e.what());
  }
  return writeFileAtomic(
      path, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

}  // namespace lumaslam::io
