#pragma once
// Parses the --source argument of DESIGN.md §8: dataset:PATH, v4l2:/dev/videoN, libcamera:ID.
//
// Thread-safety: reentrant.

#include <string>

#include "core/error.h"

namespace lumaslam::app {

struct SourceSpec {
  enum class Kind { Dataset, V4l2, Libcamera } kind = Kind::Dataset;
  std::string location;  // dataset path, device node or camera id
};

Result<SourceSpec> parseSourceSpec(const std::string& text);

}  // namespace lumaslam::app
