#pragma once
// What a V4L2 device offers, as text for `lumaslam probe` (docs/CAMERAS.md): capabilities,
// inputs, every pixel format with its frame sizes and intervals (which of them lumaslam takes),
// and every control with its range, default and current value.
//
// Thread-safety: reentrant (opens its own file descriptor).

#include <string>
#include <utility>

#include "core/error.h"

namespace lumaslam::drivers::v4l2 {

Result<std::string> describeDevice(const std::string& device);

// The device's current capture size (VIDIOC_G_FMT), for a probe that was given none.
Result<std::pair<int, int>> currentSize(const std::string& device);

}  // namespace lumaslam::drivers::v4l2
