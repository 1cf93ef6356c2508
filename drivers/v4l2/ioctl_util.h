#pragma once
// Small helpers the V4L2 files share (internal to drivers/v4l2).
//
// Thread-safety: reentrant.

#include <cerrno>
#include <string>
#include <sys/ioctl.h>
#include <system_error>

namespace lumaslam::drivers::v4l2::detail {

// An ioctl that retries when a signal interrupts it.
inline int xioctl(int fd, unsigned long request, void* arg) {
  int r = 0;
  do {
    r = ::ioctl(fd, request, arg);
  } while (r < 0 && errno == EINTR);
  return r;
}

// The text of an errno value (strerror is not thread-safe; the generic category gives the same
// text and is).
inline std::string errText(int err) {
  return std::generic_category().message(err);
}

}  // namespace lumaslam::drivers::v4l2::detail
