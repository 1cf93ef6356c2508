#pragma once
// Synthetic images for the feature tests: squares with known corners, a random textured scene
// (OpenCV drawing, fixed seed), exact 90-degree rotation, and Mat <-> Image conversion.
//
// Thread-safety: plain functions, reentrant.

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "core/image.h"
#include "slam/features/features.h"

namespace lumaslam::features::testing {

inline cv::Mat asMat(ImageU8& img) {
  return {img.height(), img.width(), CV_8UC1, img.data()};
}

inline ImageU8 fromMat(const cv::Mat& m) {
  ImageU8 out(m.cols, m.rows);
  for (int y = 0; y < m.rows; ++y) {
    for (int x = 0; x < m.cols; ++x) {
      out(x, y) = m.at<std::uint8_t>(y, x);
    }
  }
  return out;
}

// Bright size x size squares on a dark background every `spacing` px; `corners` receives the
// four corner pixels of each square.
inline ImageU8 squares(int w, int h, int size, int spacing, std::vector<Point2f>* corners) {
  ImageU8 img(w, h);
  img.fill(30);
  for (int y0 = spacing; y0 + size + spacing <= h; y0 += spacing) {
    for (int x0 = spacing; x0 + size + spacing <= w; x0 += spacing) {
      for (int y = y0; y < y0 + size; ++y) {
        for (int x = x0; x < x0 + size; ++x) {
          img(x, y) = 220;
        }
      }
      const auto fx0 = static_cast<float>(x0);
      const auto fy0 = static_cast<float>(y0);
      const auto fs = static_cast<float>(size - 1);
      corners->push_back({fx0, fy0});
      corners->push_back({fx0 + fs, fy0});
      corners->push_back({fx0, fy0 + fs});
      corners->push_back({fx0 + fs, fy0 + fs});
    }
  }
  return img;
}

// A cluttered random scene: filled rectangles, circles and triangles of random grey, lightly
// blurred (anti-aliasing), with mild noise. Deterministic in `seed` for a given OpenCV.
inline cv::Mat textureMat(int w, int h, std::uint64_t seed, int shapes = 900) {
  cv::RNG rng(seed);
  cv::Mat m(h, w, CV_8UC1, cv::Scalar(128));
  for (int i = 0; i < shapes; ++i) {
    const cv::Scalar grey(rng.uniform(0, 256));
    const int kind = rng.uniform(0, 3);
    const cv::Point c(rng.uniform(-20, w + 20), rng.uniform(-20, h + 20));
    const int s = rng.uniform(4, 30);
    if (kind == 0) {
      cv::rectangle(m, c, c + cv::Point(rng.uniform(4, 40), rng.uniform(4, 40)), grey, cv::FILLED);
    } else if (kind == 1) {
      cv::circle(m, c, s, grey, cv::FILLED, cv::LINE_AA);
    } else {
      const std::vector<cv::Point> tri = {
          c, c + cv::Point(rng.uniform(-40, 40), rng.uniform(-40, 40)),
          c + cv::Point(rng.uniform(-40, 40), rng.uniform(-40, 40))};
      cv::fillConvexPoly(m, tri, grey, cv::LINE_AA);
    }
  }
  cv::GaussianBlur(m, m, cv::Size(3, 3), 0.7);
  cv::Mat noise(h, w, CV_16SC1);
  rng.fill(noise, cv::RNG::NORMAL, 0, 1.5);
  cv::Mat m16;
  m.convertTo(m16, CV_16SC1);
  m16 += noise;
  m16.convertTo(m, CV_8UC1);
  return m;
}

inline ImageU8 texture(int w, int h, std::uint64_t seed) {
  return fromMat(textureMat(w, h, seed));
}

// Exact 90-degree clockwise rotation in image axes (x right, y down): out(h-1-y, x) = in(x, y),
// i.e. a point (x, y) maps to (h-1-y, x) and a direction angle a to a + pi/2.
inline ImageU8 rotate90(const ImageU8& in) {
  ImageU8 out(in.height(), in.width());
  for (int y = 0; y < in.height(); ++y) {
    for (int x = 0; x < in.width(); ++x) {
      out(in.height() - 1 - y, x) = in(x, y);
    }
  }
  return out;
}

}  // namespace lumaslam::features::testing
