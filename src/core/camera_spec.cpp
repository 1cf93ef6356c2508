#include "core/camera_spec.h"

namespace lumaslam {

const char* toString(CameraModelKind kind) {
  switch (kind) {
    case CameraModelKind::Pinhole:
      return "Pinhole";
    case CameraModelKind::RadTan:
      return "RadTan";
    case CameraModelKind::Fov:
      return "FOV";
    case CameraModelKind::KannalaBrandt:
      return "KannalaBrandt";
  }
  return "unknown";
}

}  // namespace lumaslam
