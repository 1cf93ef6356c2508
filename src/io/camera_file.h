#pragma once
// DSO's camera.txt <-> CameraSpec.
//
// Accepted layout (4 lines; trailing blank lines are ignored):
//   1: a model line, either
//        "Pinhole fx fy cx cy 0" (the trailing 0 may be omitted),
//        "RadTan fx fy cx cy k1 k2 p1 p2" (an optional 9th value is k3),
//        "FOV fx fy cx cy omega",
//        "KannalaBrandt fx fy cx cy k1 k2 k3 k4" (alias "EquiDistant"),
//      or DSO's legacy unnamed forms: 5 numbers "fx fy cx cy omega" (FOV; omega 0 means pinhole)
//      or 8 numbers (RadTan).
//   2: "in_width in_height"
//   3: "crop", "full", "none", or an explicit output pinhole "fx fy cx cy 0"
//   4: "out_width out_height"
// Intrinsics (line 1 and an explicit line 3) are relative when cx < 1 and cy < 1, as in DSO:
// fx, cx are then multiplied by the width and fy, cy by the height, and the result is shifted by
// -0.5 to our convention (pixel (0,0) is the centre of the top-left pixel): cx = cx_rel * w - 0.5.
// Otherwise they are absolute pixels already in that convention. Line 1 is relative to the input
// size, line 3 to the output size. FOV with omega 0 becomes Pinhole (the FOV formula divides by
// omega). "none" is accepted only for a model without distortion.
//
// Thread-safety: free functions, reentrant.

#include <string>
#include <string_view>

#include "core/camera_spec.h"
#include "core/error.h"

namespace lumaslam::io {

// `name` is used in error messages ("<name>:3: ...").
Result<CameraSpec> parseCameraFile(std::string_view text, const std::string& name);
Result<CameraSpec> readCameraFile(const std::string& path);

// Writes absolute intrinsics (shortest round-trip decimals). Fails for a spec that the reader
// would misread (parameter count wrong for the model, or absolute cx, cy both < 1).
Result<std::string> formatCameraFile(const CameraSpec& spec);
Result<void> writeCameraFile(const std::string& path, const CameraSpec& spec);

// Number of values in CameraSpec::params for a model (RadTan: 8; a 9th k3 is also accepted).
int cameraParamCount(CameraModelKind kind);

}  // namespace lumaslam::io
