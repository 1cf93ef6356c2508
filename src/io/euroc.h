#pragma once
// EuRoC ASL camera folder (mav0/cam0):
//   data.csv     "#timestamp [ns],filename" header, then "t_ns,name.png" per frame; timestamps
//                strictly increase. Exposure is not recorded (exposure_known = false).
//   data/        the images named in data.csv; every one must exist when the dataset is opened.
//   sensor.yaml  resolution, intrinsics [fu, fv, cu, cv] (pixel-centre convention already),
//                camera_model pinhole, distortion_model radial-tangential (4 or 5 coefficients,
//                OpenCV order k1 k2 p1 p2 [k3]) or equidistant (4) or none. A distorted camera
//                gets RectifyMode::Crop, an undistorted one RectifyMode::None; output size =
//                input size. Its "%YAML:1.0" first line (OpenCV's dialect, which yaml-cpp
//                rejects) is blanked before parsing, keeping line numbers.
//
// Thread-safety: see Dataset (thread-bound).

#include <memory>
#include <string>
#include <string_view>

#include "core/camera_spec.h"
#include "core/error.h"
#include "io/dataset.h"

namespace lumaslam::io {

// `name` is used in error messages.
Result<CameraSpec> parseEurocSensorYaml(std::string_view text, const std::string& name);
Result<CameraSpec> readEurocSensorYaml(const std::string& path);

// cam_dir: the folder holding data.csv, sensor.yaml and data/ (e.g. .../mav0/cam0).
Result<std::unique_ptr<Dataset>> openEurocCamera(const std::string& cam_dir);

}  // namespace lumaslam::io
