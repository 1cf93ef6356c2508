#include "photometric/vignette.h"

#include <cmath>

namespace lumaslam::photometric {

bool VignetteModel::physical() const {
  constexpr int kSteps = 1000;
  double prev = (*this)(0.0);
  for (int i = 1; i <= kSteps; ++i) {
    const double v = (*this)(static_cast<double>(i) / kSteps);
    if (!(v > 0.0) || v > prev + 1e-12) {
      return false;
    }
    prev = v;
  }
  return true;
}

RadiusMap::RadiusMap(int width, int height)
    : cx_(0.5 * (width - 1)), cy_(0.5 * (height - 1)), inv_corner_(1.0 / std::hypot(cx_, cy_)) {}

double RadiusMap::operator()(double x, double y) const {
  return std::hypot(x - cx_, y - cy_) * inv_corner_;
}

ImageF32 vignetteImage(const VignetteModel& v, int width, int height) {
  ImageF32 img(width, height);
  const RadiusMap radius(width, height);
  const ImageView<float> view = img.view();
  for (int y = 0; y < height; ++y) {
    float* row = view.row(y);
    for (int x = 0; x < width; ++x) {
      row[x] = static_cast<float>(v(radius(x, y)));
    }
  }
  return img;
}

}  // namespace lumaslam::photometric
