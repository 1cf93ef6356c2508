#pragma once
// The text of an errno value, for the drivers' one-line error messages (V4L2, GPIO).
//
// Thread-safety: reentrant (strerror is not; the generic category gives the same text and is).

#include <string>
#include <system_error>

namespace lumaslam::drivers {

inline std::string errText(int err) {
  return std::generic_category().message(err);
}

}  // namespace lumaslam::drivers
