#pragma once
// Realistic calibrations shared by the camera and rectification tests (absolute pixels,
// pixel-centre convention of camera_spec.h).

#include <ostream>
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/camera_spec.h"

namespace lumaslam::test {

struct NamedSpec {
  std::string name;
  CameraSpec spec;
};
// GoogleTest prints parameters with this instead of a byte dump.
// NOLINTNEXTLINE(readability-identifier-naming): the name GoogleTest looks up
inline void PrintTo(const NamedSpec& s, std::ostream* os) {
  *os << s.name;
}

inline CameraSpec makeSpec(CameraModelKind kind, std::vector<double> params, int w, int h) {
  CameraSpec s;
  s.model = kind;
  s.params = std::move(params);
  s.width = w;
  s.height = h;
  return s;
}

inline std::vector<NamedSpec> realisticSpecs() {
  return {
      {"Pinhole", makeSpec(CameraModelKind::Pinhole, {500.0, 505.0, 319.5, 239.5}, 640, 480)},
      // EuRoC MAV cam0 (sensor.yaml), 8 values: k3 absent.
      {"EurocRadTan", makeSpec(CameraModelKind::RadTan,
                               {458.654, 457.296, 367.215, 248.375, -0.28340811, 0.07395907,
                                0.00019359, 1.76187114e-05},
                               752, 480)},
      {"RadTanK3",
       makeSpec(CameraModelKind::RadTan,
                {420.0, 418.0, 322.0, 236.0, -0.25, 0.06, 8e-4, -5e-4, -0.004}, 640, 480)},
      // TUM monoVO (camera.txt is relative: 0.5357 0.6696 0.4932 0.5004 0.898 at 1280x1024).
      {"MonoVoFov",
       makeSpec(CameraModelKind::Fov, {685.72, 685.64, 630.86, 511.92, 0.897966}, 1280, 1024)},
      // ShutTUM-like wide FOV: the image corners lie beyond the lens' 180 degree circle.
      {"ShutTumFov", makeSpec(CameraModelKind::Fov,
                              {0.354 * 1280, 0.354 * 1280, 639.5, 511.5, 0.939}, 1280, 1024)},
      // TUM VI 512x512 equidistant fisheye (cam0).
      {"TumViKannalaBrandt",
       makeSpec(CameraModelKind::KannalaBrandt,
                {190.97847715128717, 190.9733070521226, 254.93170605935475, 256.8974428996504,
                 0.0034823894022493434, 0.0007150348452162257, -0.0020532361418706202,
                 0.00020293673591811182},
                512, 512)},
  };
}

}  // namespace lumaslam::test
