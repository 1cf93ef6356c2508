#pragma once
// Small helpers the V4L2 files share (internal to drivers/v4l2).
//
// Thread-safety: reentrant.

#include <cerrno>
#include <sys/ioctl.h>

#include "common/errno_text.h"

namespace lumaslam::drivers::v4l2::detail {

// An ioctl that retries when a signal interrupts it.
inline int xioctl(int fd, unsigned long request, void* arg) {
  int r = 0;
  do {
    r = ::ioctl(fd, request, arg);
  } while (r < 0 && errno == EINTR);
  return r;
}

using drivers::errText;

}  // namespace lumaslam::drivers::v4l2::detail
