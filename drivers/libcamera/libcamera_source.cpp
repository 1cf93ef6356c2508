#include "libcamera/libcamera_source.h"

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <libcamera/camera.h>
#include <libcamera/camera_manager.h>
#include <libcamera/control_ids.h>
#include <libcamera/controls.h>
#include <libcamera/formats.h>
#include <libcamera/framebuffer.h>
#include <libcamera/framebuffer_allocator.h>
#include <libcamera/logging.h>
#include <libcamera/property_ids.h>
#include <libcamera/request.h>
#include <libcamera/stream.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/mman.h>
#include <unistd.h>
#include <utility>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "common/errno_text.h"
#include "pipeline/clock.h"
#include "pipeline/frame.h"
#include "pipeline/spsc_ring.h"
#include "v4l2/pixel_format.h"

namespace lumaslam::drivers::libcam {

namespace lc = ::libcamera;
using v4l2::PixelFormat;

namespace {

constexpr int kSliceMs = 100;  // longest wait in next(): shutdown stays prompt

struct FormatChoice {
  const char* name;
  lc::PixelFormat format;
  PixelFormat conversion;  // how plane 0 becomes grey (planar YUV: its luma plane is GREY)
};

// Grey first, then a luma plane, then colour (libcamera's BGR888 is R,G,B in memory, RGB888
// B,G,R: the DRM fourcc convention).
const std::array<FormatChoice, 6> kFormats = {{
    {"R8", lc::formats::R8, PixelFormat::Grey},
    {"YUV420", lc::formats::YUV420, PixelFormat::Grey},
    {"NV12", lc::formats::NV12, PixelFormat::Grey},
    {"YUYV", lc::formats::YUYV, PixelFormat::Yuyv},
    {"BGR888", lc::formats::BGR888, PixelFormat::Rgb24},
    {"RGB888", lc::formats::RGB888, PixelFormat::Bgr24},
}};

bool isIndex(const std::string& s) {
  return !s.empty() && s.size() < 4 &&
         std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

// libcamera logs at INFO by default (its version, every configuration): keep the service's log
// to warnings unless the user asks (LIBCAMERA_LOG_LEVELS).
void quietLibcameraLog() {
  if (std::getenv("LIBCAMERA_LOG_LEVELS") == nullptr) {  // NOLINT(concurrency-mt-unsafe)
    lc::logSetLevel("*", "WARN");
  }
}

std::string cameraLine(std::size_t i, const lc::Camera& cam) {
  const auto model = cam.properties().get(lc::properties::Model);
  return fmt::format("{}: {}{}", i, cam.id(), model ? fmt::format(" ({})", *model) : "");
}

}  // namespace

struct LibcameraSource::Impl {
  LibcameraConfig config;
  std::unique_ptr<lc::CameraManager> manager;
  std::shared_ptr<lc::Camera> camera;
  bool acquired = false;
  std::unique_ptr<lc::CameraConfiguration> camera_config;
  lc::Stream* stream = nullptr;
  std::unique_ptr<lc::FrameBufferAllocator> allocator;
  std::vector<std::unique_ptr<lc::Request>> requests;
  std::vector<lc::FrameBuffer*> buffers;  // requests[i]'s buffer
  struct Mapping {
    void* base = MAP_FAILED;
    std::size_t length = 0;
    const std::uint8_t* plane0 = nullptr;
    std::size_t plane0_length = 0;
  };
  std::vector<Mapping> mappings;
  PixelFormat conversion = PixelFormat::Grey;
  lc::ControlList start_controls;
  int stride = 0;

  // libcamera's thread -> the source thread.
  std::unique_ptr<pipeline::SpscRingOf<std::uint32_t, 0xFFFFFFFFU>> completed;
  int event_fd = -1;
  std::atomic<bool> disconnected{false};
  bool running = false;

  // The source thread's.
  std::uint64_t last_sequence32 = 0;
  std::uint64_t last_sequence64 = 0;
  std::uint64_t sequence_high = 0;
  bool have_sequence = false;
  std::int64_t waited_ms = 0;
  std::atomic<std::uint64_t> frames{0};
  std::atomic<std::uint64_t> gaps{0};
  std::atomic<std::uint64_t> frames_lost{0};
  std::atomic<std::uint64_t> timeouts{0};
  std::atomic<std::uint64_t> buffer_errors{0};
  std::atomic<std::uint64_t> cancelled{0};
  std::atomic<std::uint64_t> requeue_errors{0};
  std::atomic<std::uint64_t> exposure_unknown{0};
  std::atomic<std::uint64_t> gain_unknown{0};
  std::atomic<std::uint64_t> timestamps_substituted{0};
  bool disconnect_logged = false;

  Impl() = default;
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;
  Impl(Impl&&) = delete;
  Impl& operator=(Impl&&) = delete;
  ~Impl() {
    if (running && camera) {
      camera->stop();
    }
    if (camera) {
      camera->requestCompleted.disconnect(this);
      camera->disconnected.disconnect(this);
    }
    requests.clear();
    for (Mapping& m : mappings) {
      if (m.base != MAP_FAILED) {
        ::munmap(m.base, m.length);
      }
    }
    allocator.reset();
    if (acquired) {
      camera->release();
    }
    camera.reset();
    if (manager) {
      manager->stop();
    }
    if (event_fd >= 0) {
      ::close(event_fd);
    }
  }

  // libcamera's thread: hand the request over, wake the source thread. Never blocks.
  void onRequestCompleted(lc::Request* r) {
    if (r->status() == lc::Request::RequestCancelled) {
      cancelled.fetch_add(1, std::memory_order_relaxed);
      return;
    }
    completed->tryPush(static_cast<std::uint32_t>(r->cookie()));
    const std::uint64_t one = 1;
    (void)::write(event_fd, &one, sizeof one);
  }
  void onDisconnected() {
    disconnected.store(true);
    const std::uint64_t one = 1;
    (void)::write(event_fd, &one, sizeof one);
  }
};

Result<std::vector<std::string>> listCameras() {
  quietLibcameraLog();
  lc::CameraManager cm;
  if (const int r = cm.start(); r < 0) {
    return deviceError(fmt::format("libcamera: the camera manager did not start: {}", errText(-r)));
  }
  std::vector<std::string> out;
  {
    const auto cams = cm.cameras();  // released before the manager stops
    for (std::size_t i = 0; i < cams.size(); ++i) {
      out.push_back(cameraLine(i, *cams[i]));
    }
  }
  cm.stop();
  return out;
}

Result<std::unique_ptr<LibcameraSource>> LibcameraSource::open(const LibcameraConfig& config) {
  auto impl = std::make_unique<Impl>();
  impl->config = config;
  const std::string where = fmt::format("libcamera:{}", config.camera);
  quietLibcameraLog();
  impl->manager = std::make_unique<lc::CameraManager>();
  if (const int r = impl->manager->start(); r < 0) {
    impl->manager.reset();
    return deviceError(
        fmt::format("{}: the libcamera camera manager did not start: {}", where, errText(-r)));
  }
  const auto cams = impl->manager->cameras();
  std::string listing;
  for (std::size_t i = 0; i < cams.size(); ++i) {
    listing += (i != 0U ? "; " : "") + cameraLine(i, *cams[i]);
  }
  if (isIndex(config.camera)) {
    const auto i = static_cast<std::size_t>(std::stoul(config.camera));
    if (i < cams.size()) {
      impl->camera = cams[i];
    }
  } else {
    impl->camera = impl->manager->get(config.camera);
  }
  if (!impl->camera) {
    return deviceError(
        fmt::format("{}: no such camera ({})", where,
                    cams.empty() ? "libcamera sees no camera" : "libcamera sees " + listing));
  }
  if (const int r = impl->camera->acquire(); r < 0) {
    return deviceError(fmt::format("{}: cannot acquire {}: {}", where, impl->camera->id(),
                                   r == -EBUSY ? "in use by another process" : errText(-r)));
  }
  impl->acquired = true;

  // The stream: the first grey-capable format the camera takes at this size.
  impl->camera_config = impl->camera->generateConfiguration({lc::StreamRole::Viewfinder});
  if (!impl->camera_config || impl->camera_config->size() != 1) {
    return deviceError(fmt::format("{}: the camera offers no viewfinder stream", where));
  }
  lc::StreamConfiguration& sc = impl->camera_config->at(0);
  const bool any_size = config.width <= 0 || config.height <= 0;
  const lc::Size want = any_size ? sc.size
                                 : lc::Size(static_cast<unsigned>(config.width),
                                            static_cast<unsigned>(config.height));
  const FormatChoice* chosen = nullptr;
  std::string offered;
  for (const FormatChoice& f : kFormats) {
    if (config.pixel_format != "auto" && config.pixel_format != f.name) {
      continue;
    }
    sc.pixelFormat = f.format;
    sc.size = want;
    sc.bufferCount = static_cast<unsigned>(config.buffers);
    const auto status = impl->camera_config->validate();
    if (status != lc::CameraConfiguration::Invalid && sc.pixelFormat == f.format) {
      chosen = &f;
      break;
    }
    offered = sc.pixelFormat.toString();
  }
  if (chosen == nullptr) {
    return deviceError(fmt::format("{}: the camera takes none of {} (it proposes {})", where,
                                   config.pixel_format == "auto"
                                       ? std::string("R8, YUV420, NV12, YUYV, BGR888, RGB888")
                                       : config.pixel_format,
                                   offered));
  }
  if (!any_size && sc.size != want) {
    return deviceError(fmt::format(
        "{}: the camera gives {}x{} for the requested {}x{} (a camera file for that size is "
        "needed)",
        where, sc.size.width, sc.size.height, config.width, config.height));
  }
  if (const int r = impl->camera->configure(impl->camera_config.get()); r < 0) {
    return deviceError(fmt::format("{}: configure failed: {}", where, errText(-r)));
  }
  impl->conversion = chosen->conversion;
  impl->stride = static_cast<int>(sc.stride);
  impl->stream = sc.stream();

  // Buffers, mapped once; one reusable request each.
  impl->allocator = std::make_unique<lc::FrameBufferAllocator>(impl->camera);
  if (const int r = impl->allocator->allocate(impl->stream); r < 0) {
    return deviceError(fmt::format("{}: cannot allocate buffers: {}", where, errText(-r)));
  }
  const auto& bufs = impl->allocator->buffers(impl->stream);
  for (std::size_t i = 0; i < bufs.size(); ++i) {
    lc::FrameBuffer* fb = bufs[i].get();
    const lc::FrameBuffer::Plane& p = fb->planes().at(0);
    Impl::Mapping m;
    m.length = static_cast<std::size_t>(p.offset) + p.length;
    m.base = ::mmap(nullptr, m.length, PROT_READ, MAP_SHARED, p.fd.get(), 0);
    if (m.base == MAP_FAILED) {
      return deviceError(fmt::format("{}: cannot map buffer {}: {}", where, i, errText(errno)));
    }
    m.plane0 = static_cast<const std::uint8_t*>(m.base) + p.offset;
    m.plane0_length = p.length;
    impl->mappings.push_back(m);
    std::unique_ptr<lc::Request> req = impl->camera->createRequest(i);
    if (!req || req->addBuffer(impl->stream, fb) < 0) {
      return deviceError(fmt::format("{}: cannot create request {}", where, i));
    }
    impl->requests.push_back(std::move(req));
    impl->buffers.push_back(fb);
  }
  impl->completed = std::make_unique<pipeline::SpscRingOf<std::uint32_t, 0xFFFFFFFFU>>(
      static_cast<std::uint32_t>(bufs.size()));
  impl->event_fd = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  if (impl->event_fd < 0) {
    return deviceError(fmt::format("{}: eventfd: {}", where, errText(errno)));
  }

  // Controls the camera has, set at start.
  const lc::ControlInfoMap& info = impl->camera->controls();
  LibcameraNegotiated n;
  n.exposure_control = info.find(&lc::controls::ExposureTime) != info.end();
  n.gain_control = info.find(&lc::controls::AnalogueGain) != info.end();
  const bool has_ae = info.find(&lc::controls::AeEnable) != info.end();
  if (config.exposure == "manual") {
    if (!n.exposure_control) {
      return deviceError(
          fmt::format("{}: exposure: manual, but the camera has no ExposureTime "
                      "control",
                      where));
    }
    if (has_ae) {
      impl->start_controls.set(lc::controls::AeEnable, false);
    }
    impl->start_controls.set(lc::controls::ExposureTime,
                             static_cast<std::int32_t>(std::lround(config.exposure_us)));
  } else if (config.exposure == "auto" && has_ae) {
    impl->start_controls.set(lc::controls::AeEnable, true);
  }
  if (config.gain >= 0.0 && n.gain_control) {
    impl->start_controls.set(lc::controls::AnalogueGain, static_cast<float>(config.gain));
  }
  if (config.fps > 0.0 && info.find(&lc::controls::FrameDurationLimits) != info.end()) {
    const auto d = static_cast<std::int64_t>(std::llround(1e6 / config.fps));
    const std::array<std::int64_t, 2> limits{d, d};
    impl->start_controls.set(lc::controls::FrameDurationLimits,
                             lc::Span<const std::int64_t, 2>(limits));
  }

  n.id = impl->camera->id();
  const auto model = impl->camera->properties().get(lc::properties::Model);
  n.model = model ? *model : std::string();
  n.pixel_format = chosen->name;
  n.width = static_cast<int>(sc.size.width);
  n.height = static_cast<int>(sc.size.height);
  n.stride = impl->stride;
  n.buffers = static_cast<int>(bufs.size());
  n.libcamera_version = lc::CameraManager::version();

  impl->camera->requestCompleted.connect(impl.get(), &Impl::onRequestCompleted);
  impl->camera->disconnected.connect(impl.get(), &Impl::onDisconnected);

  auto src = std::unique_ptr<LibcameraSource>(new LibcameraSource(std::move(impl)));
  src->negotiated_ = std::move(n);
  src->name_ = where;
  return src;
}

LibcameraSource::LibcameraSource(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

LibcameraSource::~LibcameraSource() = default;

Result<void> LibcameraSource::start() {
  Impl& d = *impl_;
  if (d.running) {
    return ok();
  }
  if (const int r = d.camera->start(&d.start_controls); r < 0) {
    return deviceError(fmt::format("{}: start failed: {}", name_, errText(-r)));
  }
  d.running = true;
  for (auto& req : d.requests) {
    if (const int r = d.camera->queueRequest(req.get()); r < 0) {
      return deviceError(fmt::format("{}: queueing a request failed: {}", name_, errText(-r)));
    }
  }
  spdlog::info("{}: streaming {} {}x{} (stride {}), {} buffers; exposure {}, gain {}", name_,
               negotiated_.pixel_format, negotiated_.width, negotiated_.height, negotiated_.stride,
               negotiated_.buffers,
               negotiated_.exposure_control ? "from the request metadata" : "not reported",
               negotiated_.gain_control ? "from the request metadata" : "not reported");
  return ok();
}

void LibcameraSource::stop() {
  Impl& d = *impl_;
  if (d.running) {
    d.camera->stop();  // completes the queued requests as cancelled
    d.running = false;
  }
}

Result<pipeline::SourceStatus> LibcameraSource::next(pipeline::FrameSlot& slot) {
  Impl& d = *impl_;
  std::uint32_t idx = 0;
  if (!d.completed->tryPop(idx)) {
    if (d.disconnected.load()) {
      if (!d.disconnect_logged) {
        spdlog::error("{}: the camera disconnected; the stream ends", name_);
        d.disconnect_logged = true;
      }
      return pipeline::SourceStatus::EndOfStream;
    }
    pollfd pfd{d.event_fd, POLLIN, 0};
    const int pr = ::poll(&pfd, 1, kSliceMs);
    std::uint64_t count = 0;
    if (pr > 0) {
      (void)::read(d.event_fd, &count, sizeof count);
    }
    if (!d.completed->tryPop(idx)) {
      d.waited_ms += kSliceMs;
      if (d.waited_ms >= d.config.timeout_ms) {
        d.timeouts.fetch_add(1, std::memory_order_relaxed);
        d.waited_ms = 0;
      }
      return pipeline::SourceStatus::NoFrame;
    }
  }
  d.waited_ms = 0;
  lc::Request* req = d.requests[idx].get();
  const lc::FrameMetadata& fm = d.buffers[idx]->metadata();
  pipeline::SourceStatus result = pipeline::SourceStatus::NoFrame;
  if (fm.status != lc::FrameMetadata::FrameSuccess || fm.planes().empty()) {
    d.buffer_errors.fetch_add(1, std::memory_order_relaxed);
  } else {
    const Impl::Mapping& m = d.mappings[idx];
    const std::size_t used = std::min<std::size_t>(fm.planes()[0].bytesused, m.plane0_length);
    if (!v4l2::toGrey8(d.conversion, m.plane0, used, static_cast<std::size_t>(d.stride),
                       slot.raw.view())) {
      d.buffer_errors.fetch_add(1, std::memory_order_relaxed);
    } else {
      pipeline::FrameMeta& meta = slot.meta;
      meta.flags = pipeline::FlagNone;
      // 32-bit sequence extended to 64 (a smaller value is a wrap); gaps flagged.
      const std::uint64_t s32 = fm.sequence;
      if (d.have_sequence && s32 < d.last_sequence32) {
        d.sequence_high += std::uint64_t{1} << 32U;
      }
      const std::uint64_t seq = d.sequence_high + s32;
      if (d.have_sequence && seq > d.last_sequence64 + 1) {
        meta.flags |= pipeline::FlagDroppedBefore;
        d.gaps.fetch_add(1, std::memory_order_relaxed);
        d.frames_lost.fetch_add(seq - d.last_sequence64 - 1, std::memory_order_relaxed);
      }
      d.have_sequence = true;
      d.last_sequence32 = s32;
      d.last_sequence64 = seq;
      meta.sequence = seq;
      const lc::ControlList& md = req->metadata();
      if (const auto ts = md.get(lc::controls::SensorTimestamp)) {
        meta.t_sensor_ns = *ts;
      } else {
        meta.t_sensor_ns = static_cast<std::int64_t>(fm.timestamp);
        d.timestamps_substituted.fetch_add(1, std::memory_order_relaxed);
      }
      if (const auto e = md.get(lc::controls::ExposureTime)) {
        meta.exposure_us = static_cast<float>(*e);
      } else {
        meta.exposure_us = 0.0F;
        meta.flags |= pipeline::FlagExposureUnknown;
        d.exposure_unknown.fetch_add(1, std::memory_order_relaxed);
      }
      if (const auto g = md.get(lc::controls::AnalogueGain)) {
        meta.analogue_gain = *g;
      } else {
        meta.analogue_gain = 1.0F;
        meta.flags |= pipeline::FlagGainUnknown;
        d.gain_unknown.fetch_add(1, std::memory_order_relaxed);
      }
      meta.t_trigger_ns = -1;
      meta.t_enqueue_ns = pipeline::monotonicNs();
      d.frames.fetch_add(1, std::memory_order_relaxed);
      result = pipeline::SourceStatus::Frame;
    }
  }
  req->reuse(lc::Request::ReuseBuffers);
  if (d.running) {
    if (const int r = d.camera->queueRequest(req); r < 0) {
      d.requeue_errors.fetch_add(1, std::memory_order_relaxed);
    }
  }
  return result;
}

LibcameraStats LibcameraSource::stats() const {
  const Impl& d = *impl_;
  LibcameraStats s;
  s.frames = d.frames.load(std::memory_order_relaxed);
  s.gaps = d.gaps.load(std::memory_order_relaxed);
  s.frames_lost = d.frames_lost.load(std::memory_order_relaxed);
  s.timeouts = d.timeouts.load(std::memory_order_relaxed);
  s.buffer_errors = d.buffer_errors.load(std::memory_order_relaxed);
  s.cancelled = d.cancelled.load(std::memory_order_relaxed);
  s.requeue_errors = d.requeue_errors.load(std::memory_order_relaxed);
  s.exposure_unknown = d.exposure_unknown.load(std::memory_order_relaxed);
  s.gain_unknown = d.gain_unknown.load(std::memory_order_relaxed);
  s.timestamps_substituted = d.timestamps_substituted.load(std::memory_order_relaxed);
  s.disconnected = d.disconnected.load();
  return s;
}

}  // namespace lumaslam::drivers::libcam
