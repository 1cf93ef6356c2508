#pragma once
// CameraSpec: what a calibration file says about a camera, before it becomes a model object.
// io/ parses DSO's camera.txt and EuRoC's sensor.yaml into this; core/camera.h turns it into a
// CameraModel (makeCamera) and a rectification map to an ideal pinhole.
//
// Intrinsics are always stored in absolute pixels here (the reader converts DSO's relative
// form), with DSO's pixel-centre convention converted too: pixel (0,0) is the centre of the
// top-left pixel.

#include <string>
#include <vector>

namespace lumaslam {

enum class CameraModelKind {
  Pinhole,        // fx fy cx cy
  RadTan,         // fx fy cx cy k1 k2 p1 p2 (OpenCV plumb-bob, k3 optional as 9th value)
  Fov,            // fx fy cx cy omega (DSO / ATAN model)
  KannalaBrandt,  // fx fy cx cy k1 k2 k3 k4 (equidistant)
};

// DSO's second and third lines of camera.txt: what the rectified output looks like.
enum class RectifyMode {
  Crop,     // largest pinhole that contains only valid pixels
  Full,     // pinhole that keeps every input pixel (with invalid borders)
  None,     // same intrinsics as the input pinhole part (only for undistorted models)
  Explicit  // the file gives fx fy cx cy of the output pinhole
};

struct CameraSpec {
  CameraModelKind model = CameraModelKind::Pinhole;
  std::vector<double> params;  // absolute pixels, layout per CameraModelKind above
  int width = 0;
  int height = 0;
  RectifyMode rectify = RectifyMode::None;
  std::vector<double> output_params;  // fx fy cx cy when rectify == Explicit
  int output_width = 0;               // 0: same as input
  int output_height = 0;
};

const char* toString(CameraModelKind kind);

}  // namespace lumaslam
