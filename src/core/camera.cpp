#include "core/camera.h"

#include <cmath>
#include <numbers>
#include <string>

namespace lumaslam {

namespace {

std::string countMessage(const CameraSpec& spec, const char* expected) {
  return std::string("camera: ") + toString(spec.model) + " needs " + expected + ", got " +
         std::to_string(spec.params.size());
}

template <typename Model>
Camera build(const CameraSpec& spec) {
  typename Model::Params p = Model::Params::Zero();
  for (std::size_t i = 0; i < spec.params.size(); ++i) {
    p[static_cast<Eigen::Index>(i)] = spec.params[i];
  }
  return Camera(Model(spec.width, spec.height, p));
}

}  // namespace

Result<Camera> makeCamera(const CameraSpec& spec) {
  if (spec.width <= 0 || spec.height <= 0) {
    return inputError("camera: image size must be positive, got " + std::to_string(spec.width) +
                      "x" + std::to_string(spec.height));
  }
  const std::size_t n = spec.params.size();
  switch (spec.model) {
    case CameraModelKind::Pinhole:
      if (n != 4) {
        return inputError(countMessage(spec, "4 parameters (fx fy cx cy)"));
      }
      break;
    case CameraModelKind::RadTan:
      if (n != 8 && n != 9) {
        return inputError(countMessage(spec, "8 or 9 parameters (fx fy cx cy k1 k2 p1 p2 [k3])"));
      }
      break;
    case CameraModelKind::Fov:
      if (n != 5) {
        return inputError(countMessage(spec, "5 parameters (fx fy cx cy omega)"));
      }
      break;
    case CameraModelKind::KannalaBrandt:
      if (n != 8) {
        return inputError(countMessage(spec, "8 parameters (fx fy cx cy k1 k2 k3 k4)"));
      }
      break;
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(spec.params[i])) {
      return inputError(std::string("camera: ") + toString(spec.model) + " parameter " +
                        std::to_string(i + 1) + " is not a finite number");
    }
  }
  if (!(spec.params[0] > 0.0) || !(spec.params[1] > 0.0)) {
    return inputError(std::string("camera: ") + toString(spec.model) +
                      " focal lengths must be positive, got fx=" + std::to_string(spec.params[0]) +
                      " fy=" + std::to_string(spec.params[1]));
  }
  switch (spec.model) {
    case CameraModelKind::Pinhole:
      return build<PinholeModel<double>>(spec);
    case CameraModelKind::RadTan:
      return build<RadTanModel<double>>(spec);
    case CameraModelKind::Fov:
      if (!(spec.params[4] > 0.0 && spec.params[4] < std::numbers::pi)) {
        return inputError("camera: FOV omega must be in (0, pi), got " +
                          std::to_string(spec.params[4]));
      }
      return build<FovModel<double>>(spec);
    case CameraModelKind::KannalaBrandt:
      return build<KannalaBrandtModel<double>>(spec);
  }
  return inputError("camera: unknown camera model");
}

}  // namespace lumaslam
