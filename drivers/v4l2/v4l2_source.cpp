#include "v4l2/v4l2_source.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>
#include <dirent.h>
#include <fcntl.h>
#include <linux/media.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <system_error>
#include <unistd.h>
#include <utility>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "pipeline/clock.h"
#include "pipeline/frame.h"
#include "v4l2/ioctl_util.h"

namespace lumaslam::drivers::v4l2 {

namespace {

using detail::errText;
using detail::xioctl;

constexpr std::int64_t kNsPerMs = 1'000'000;

using pipeline::monotonicNs;

void sleepNs(std::int64_t ns) {
  if (ns <= 0) {
    return;
  }
  timespec ts{static_cast<time_t>(ns / 1'000'000'000), static_cast<long>(ns % 1'000'000'000)};
  while (nanosleep(&ts, &ts) != 0 && errno == EINTR) {
  }
}

bool isDeviceGone(int err) {
  return err == ENODEV || err == ENXIO;
}

// A control exists and is usable (not disabled, not inactive in a way that makes it unreadable).
bool hasControl(int fd, std::uint32_t id) {
  v4l2_queryctrl q{};
  q.id = id;
  return xioctl(fd, VIDIOC_QUERYCTRL, &q) == 0 && (q.flags & V4L2_CTRL_FLAG_DISABLED) == 0U;
}

}  // namespace

V4l2Source::V4l2Source(V4l2Config config)
    : config_(std::move(config)), recovery_([this] {
        RecoveryConfig r = config_.recovery;
        r.max_attempts = config_.max_reopen_attempts;
        return r;
      }()) {}

V4l2Source::~V4l2Source() {
  closeDevice();
}

Result<std::unique_ptr<V4l2Source>> V4l2Source::open(const V4l2Config& config) {
  if (config.device.empty()) {
    return usageError("v4l2: no device given (v4l2:/dev/videoN)");
  }
  if (config.width <= 0 || config.height <= 0) {
    return usageError(fmt::format("{}: v4l2.width/height must be positive (got {}x{})",
                                  config.device, config.width, config.height));
  }
  if (config.buffers < 2 || config.buffers > kMaxBuffers) {
    return usageError(fmt::format("{}: v4l2.buffers must be 2..{} (got {})", config.device,
                                  kMaxBuffers, config.buffers));
  }
  if (config.pixel_format != "auto" && !parsePixelFormat(config.pixel_format)) {
    return usageError(
        fmt::format("{}: v4l2.pixel_format '{}' is not one of auto, GREY, Y10, Y12, Y16, YUYV",
                    config.device, config.pixel_format));
  }
  if (config.exposure_mode != "leave" && config.exposure_mode != "auto" &&
      config.exposure_mode != "manual") {
    return usageError(fmt::format("{}: v4l2.exposure '{}' is not one of leave, auto, manual",
                                  config.device, config.exposure_mode));
  }
  if (config.exposure_mode == "manual" && !(config.exposure_us > 0.0)) {
    return usageError(fmt::format("{}: v4l2.exposure manual needs exposure_us > 0", config.device));
  }
  if (config.controls != "read" && config.controls != "request") {
    return usageError(fmt::format("{}: v4l2.controls '{}' is not one of read, request",
                                  config.device, config.controls));
  }
  if (config.timeout_ms <= 0 || config.poll_slice_ms <= 0 || config.timeouts_before_reopen <= 0) {
    return usageError(fmt::format(
        "{}: v4l2.timeout_ms, poll_slice_ms and timeouts_before_reopen must be positive",
        config.device));
  }
  std::unique_ptr<V4l2Source> src(new V4l2Source(config));
  if (Result<void> r = src->openDevice(); !r) {
    return tl::unexpected(r.error());
  }
  if (Result<void> r = src->applyControlsChecked(); !r) {
    return tl::unexpected(r.error());
  }
  return src;
}

Result<void> V4l2Source::openDevice() {
  const std::string& dev = config_.device;
  fd_ = ::open(dev.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) {
    return deviceError(fmt::format("{}: cannot open: {}", dev, errText(errno)));
  }
  auto fail = [&](std::string what) -> Result<void> {
    closeDevice();
    return deviceError(fmt::format("{}: {}", dev, what));
  };

  v4l2_capability cap{};
  if (xioctl(fd_, VIDIOC_QUERYCAP, &cap) < 0) {
    return fail(fmt::format("not a V4L2 device (VIDIOC_QUERYCAP: {})", errText(errno)));
  }
  const std::uint32_t caps =
      (cap.capabilities & V4L2_CAP_DEVICE_CAPS) != 0U ? cap.device_caps : cap.capabilities;
  if ((caps & V4L2_CAP_VIDEO_CAPTURE) == 0U) {
    return fail((caps & V4L2_CAP_VIDEO_CAPTURE_MPLANE) != 0U
                    ? "multi-planar capture only: not supported (single-planar grey/YUYV needed)"
                    : "not a video capture device");
  }
  if ((caps & V4L2_CAP_STREAMING) == 0U) {
    return fail("no streaming I/O (read() devices are not supported)");
  }

  if (config_.input >= 0) {
    int input = config_.input;
    if (xioctl(fd_, VIDIOC_S_INPUT, &input) < 0) {
      return fail(fmt::format("cannot select input {}: {}", config_.input, errText(errno)));
    }
  }

  // The formats the device offers, then the one to use.
  std::array<std::uint32_t, 64> offered{};
  int num_offered = 0;
  for (std::uint32_t i = 0; num_offered < static_cast<int>(offered.size()); ++i) {
    v4l2_fmtdesc d{};
    d.index = i;
    d.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(fd_, VIDIOC_ENUM_FMT, &d) < 0) {
      break;
    }
    offered[static_cast<std::size_t>(num_offered++)] = d.pixelformat;
  }
  auto is_offered = [&](PixelFormat f) {
    return std::find(offered.begin(), offered.begin() + num_offered, fourcc(f)) !=
           offered.begin() + num_offered;
  };
  auto offered_list = [&] {
    std::string s;
    for (int i = 0; i < num_offered; ++i) {
      s += (i != 0 ? "," : "") + fourccString(offered[static_cast<std::size_t>(i)]);
    }
    return s.empty() ? std::string("none") : s;
  };
  std::optional<PixelFormat> chosen;
  if (config_.pixel_format == "auto") {
    for (PixelFormat f : kAutoOrder) {
      if (is_offered(f)) {
        chosen = f;
        break;
      }
    }
    if (!chosen) {
      return fail(
          fmt::format("offers no format lumaslam takes (GREY, Y10, Y12, Y16, YUYV); it "
                      "offers {}",
                      offered_list()));
    }
  } else {
    chosen = parsePixelFormat(config_.pixel_format);
    if (!is_offered(*chosen)) {
      return fail(
          fmt::format("does not offer {} (it offers {})", toString(*chosen), offered_list()));
    }
  }

  v4l2_format fmt{};
  fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  fmt.fmt.pix.width = static_cast<std::uint32_t>(config_.width);
  fmt.fmt.pix.height = static_cast<std::uint32_t>(config_.height);
  fmt.fmt.pix.pixelformat = fourcc(*chosen);
  fmt.fmt.pix.field = V4L2_FIELD_NONE;
  if (xioctl(fd_, VIDIOC_S_FMT, &fmt) < 0) {
    return fail(fmt::format("VIDIOC_S_FMT {} {}x{}: {}", toString(*chosen), config_.width,
                            config_.height, errText(errno)));
  }
  if (fmt.fmt.pix.pixelformat != fourcc(*chosen) ||
      fmt.fmt.pix.width != static_cast<std::uint32_t>(config_.width) ||
      fmt.fmt.pix.height != static_cast<std::uint32_t>(config_.height)) {
    return fail(
        fmt::format("asked for {} {}x{}, the device gives {} {}x{} (set v4l2.width/"
                    "height to a size it supports: lumaslam probe lists them)",
                    toString(*chosen), config_.width, config_.height,
                    fourccString(fmt.fmt.pix.pixelformat), fmt.fmt.pix.width, fmt.fmt.pix.height));
  }
  if (fmt.fmt.pix.field != V4L2_FIELD_NONE && fmt.fmt.pix.field != V4L2_FIELD_ANY) {
    return fail(
        fmt::format("gives interlaced frames (field {}): not supported", fmt.fmt.pix.field));
  }
  const auto min_line = static_cast<std::uint32_t>(config_.width * bytesPerPixel(*chosen));
  const std::uint32_t bpl = std::max(fmt.fmt.pix.bytesperline, min_line);
  if (first_open_done_ && (*chosen != negotiated_.format || bpl != negotiated_.bytes_per_line)) {
    return fail(fmt::format("reopened with {} (stride {}) instead of {} (stride {})",
                            toString(*chosen), bpl, toString(negotiated_.format),
                            negotiated_.bytes_per_line));
  }

  // Frame rate, where the driver takes one.
  double fps = 0.0;
  v4l2_streamparm parm{};
  parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (xioctl(fd_, VIDIOC_G_PARM, &parm) == 0) {
    if (config_.fps > 0.0 && (parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME) != 0U) {
      parm.parm.capture.timeperframe.numerator = 1000;
      parm.parm.capture.timeperframe.denominator =
          static_cast<std::uint32_t>(std::lround(config_.fps * 1000.0));
      if (xioctl(fd_, VIDIOC_S_PARM, &parm) < 0) {
        return fail(fmt::format("cannot set {} fps: {}", config_.fps, errText(errno)));
      }
    }
    const v4l2_fract t = parm.parm.capture.timeperframe;
    if (t.numerator != 0U && t.denominator != 0U) {
      fps = static_cast<double>(t.denominator) / static_cast<double>(t.numerator);
    }
  }

  // Exposure and gain controls (looked up once: the per-frame read-back only calls G_CTRL).
  exposure_cid_ = 0;
  exposure_scale_us_ = 0.0;
  std::string exposure_name;
  if (hasControl(fd_, V4L2_CID_EXPOSURE_ABSOLUTE)) {
    exposure_cid_ = V4L2_CID_EXPOSURE_ABSOLUTE;
    exposure_scale_us_ = 100.0;  // V4L2 defines its unit as 100 µs
    exposure_name = "exposure_absolute";
  } else if (hasControl(fd_, V4L2_CID_EXPOSURE)) {
    exposure_cid_ = V4L2_CID_EXPOSURE;
    exposure_scale_us_ = config_.exposure_unit_us;  // driver units: known only if configured
    exposure_name = "exposure";
  }
  gain_cid_ = 0;
  std::string gain_name;
  if (hasControl(fd_, V4L2_CID_ANALOGUE_GAIN)) {
    gain_cid_ = V4L2_CID_ANALOGUE_GAIN;
    gain_name = "analogue_gain";
  } else if (hasControl(fd_, V4L2_CID_GAIN)) {
    gain_cid_ = V4L2_CID_GAIN;
    gain_name = "gain";
  }

  // Buffers.
  v4l2_requestbuffers req{};
  req.count = static_cast<std::uint32_t>(config_.buffers);
  req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  req.memory = V4L2_MEMORY_MMAP;
  if (xioctl(fd_, VIDIOC_REQBUFS, &req) < 0) {
    return fail(fmt::format("VIDIOC_REQBUFS {} mmap buffers: {}", config_.buffers, errText(errno)));
  }
  if (req.count < 2U || req.count > static_cast<std::uint32_t>(kMaxBuffers)) {
    return fail(fmt::format("the driver gave {} buffers (2..{} needed)", req.count, kMaxBuffers));
  }
  num_buffers_ = 0;
  for (std::uint32_t i = 0; i < req.count; ++i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    if (xioctl(fd_, VIDIOC_QUERYBUF, &b) < 0) {
      return fail(fmt::format("VIDIOC_QUERYBUF {}: {}", i, errText(errno)));
    }
    void* p = ::mmap(nullptr, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, b.m.offset);
    if (p == MAP_FAILED) {
      return fail(fmt::format("mmap buffer {} ({} bytes): {}", i, b.length, errText(errno)));
    }
    buffers_[i] = Buffer{p, b.length};
    num_buffers_ = static_cast<int>(i) + 1;
  }

  if (config_.controls == "request") {
    if (Result<void> r = openRequests(req.capabilities); !r) {
      return fail(r.error().message);
    }
  }

  if (!first_open_done_) {
    negotiated_.driver = reinterpret_cast<const char*>(cap.driver);
    negotiated_.card = reinterpret_cast<const char*>(cap.card);
    negotiated_.bus = reinterpret_cast<const char*>(cap.bus_info);
    negotiated_.format = *chosen;
    negotiated_.width = config_.width;
    negotiated_.height = config_.height;
    negotiated_.bytes_per_line = bpl;
    negotiated_.size_image = fmt.fmt.pix.sizeimage;
    negotiated_.fps = fps;
    negotiated_.buffers = num_buffers_;
    negotiated_.exposure_control = exposure_name;
    negotiated_.gain_control = gain_name;
    first_open_done_ = true;
  }
  setState(DeviceState::Configured);
  return ok();
}

Result<void> V4l2Source::applyControlsChecked() {
  const std::string& dev = config_.device;
  auto set = [&](std::uint32_t id, std::int32_t v, const char* what) -> Result<void> {
    v4l2_control c{id, v};
    if (xioctl(fd_, VIDIOC_S_CTRL, &c) < 0) {
      return deviceError(fmt::format("{}: cannot set {} to {}: {}", dev, what, v, errText(errno)));
    }
    return ok();
  };
  if (config_.exposure_mode == "auto") {
    if (hasControl(fd_, V4L2_CID_EXPOSURE_AUTO)) {
      if (!set(V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_APERTURE_PRIORITY, "exposure_auto")) {
        if (Result<void> r = set(V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_AUTO, "exposure_auto"); !r) {
          return r;
        }
      }
    } else {
      spdlog::warn("{}: v4l2.exposure auto: the device has no exposure_auto control; left as is",
                   dev);
    }
  } else if (config_.exposure_mode == "manual") {
    if (exposure_cid_ == 0 || exposure_scale_us_ <= 0.0) {
      return deviceError(
          fmt::format("{}: v4l2.exposure manual: {}", dev,
                      exposure_cid_ == 0
                          ? "the device has no exposure control"
                          : "its exposure control is in driver units: set v4l2.exposure_unit_us"));
    }
    if (hasControl(fd_, V4L2_CID_EXPOSURE_AUTO)) {
      if (Result<void> r = set(V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL, "exposure_auto"); !r) {
        return r;
      }
    }
    const auto units =
        static_cast<std::int32_t>(std::lround(config_.exposure_us / exposure_scale_us_));
    if (Result<void> r = set(exposure_cid_, std::max(units, 1), "exposure"); !r) {
      return r;
    }
  }
  if (config_.gain >= 0.0) {
    if (gain_cid_ == 0) {
      return deviceError(fmt::format("{}: v4l2.gain set but the device has no gain control", dev));
    }
    if (hasControl(fd_, V4L2_CID_AUTOGAIN)) {
      if (Result<void> r = set(V4L2_CID_AUTOGAIN, 0, "autogain"); !r) {
        return r;
      }
    }
    if (Result<void> r =
            set(gain_cid_, static_cast<std::int32_t>(std::lround(config_.gain)), "gain");
        !r) {
      return r;
    }
  }
  return ok();
}

Result<void> V4l2Source::startStreaming() {
  for (int i = 0; i < num_buffers_; ++i) {
    if (const int err = queueBuffer(static_cast<std::uint32_t>(i), true); err != 0) {
      return deviceError(fmt::format("{}: queueing buffer {}{}: {}", config_.device, i,
                                     num_requests_ > 0 ? " with its request" : "", errText(err)));
    }
  }
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (xioctl(fd_, VIDIOC_STREAMON, &type) < 0) {
    return deviceError(fmt::format("{}: VIDIOC_STREAMON: {}", config_.device, errText(errno)));
  }
  streaming_ = true;
  last_frame_ns_ = monotonicNs();
  timeouts_in_row_ = 0;
  setState(DeviceState::Streaming);
  return ok();
}

Result<void> V4l2Source::start() {
  if (fd_ < 0) {
    return deviceError(fmt::format("{}: not open", config_.device));
  }
  if (streaming_) {
    return ok();
  }
  if (Result<void> r = startStreaming(); !r) {
    closeDevice();
    return r;
  }
  recovery_.streaming();
  spdlog::info("{}: streaming {} {}x{} (stride {}), {} buffers, {} fps, exposure {}, gain {}",
               config_.device, toString(negotiated_.format), negotiated_.width, negotiated_.height,
               negotiated_.bytes_per_line, negotiated_.buffers,
               negotiated_.fps > 0.0 ? fmt::format("{:.2f}", negotiated_.fps) : "unknown",
               negotiated_.exposure_control.empty() ? "unknown" : negotiated_.exposure_control,
               negotiated_.gain_control.empty() ? "unknown" : negotiated_.gain_control);
  return ok();
}

void V4l2Source::closeDevice() {
  if (fd_ >= 0 && streaming_) {
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    xioctl(fd_, VIDIOC_STREAMOFF, &type);
  }
  streaming_ = false;
  for (int i = 0; i < num_buffers_; ++i) {
    Buffer& b = buffers_[static_cast<std::size_t>(i)];
    if (b.data != nullptr) {
      ::munmap(b.data, b.length);
    }
    b = Buffer{};
  }
  num_buffers_ = 0;
  for (int i = 0; i < num_requests_; ++i) {
    ::close(request_fds_[static_cast<std::size_t>(i)]);
  }
  num_requests_ = 0;
  if (media_fd_ >= 0) {
    ::close(media_fd_);
    media_fd_ = -1;
  }
  if (fd_ >= 0) {
    ::close(fd_);
    fd_ = -1;
  }
}

Result<void> V4l2Source::openRequests(std::uint32_t queue_caps) {
  if ((queue_caps & V4L2_BUF_CAP_SUPPORTS_REQUESTS) == 0U) {
    return deviceError(
        "v4l2.controls request: the device does not support the Request API "
        "(use controls: read)");
  }
  std::string media = config_.media_device;
  if (media.empty()) {
    // The media device of this video node (through a /dev/v4l/by-id link too):
    // /sys/class/video4linux/videoN/device/mediaM.
    std::string name = config_.device.substr(config_.device.find_last_of('/') + 1);
    std::array<char, 4096> real{};
    if (::realpath(config_.device.c_str(), real.data()) != nullptr) {
      const std::string r(real.data());
      name = r.substr(r.find_last_of('/') + 1);
    }
    const std::string dir = "/sys/class/video4linux/" + name + "/device";
    if (DIR* d = ::opendir(dir.c_str()); d != nullptr) {
      while (const dirent* e = ::readdir(d)) {  // NOLINT(concurrency-mt-unsafe): own DIR*
        if (std::strncmp(e->d_name, "media", 5) == 0) {
          media = std::string("/dev/") + e->d_name;
          break;
        }
      }
      ::closedir(d);
    }
    if (media.empty()) {
      return deviceError(
          fmt::format("v4l2.controls request: no media device found in {} (set "
                      "v4l2.media_device)",
                      dir));
    }
  }
  media_fd_ = ::open(media.c_str(), O_RDWR | O_CLOEXEC);
  if (media_fd_ < 0) {
    return deviceError(
        fmt::format("v4l2.controls request: cannot open {}: {}", media, errText(errno)));
  }
  for (int i = 0; i < num_buffers_; ++i) {
    int rfd = -1;
    if (xioctl(media_fd_, MEDIA_IOC_REQUEST_ALLOC, &rfd) < 0) {
      return deviceError(fmt::format("{}: MEDIA_IOC_REQUEST_ALLOC: {}", media, errText(errno)));
    }
    request_fds_[static_cast<std::size_t>(i)] = rfd;
    num_requests_ = i + 1;
  }
  media_path_ = media;
  return ok();
}

bool V4l2Source::controlsExposure() const {
  return num_requests_ > 0 && exposure_cid_ != 0 && exposure_scale_us_ > 0.0 &&
         config_.exposure_mode != "auto";
}

void V4l2Source::setNextControls(double exposure_us, double gain) {
  next_exposure_us_ = exposure_us;
  next_gain_ = gain;
}

int V4l2Source::queueBuffer(std::uint32_t index, bool fresh_request) {
  v4l2_buffer b{};
  b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  b.memory = V4L2_MEMORY_MMAP;
  b.index = index;
  int rfd = -1;
  if (num_requests_ > 0) {
    rfd = request_fds_[index];
    if (!fresh_request && xioctl(rfd, MEDIA_REQUEST_IOC_REINIT, nullptr) < 0) {
      return errno;
    }
    // This frame's controls travel with its buffer: applied by the driver to exactly this frame.
    std::array<v4l2_ext_control, 2> c{};
    std::uint32_t n = 0;
    if (next_exposure_us_ > 0.0 && exposure_cid_ != 0 && exposure_scale_us_ > 0.0) {
      c[n].id = exposure_cid_;
      c[n].value = std::max(
          1, static_cast<std::int32_t>(std::lround(next_exposure_us_ / exposure_scale_us_)));
      ++n;
    }
    if (next_gain_ >= 0.0 && gain_cid_ != 0) {
      c[n].id = gain_cid_;
      c[n].value = static_cast<std::int32_t>(std::lround(next_gain_ / config_.gain_scale));
      ++n;
    }
    if (n > 0) {
      v4l2_ext_controls ec{};
      ec.which = V4L2_CTRL_WHICH_REQUEST_VAL;
      ec.count = n;
      ec.request_fd = rfd;
      ec.controls = c.data();
      if (xioctl(fd_, VIDIOC_S_EXT_CTRLS, &ec) < 0) {
        ++stats_.request_errors;  // the frame still comes, with the controls as they were
      }
    }
    b.flags |= V4L2_BUF_FLAG_REQUEST_FD;
    b.request_fd = rfd;
  }
  if (xioctl(fd_, VIDIOC_QBUF, &b) < 0) {
    return errno;
  }
  if (rfd >= 0 && xioctl(rfd, MEDIA_REQUEST_IOC_QUEUE, nullptr) < 0) {
    return errno;
  }
  return 0;
}

bool V4l2Source::readControlsFromRequest(std::uint32_t index, pipeline::FrameMeta& m) {
  std::array<v4l2_ext_control, 2> c{};
  std::uint32_t n = 0;
  int exp_i = -1;
  int gain_i = -1;
  if (exposure_cid_ != 0 && exposure_scale_us_ > 0.0) {
    exp_i = static_cast<int>(n);
    c[n++].id = exposure_cid_;
  }
  if (gain_cid_ != 0) {
    gain_i = static_cast<int>(n);
    c[n++].id = gain_cid_;
  }
  m.flags |= pipeline::FlagExposureUnknown | pipeline::FlagGainUnknown;
  m.exposure_us = 0.0F;
  m.analogue_gain = 1.0F;
  if (n == 0) {
    return true;
  }
  v4l2_ext_controls ec{};
  ec.which = V4L2_CTRL_WHICH_REQUEST_VAL;
  ec.count = n;
  ec.request_fd = request_fds_[index];
  ec.controls = c.data();
  if (xioctl(fd_, VIDIOC_G_EXT_CTRLS, &ec) < 0) {
    return false;
  }
  if (exp_i >= 0) {
    m.exposure_us =
        static_cast<float>(c[static_cast<std::size_t>(exp_i)].value * exposure_scale_us_);
    m.flags &= ~static_cast<std::uint32_t>(pipeline::FlagExposureUnknown);
  }
  if (gain_i >= 0) {
    m.analogue_gain =
        static_cast<float>(c[static_cast<std::size_t>(gain_i)].value * config_.gain_scale);
    m.flags &= ~static_cast<std::uint32_t>(pipeline::FlagGainUnknown);
  }
  return true;
}

void V4l2Source::stop() {
  closeDevice();
  if (state() != DeviceState::Failed) {
    setState(DeviceState::Closed);
  }
}

void V4l2Source::setState(DeviceState s) {
  state_.store(s, std::memory_order_relaxed);
}

void V4l2Source::fault(const char* what, int err) {
  closeDevice();
  const std::int64_t now = monotonicNs();
  if (recovery_.fault(now)) {
    spdlog::warn("{}: {}{}{}; reopening (backoff from {} ms)", config_.device, what,
                 err != 0 ? ": " : "", err != 0 ? errText(err) : "",
                 config_.recovery.backoff_initial_ns / kNsPerMs);
  }
  setState(recovery_.state());
  sequence_.resync();
}

bool V4l2Source::tryRecover() {
  Result<void> r = openDevice();
  if (r) {
    r = applyControlsChecked();
  }
  if (r) {
    r = startStreaming();
  }
  if (!r) {
    closeDevice();
    recovery_.attemptFailed(monotonicNs());
    setState(recovery_.state());
    if (recovery_.state() == DeviceState::Failed) {
      spdlog::error("{}: giving up after {} reopen attempts: {}", config_.device,
                    config_.max_reopen_attempts, r.error().message);
    } else {
      spdlog::debug("{}: reopen failed: {}", config_.device, r.error().message);
    }
    return false;
  }
  recovery_.attemptSucceeded();
  setState(DeviceState::Streaming);
  spdlog::info("{}: streaming again (episode {}, {} attempts so far)", config_.device,
               recovery_.counters().episodes, recovery_.counters().attempts);
  return true;
}

void V4l2Source::readControls(pipeline::FrameMeta& m) const {
  m.flags |= pipeline::FlagExposureUnknown | pipeline::FlagGainUnknown;
  m.exposure_us = 0.0F;
  m.analogue_gain = 1.0F;
  if (exposure_cid_ != 0 && exposure_scale_us_ > 0.0) {
    v4l2_control c{exposure_cid_, 0};
    if (xioctl(fd_, VIDIOC_G_CTRL, &c) == 0) {
      m.exposure_us = static_cast<float>(c.value * exposure_scale_us_);
      m.flags &= ~static_cast<std::uint32_t>(pipeline::FlagExposureUnknown);
    }
  }
  if (gain_cid_ != 0) {
    v4l2_control c{gain_cid_, 0};
    if (xioctl(fd_, VIDIOC_G_CTRL, &c) == 0) {
      m.analogue_gain = static_cast<float>(c.value * config_.gain_scale);
      m.flags &= ~static_cast<std::uint32_t>(pipeline::FlagGainUnknown);
    }
  }
}

Result<pipeline::SourceStatus> V4l2Source::next(pipeline::FrameSlot& slot) {
  using pipeline::SourceStatus;
  const std::int64_t slice_ns = static_cast<std::int64_t>(config_.poll_slice_ms) * kNsPerMs;
  if (recovery_.state() == DeviceState::Failed) {
    return SourceStatus::EndOfStream;
  }
  if (!streaming_) {
    const std::int64_t now = monotonicNs();
    if (recovery_.state() != DeviceState::Recovering) {
      return deviceError(fmt::format("{}: next() before start()", config_.device));
    }
    if (!recovery_.attemptDue(now) || !tryRecover()) {
      if (recovery_.state() == DeviceState::Failed) {
        return SourceStatus::EndOfStream;
      }
      sleepNs(std::min(slice_ns, recovery_.nextAttemptNs() - monotonicNs()));
      return SourceStatus::NoFrame;
    }
  }

  pollfd p{fd_, POLLIN, 0};
  const int pr = ::poll(&p, 1, config_.poll_slice_ms);
  if (pr < 0) {
    if (errno == EINTR) {
      return SourceStatus::NoFrame;
    }
    ++stats_.io_errors;
    fault("poll failed", errno);
    return SourceStatus::NoFrame;
  }
  if (pr == 0) {
    const std::int64_t now = monotonicNs();
    if (now - last_frame_ns_ >= static_cast<std::int64_t>(config_.timeout_ms) * kNsPerMs) {
      ++stats_.timeouts;
      last_frame_ns_ = now;  // the next timeout is a full timeout_ms later
      if (++timeouts_in_row_ >= config_.timeouts_before_reopen) {
        fault("no frame within the timeout budget", 0);
      }
    }
    return SourceStatus::NoFrame;
  }
  if ((p.revents & (POLLERR | POLLHUP | POLLNVAL)) != 0 && (p.revents & POLLIN) == 0) {
    // vb2 reports POLLERR for a queue that stopped or a device that was unregistered; DQBUF
    // says which (ENODEV for the latter).
    v4l2_buffer probe{};
    probe.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    probe.memory = V4L2_MEMORY_MMAP;
    const int err = xioctl(fd_, VIDIOC_DQBUF, &probe) < 0 ? errno : 0;
    if (isDeviceGone(err) || (p.revents & (POLLHUP | POLLNVAL)) != 0) {
      ++stats_.device_lost;
      fault("device gone", err);
    } else {
      ++stats_.io_errors;
      fault("device error (POLLERR)", err);
    }
    return SourceStatus::NoFrame;
  }

  v4l2_buffer b{};
  b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  b.memory = V4L2_MEMORY_MMAP;
  if (xioctl(fd_, VIDIOC_DQBUF, &b) < 0) {
    const int err = errno;
    if (err == EAGAIN) {
      return SourceStatus::NoFrame;
    }
    if (isDeviceGone(err)) {
      ++stats_.device_lost;
      fault("device gone", err);
    } else {
      ++stats_.io_errors;
      fault("VIDIOC_DQBUF failed", err);
    }
    return SourceStatus::NoFrame;
  }
  const std::int64_t t_dq = monotonicNs();
  last_frame_ns_ = t_dq;
  timeouts_in_row_ = 0;

  auto requeue = [&]() -> bool {
    if (const int err = queueBuffer(b.index, false); err != 0) {
      if (isDeviceGone(err)) {
        ++stats_.device_lost;
      } else {
        ++stats_.io_errors;
      }
      fault("VIDIOC_QBUF failed", err);
      return false;
    }
    return true;
  };

  if ((b.flags & V4L2_BUF_FLAG_ERROR) != 0U ||
      b.index >= static_cast<std::uint32_t>(num_buffers_)) {
    ++stats_.buffer_errors;
    requeue();
    return SourceStatus::NoFrame;
  }
  const Buffer& buf = buffers_[b.index];
  const std::size_t used =
      b.bytesused != 0U ? std::min<std::size_t>(b.bytesused, buf.length) : buf.length;
  if (!toGrey8(negotiated_.format, static_cast<const std::uint8_t*>(buf.data), used,
               negotiated_.bytes_per_line, slot.raw.view())) {
    ++stats_.short_buffers;
    requeue();
    return SourceStatus::NoFrame;
  }

  pipeline::FrameMeta& m = slot.meta;
  m.flags = pipeline::FlagNone;
  m.t_trigger_ns = -1;
  if ((b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC) {
    m.t_sensor_ns = static_cast<std::int64_t>(b.timestamp.tv_sec) * 1'000'000'000 +
                    static_cast<std::int64_t>(b.timestamp.tv_usec) * 1000;
    negotiated_.monotonic_timestamps = true;
  } else {
    m.t_sensor_ns = t_dq;
    ++stats_.timestamps_substituted;
  }
  // Sequence: the 64-bit count goes on across wraps and reopens (common/sequence.h).
  sequence_.setFps(negotiated_.fps);
  const SequenceTracker::Step step = sequence_.next(b.sequence, m.t_sensor_ns);
  if (step.gap) {
    ++stats_.gaps;
    stats_.frames_lost += step.lost;
    m.flags |= pipeline::FlagDroppedBefore;
  }
  m.sequence = step.sequence;
  if (num_requests_ == 0 || !readControlsFromRequest(b.index, m)) {
    if (num_requests_ > 0) {
      ++stats_.request_errors;  // read the current values instead
    }
    readControls(m);
  }
  if (m.has(pipeline::FlagExposureUnknown)) {
    ++stats_.exposure_unknown;
  }
  ++stats_.frames;
  requeue();  // a failure here faults the device; this frame is complete and still delivered
  return SourceStatus::Frame;
}

V4l2Stats V4l2Source::stats() const {
  V4l2Stats s = stats_;
  s.recovery = recovery_.counters();
  s.state = state();
  return s;
}

Result<void> V4l2Source::setControl(std::uint32_t id, std::int32_t value) {
  v4l2_control c{id, value};
  if (fd_ < 0 || xioctl(fd_, VIDIOC_S_CTRL, &c) < 0) {
    return deviceError(fmt::format("{}: cannot set control 0x{:08x} to {}: {}", config_.device, id,
                                   value, fd_ < 0 ? "device closed" : errText(errno)));
  }
  return ok();
}

Result<std::int32_t> V4l2Source::getControl(std::uint32_t id) const {
  v4l2_control c{id, 0};
  if (fd_ < 0 || xioctl(fd_, VIDIOC_G_CTRL, &c) < 0) {
    return deviceError(fmt::format("{}: cannot read control 0x{:08x}: {}", config_.device, id,
                                   fd_ < 0 ? "device closed" : errText(errno)));
  }
  return c.value;
}

}  // namespace lumaslam::drivers::v4l2
