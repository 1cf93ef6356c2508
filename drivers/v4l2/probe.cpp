#include "v4l2/probe.h"

#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <iterator>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <system_error>
#include <unistd.h>

#include <fmt/format.h>

#include "v4l2/ioctl_util.h"
#include "v4l2/pixel_format.h"

namespace lumaslam::drivers::v4l2 {

namespace {

using detail::errText;
using detail::xioctl;

const char* controlType(std::uint32_t t) {
  switch (t) {
    case V4L2_CTRL_TYPE_INTEGER:
      return "int";
    case V4L2_CTRL_TYPE_BOOLEAN:
      return "bool";
    case V4L2_CTRL_TYPE_MENU:
      return "menu";
    case V4L2_CTRL_TYPE_INTEGER_MENU:
      return "intmenu";
    case V4L2_CTRL_TYPE_BUTTON:
      return "button";
    case V4L2_CTRL_TYPE_INTEGER64:
      return "int64";
    case V4L2_CTRL_TYPE_CTRL_CLASS:
      return "class";
    case V4L2_CTRL_TYPE_STRING:
      return "string";
    case V4L2_CTRL_TYPE_BITMASK:
      return "bitmask";
    default:
      return "compound";
  }
}

void describeIntervals(int fd, std::uint32_t code, std::uint32_t w, std::uint32_t h,
                       std::back_insert_iterator<std::string> out) {
  v4l2_frmivalenum iv{};
  iv.pixel_format = code;
  iv.width = w;
  iv.height = h;
  std::string rates;
  for (iv.index = 0; xioctl(fd, VIDIOC_ENUM_FRAMEINTERVALS, &iv) == 0; ++iv.index) {
    if (iv.type == V4L2_FRMIVAL_TYPE_DISCRETE) {
      rates += fmt::format(" {:.3g}", static_cast<double>(iv.discrete.denominator) /
                                          static_cast<double>(iv.discrete.numerator));
    } else {
      rates += fmt::format(" {:.3g}..{:.3g}",
                           static_cast<double>(iv.stepwise.max.denominator) /
                               static_cast<double>(iv.stepwise.max.numerator),
                           static_cast<double>(iv.stepwise.min.denominator) /
                               static_cast<double>(iv.stepwise.min.numerator));
      break;
    }
  }
  fmt::format_to(out, "      {}x{}{}{}\n", w, h, rates.empty() ? "" : " fps:", rates);
}

}  // namespace

Result<std::string> describeDevice(const std::string& device) {
  const int fd = ::open(device.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    return deviceError(fmt::format("{}: cannot open: {}", device, errText(errno)));
  }
  std::string s;
  auto out = std::back_inserter(s);
  v4l2_capability cap{};
  if (xioctl(fd, VIDIOC_QUERYCAP, &cap) < 0) {
    const int err = errno;
    ::close(fd);
    return deviceError(
        fmt::format("{}: not a V4L2 device (VIDIOC_QUERYCAP: {})", device, errText(err)));
  }
  const std::uint32_t caps =
      (cap.capabilities & V4L2_CAP_DEVICE_CAPS) != 0U ? cap.device_caps : cap.capabilities;
  fmt::format_to(out, "device {}\n  driver {}, card '{}', bus {}, version {}.{}.{}\n", device,
                 reinterpret_cast<const char*>(cap.driver), reinterpret_cast<const char*>(cap.card),
                 reinterpret_cast<const char*>(cap.bus_info), (cap.version >> 16U) & 0xFFU,
                 (cap.version >> 8U) & 0xFFU, cap.version & 0xFFU);
  // REQBUFS with count 0 frees nothing on an idle device and reports the queue's capabilities
  // (whether per-frame controls can go through the Request API).
  v4l2_requestbuffers rb{};
  rb.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  rb.memory = V4L2_MEMORY_MMAP;
  const bool rb_ok = (caps & V4L2_CAP_VIDEO_CAPTURE) != 0U && xioctl(fd, VIDIOC_REQBUFS, &rb) == 0;
  fmt::format_to(out, "  capture {}, multi-planar {}, streaming {}, request API {}\n",
                 (caps & V4L2_CAP_VIDEO_CAPTURE) != 0U ? "yes" : "no",
                 (caps & V4L2_CAP_VIDEO_CAPTURE_MPLANE) != 0U ? "yes" : "no",
                 (caps & V4L2_CAP_STREAMING) != 0U ? "yes" : "no",
                 !rb_ok                                                     ? "unknown"
                 : (rb.capabilities & V4L2_BUF_CAP_SUPPORTS_REQUESTS) != 0U ? "yes"
                                                                            : "no");

  s += "  inputs:\n";
  v4l2_input in{};
  for (in.index = 0; xioctl(fd, VIDIOC_ENUMINPUT, &in) == 0; ++in.index) {
    fmt::format_to(out, "    {}: {}\n", in.index, reinterpret_cast<const char*>(in.name));
  }
  int current_input = -1;
  if (xioctl(fd, VIDIOC_G_INPUT, &current_input) == 0) {
    fmt::format_to(out, "    current: {}\n", current_input);
  }

  s += "  formats (* = lumaslam takes it):\n";
  v4l2_fmtdesc d{};
  d.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  for (d.index = 0; xioctl(fd, VIDIOC_ENUM_FMT, &d) == 0; ++d.index) {
    fmt::format_to(out, "    {} {} '{}'\n", fromFourcc(d.pixelformat) ? "*" : " ",
                   fourccString(d.pixelformat), reinterpret_cast<const char*>(d.description));
    v4l2_frmsizeenum fs{};
    fs.pixel_format = d.pixelformat;
    for (fs.index = 0; xioctl(fd, VIDIOC_ENUM_FRAMESIZES, &fs) == 0; ++fs.index) {
      if (fs.type == V4L2_FRMSIZE_TYPE_DISCRETE) {
        describeIntervals(fd, d.pixelformat, fs.discrete.width, fs.discrete.height, out);
      } else {
        fmt::format_to(out, "      {}x{} .. {}x{} step {}x{}\n", fs.stepwise.min_width,
                       fs.stepwise.min_height, fs.stepwise.max_width, fs.stepwise.max_height,
                       fs.stepwise.step_width, fs.stepwise.step_height);
        break;
      }
    }
  }

  s += "  controls:\n";
  v4l2_queryctrl q{};
  q.id = V4L2_CTRL_FLAG_NEXT_CTRL;
  while (xioctl(fd, VIDIOC_QUERYCTRL, &q) == 0) {
    if (q.type != V4L2_CTRL_TYPE_CTRL_CLASS && (q.flags & V4L2_CTRL_FLAG_DISABLED) == 0U) {
      std::string current = "-";
      if (q.type == V4L2_CTRL_TYPE_INTEGER || q.type == V4L2_CTRL_TYPE_BOOLEAN ||
          q.type == V4L2_CTRL_TYPE_MENU || q.type == V4L2_CTRL_TYPE_INTEGER_MENU) {
        v4l2_control c{q.id, 0};
        if (xioctl(fd, VIDIOC_G_CTRL, &c) == 0) {
          current = std::to_string(c.value);
        }
      }
      fmt::format_to(out, "    0x{:08x} {:<36} {:<7} min {} max {} step {} default {} value {}{}\n",
                     q.id, reinterpret_cast<const char*>(q.name), controlType(q.type), q.minimum,
                     q.maximum, q.step, q.default_value, current,
                     (q.flags & V4L2_CTRL_FLAG_INACTIVE) != 0U ? " (inactive)" : "");
    }
    q.id |= V4L2_CTRL_FLAG_NEXT_CTRL;
  }
  ::close(fd);
  return s;
}

Result<std::pair<int, int>> currentSize(const std::string& device) {
  const int fd = ::open(device.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    return deviceError(fmt::format("{}: cannot open: {}", device, errText(errno)));
  }
  v4l2_format f{};
  f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  const int r = xioctl(fd, VIDIOC_G_FMT, &f);
  const int err = errno;
  ::close(fd);
  if (r < 0) {
    return deviceError(fmt::format("{}: VIDIOC_G_FMT: {}", device, errText(err)));
  }
  return std::make_pair(static_cast<int>(f.fmt.pix.width), static_cast<int>(f.fmt.pix.height));
}

}  // namespace lumaslam::drivers::v4l2
