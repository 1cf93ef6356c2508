#include "libcamera/libcamera_source.h"

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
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
#include <thread>
#include <unistd.h>
#include <utility>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "common/errno_text.h"
#include "common/sequence.h"
#include "pipeline/alloc_counter.h"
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
  using IndexRing = pipeline::SpscRingOf<std::uint32_t, 0xFFFFFFFFU>;

  LibcameraConfig config;
  std::string where;  // "libcamera:<as asked>"
  std::unique_ptr<lc::CameraManager> manager;
  std::string camera_id;  // resolved at open; a re-acquire looks for this id
  LibcameraNegotiated negotiated;

  // The camera session: built by openCamera(), torn down by closeCamera() (a disconnect).
  std::shared_ptr<lc::Camera> camera;
  bool acquired = false;
  bool started = false;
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

  // Staging: frames converted on libcamera's thread, handed to the source thread. A staging
  // image goes free -> (handler) -> completed -> (next) -> free; each ring has one producer.
  struct Staged {
    ImageU8 image;
    pipeline::FrameMeta meta;  // sequence: the driver's 32-bit value; extended in next()
    bool ok = false;           // converted (a failed buffer still returns its slot)
  };
  std::vector<Staged> staged;
  std::unique_ptr<IndexRing> free_slots;  // source thread -> handler
  std::unique_ptr<IndexRing> completed;   // handler -> source thread
  int event_fd = -1;
  std::atomic<bool> accepting{false};  // the handler converts and requeues only while set
  std::atomic<int> in_handler{0};
  std::atomic<bool> disconnected{false};
  // lumaslam's exposure control: the ExposureTime (µs) the requeued requests carry; 0 = none.
  std::atomic<std::int32_t> next_exposure_us{0};

  // The source thread's.
  Recovery recovery{RecoveryConfig{}};
  std::atomic<DeviceState> state{DeviceState::Closed};
  SequenceTracker sequence;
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
  std::atomic<std::uint64_t> dropped_behind{0};
  std::atomic<std::uint64_t> disconnects{0};
  std::atomic<std::uint64_t> handler_allocations{0};

  Impl() = default;
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;
  Impl(Impl&&) = delete;
  Impl& operator=(Impl&&) = delete;
  ~Impl() {
    closeCamera();
    if (manager) {
      manager->stop();
    }
    if (event_fd >= 0) {
      ::close(event_fd);
    }
  }

  void wake() const {
    const std::uint64_t one = 1;
    (void)::write(event_fd, &one, sizeof one);
  }

  // libcamera's thread. Never blocks; allocates only inside libcamera's requeue.
  void onRequestCompleted(lc::Request* r) {
    in_handler.fetch_add(1);
    if (accepting.load()) {
      if (r->status() == lc::Request::RequestCancelled) {
        cancelled.fetch_add(1, std::memory_order_relaxed);
      } else {
        const std::uint64_t a0 = alloc::threadCount();
        stage(static_cast<std::uint32_t>(r->cookie()), *r);
        r->reuse(lc::Request::ReuseBuffers);
        if (const std::int32_t us = next_exposure_us.load(std::memory_order_relaxed); us > 0) {
          r->controls().set(lc::controls::ExposureTime, us);
        }
        if (camera->queueRequest(r) < 0) {
          requeue_errors.fetch_add(1, std::memory_order_relaxed);
        }
        handler_allocations.fetch_add(alloc::threadCount() - a0, std::memory_order_relaxed);
      }
    } else if (r->status() == lc::Request::RequestCancelled) {
      cancelled.fetch_add(1, std::memory_order_relaxed);
    }
    in_handler.fetch_sub(1);
  }

  // The completed buffer into a free staging image with its metadata (libcamera's thread).
  void stage(std::uint32_t idx, lc::Request& r) {
    std::uint32_t s = 0;
    if (!free_slots->tryPop(s)) {
      dropped_behind.fetch_add(1, std::memory_order_relaxed);
      return;
    }
    Staged& st = staged[s];
    const lc::FrameMetadata& fm = buffers[idx]->metadata();
    st.ok = false;
    if (fm.status == lc::FrameMetadata::FrameSuccess && !fm.planes().empty()) {
      const Mapping& m = mappings[idx];
      const std::size_t used = std::min<std::size_t>(fm.planes()[0].bytesused, m.plane0_length);
      st.ok = v4l2::toGrey8(conversion, m.plane0, used, static_cast<std::size_t>(stride),
                            st.image.view());
    }
    if (st.ok) {
      pipeline::FrameMeta& meta = st.meta;
      meta.flags = pipeline::FlagNone;
      meta.sequence = fm.sequence;
      const lc::ControlList& md = r.metadata();
      if (const auto ts = md.get(lc::controls::SensorTimestamp)) {
        meta.t_sensor_ns = *ts;
      } else {
        meta.t_sensor_ns = static_cast<std::int64_t>(fm.timestamp);
        timestamps_substituted.fetch_add(1, std::memory_order_relaxed);
      }
      if (const auto e = md.get(lc::controls::ExposureTime)) {
        meta.exposure_us = static_cast<float>(*e);
      } else {
        meta.exposure_us = 0.0F;
        meta.flags |= pipeline::FlagExposureUnknown;
      }
      if (const auto g = md.get(lc::controls::AnalogueGain)) {
        meta.analogue_gain = *g;
      } else {
        meta.analogue_gain = 1.0F;
        meta.flags |= pipeline::FlagGainUnknown;
      }
      meta.t_trigger_ns = -1;
    }
    completed->tryPush(s);  // never full: it holds at most staged.size() indices
    wake();
  }

  void onDisconnected() {
    disconnects.fetch_add(1, std::memory_order_relaxed);
    disconnected.store(true);
    wake();
  }

  Result<void> openCamera(bool first);
  Result<void> startCamera();
  // Fences the handler off and stops the camera; closeCamera() also releases everything.
  void stopCamera();
  void closeCamera();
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

Result<void> LibcameraSource::Impl::openCamera(bool first) {
  const auto cams = manager->cameras();
  if (first) {
    std::string listing;
    for (std::size_t i = 0; i < cams.size(); ++i) {
      listing += (i != 0U ? "; " : "") + cameraLine(i, *cams[i]);
    }
    if (isIndex(config.camera)) {
      const auto i = static_cast<std::size_t>(std::stoul(config.camera));
      if (i < cams.size()) {
        camera = cams[i];
      }
    } else {
      camera = manager->get(config.camera);
    }
    if (!camera) {
      return deviceError(
          fmt::format("{}: no such camera ({})", where,
                      cams.empty() ? "libcamera sees no camera" : "libcamera sees " + listing));
    }
    camera_id = camera->id();
  } else {
    camera = manager->get(camera_id);
    if (!camera) {
      return deviceError(fmt::format("{}: {} is not back yet", where, camera_id));
    }
  }
  if (const int r = camera->acquire(); r < 0) {
    return deviceError(fmt::format("{}: cannot acquire {}: {}", where, camera->id(),
                                   r == -EBUSY ? "in use by another process" : errText(-r)));
  }
  acquired = true;

  // The stream: the first grey-capable format the camera takes at this size (after a
  // re-acquire: the format and size of the first open, or an error).
  camera_config = camera->generateConfiguration({lc::StreamRole::Viewfinder});
  if (!camera_config || camera_config->size() != 1) {
    return deviceError(fmt::format("{}: the camera offers no viewfinder stream", where));
  }
  lc::StreamConfiguration& sc = camera_config->at(0);
  const int want_w = first ? config.width : negotiated.width;
  const int want_h = first ? config.height : negotiated.height;
  const std::string& want_format = first ? config.pixel_format : negotiated.pixel_format;
  const bool any_size = want_w <= 0 || want_h <= 0;
  const lc::Size want =
      any_size ? sc.size : lc::Size(static_cast<unsigned>(want_w), static_cast<unsigned>(want_h));
  const FormatChoice* chosen = nullptr;
  std::string offered;
  for (const FormatChoice& f : kFormats) {
    if (want_format != "auto" && want_format != f.name) {
      continue;
    }
    sc.pixelFormat = f.format;
    sc.size = want;
    sc.bufferCount = static_cast<unsigned>(config.buffers);
    const auto status = camera_config->validate();
    if (status != lc::CameraConfiguration::Invalid && sc.pixelFormat == f.format) {
      chosen = &f;
      break;
    }
    offered = sc.pixelFormat.toString();
  }
  if (chosen == nullptr) {
    return deviceError(fmt::format(
        "{}: the camera takes none of {} (it proposes {})", where,
        want_format == "auto" ? std::string("R8, YUV420, NV12, YUYV, BGR888, RGB888") : want_format,
        offered));
  }
  if (!any_size && sc.size != want) {
    return deviceError(fmt::format(
        "{}: the camera gives {}x{} for the requested {}x{} (a camera file for that size is "
        "needed)",
        where, sc.size.width, sc.size.height, want_w, want_h));
  }
  if (const int r = camera->configure(camera_config.get()); r < 0) {
    return deviceError(fmt::format("{}: configure failed: {}", where, errText(-r)));
  }
  if (!first && static_cast<int>(sc.stride) != stride) {
    return deviceError(
        fmt::format("{}: the re-acquired camera has stride {}, not {}", where, sc.stride, stride));
  }
  conversion = chosen->conversion;
  stride = static_cast<int>(sc.stride);
  stream = sc.stream();

  // Buffers, mapped once; one reusable request each.
  allocator = std::make_unique<lc::FrameBufferAllocator>(camera);
  if (const int r = allocator->allocate(stream); r < 0) {
    return deviceError(fmt::format("{}: cannot allocate buffers: {}", where, errText(-r)));
  }
  const auto& bufs = allocator->buffers(stream);
  for (std::size_t i = 0; i < bufs.size(); ++i) {
    lc::FrameBuffer* fb = bufs[i].get();
    const lc::FrameBuffer::Plane& p = fb->planes().at(0);
    Mapping m;
    m.length = static_cast<std::size_t>(p.offset) + p.length;
    m.base = ::mmap(nullptr, m.length, PROT_READ, MAP_SHARED, p.fd.get(), 0);
    if (m.base == MAP_FAILED) {
      return deviceError(fmt::format("{}: cannot map buffer {}: {}", where, i, errText(errno)));
    }
    m.plane0 = static_cast<const std::uint8_t*>(m.base) + p.offset;
    m.plane0_length = p.length;
    mappings.push_back(m);
    std::unique_ptr<lc::Request> req = camera->createRequest(i);
    if (!req || req->addBuffer(stream, fb) < 0) {
      return deviceError(fmt::format("{}: cannot create request {}", where, i));
    }
    requests.push_back(std::move(req));
    buffers.push_back(fb);
  }

  // Controls the camera has, set at start.
  const lc::ControlInfoMap& info = camera->controls();
  LibcameraNegotiated n;
  n.exposure_control = info.find(&lc::controls::ExposureTime) != info.end();
  n.gain_control = info.find(&lc::controls::AnalogueGain) != info.end();
  const bool has_ae = info.find(&lc::controls::AeEnable) != info.end();
  start_controls.clear();
  if (config.exposure == "manual") {
    if (!n.exposure_control) {
      return deviceError(
          fmt::format("{}: exposure: manual, but the camera has no ExposureTime control", where));
    }
    if (has_ae) {
      start_controls.set(lc::controls::AeEnable, false);
    }
    start_controls.set(lc::controls::ExposureTime,
                       static_cast<std::int32_t>(std::lround(config.exposure_us)));
  } else if (config.exposure == "auto" && has_ae) {
    start_controls.set(lc::controls::AeEnable, true);
  }
  if (config.gain >= 0.0 && n.gain_control) {
    start_controls.set(lc::controls::AnalogueGain, static_cast<float>(config.gain));
  }
  if (config.fps > 0.0 && info.find(&lc::controls::FrameDurationLimits) != info.end()) {
    const auto d = static_cast<std::int64_t>(std::llround(1e6 / config.fps));
    const std::array<std::int64_t, 2> limits{d, d};
    start_controls.set(lc::controls::FrameDurationLimits, lc::Span<const std::int64_t, 2>(limits));
  }

  n.id = camera->id();
  const auto model = camera->properties().get(lc::properties::Model);
  n.model = model ? *model : std::string();
  n.pixel_format = chosen->name;
  n.width = static_cast<int>(sc.size.width);
  n.height = static_cast<int>(sc.size.height);
  n.stride = stride;
  n.buffers = static_cast<int>(bufs.size());
  n.libcamera_version = lc::CameraManager::version();
  negotiated = std::move(n);

  camera->requestCompleted.connect(this, &Impl::onRequestCompleted);
  camera->disconnected.connect(this, &Impl::onDisconnected);
  disconnected.store(false);
  recovery.configured();
  state.store(DeviceState::Configured, std::memory_order_relaxed);
  return ok();
}

Result<void> LibcameraSource::Impl::startCamera() {
  if (const int r = camera->start(&start_controls); r < 0) {
    return deviceError(fmt::format("{}: start failed: {}", where, errText(-r)));
  }
  started = true;
  accepting.store(true);
  for (auto& req : requests) {
    if (const int r = camera->queueRequest(req.get()); r < 0) {
      return deviceError(fmt::format("{}: queueing a request failed: {}", where, errText(-r)));
    }
  }
  return ok();
}

// Safe in any state. After it, libcamera's thread touches none of the session's objects.
void LibcameraSource::Impl::stopCamera() {
  accepting.store(false);
  while (in_handler.load() != 0) {
    std::this_thread::yield();
  }
  if (started && camera) {
    camera->stop();  // cancels the queued requests (-ENODEV and nothing when disconnected)
  }
  started = false;
}

void LibcameraSource::Impl::closeCamera() {
  stopCamera();
  if (camera) {
    camera->requestCompleted.disconnect(this);
    camera->disconnected.disconnect(this);
  }
  requests.clear();
  buffers.clear();
  for (Mapping& m : mappings) {
    if (m.base != MAP_FAILED) {
      ::munmap(m.base, m.length);
    }
  }
  mappings.clear();
  allocator.reset();
  if (acquired) {
    camera->release();
    acquired = false;
  }
  camera_config.reset();
  stream = nullptr;
  camera.reset();
}

Result<std::unique_ptr<LibcameraSource>> LibcameraSource::open(const LibcameraConfig& config) {
  auto impl = std::make_unique<Impl>();
  impl->config = config;
  impl->where = fmt::format("libcamera:{}", config.camera);
  impl->recovery = Recovery(config.recovery);
  quietLibcameraLog();
  impl->manager = std::make_unique<lc::CameraManager>();
  if (const int r = impl->manager->start(); r < 0) {
    impl->manager.reset();
    return deviceError(fmt::format("{}: the libcamera camera manager did not start: {}",
                                   impl->where, errText(-r)));
  }
  if (auto r = impl->openCamera(true); !r) {
    return tl::unexpected<Error>(r.error());
  }
  const std::size_t n = static_cast<std::size_t>(std::max(config.buffers, 2));
  impl->staged.resize(n);
  impl->free_slots = std::make_unique<Impl::IndexRing>(static_cast<std::uint32_t>(n));
  impl->completed = std::make_unique<Impl::IndexRing>(static_cast<std::uint32_t>(n));
  for (std::size_t i = 0; i < n; ++i) {
    impl->staged[i].image.resize(impl->negotiated.width, impl->negotiated.height);
    impl->free_slots->tryPush(static_cast<std::uint32_t>(i));
  }
  impl->event_fd = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  if (impl->event_fd < 0) {
    return deviceError(fmt::format("{}: eventfd: {}", impl->where, errText(errno)));
  }
  impl->sequence.setFps(config.fps);
  auto src = std::unique_ptr<LibcameraSource>(new LibcameraSource(std::move(impl)));
  src->name_ = src->impl_->where;
  src->negotiated_ = src->impl_->negotiated;
  return src;
}

LibcameraSource::LibcameraSource(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

LibcameraSource::~LibcameraSource() = default;

Result<void> LibcameraSource::start() {
  Impl& d = *impl_;
  if (d.started) {
    return ok();
  }
  if (auto r = d.startCamera(); !r) {
    return r;
  }
  d.recovery.streaming();
  d.state.store(DeviceState::Streaming, std::memory_order_relaxed);
  spdlog::info("{}: streaming {} {}x{} (stride {}), {} buffers; exposure {}, gain {}", name_,
               negotiated_.pixel_format, negotiated_.width, negotiated_.height, negotiated_.stride,
               negotiated_.buffers,
               negotiated_.exposure_control ? "from the request metadata" : "not reported",
               negotiated_.gain_control ? "from the request metadata" : "not reported");
  return ok();
}

void LibcameraSource::stop() {
  Impl& d = *impl_;
  d.stopCamera();
  if (d.state.load(std::memory_order_relaxed) != DeviceState::Failed) {
    d.state.store(DeviceState::Closed, std::memory_order_relaxed);
  }
}

Result<pipeline::SourceStatus> LibcameraSource::next(pipeline::FrameSlot& slot) {
  Impl& d = *impl_;
  std::uint32_t s = 0;
  if (!d.completed->tryPop(s)) {
    const std::int64_t now = pipeline::monotonicNs();
    if (d.disconnected.load() &&
        d.state.load(std::memory_order_relaxed) == DeviceState::Streaming) {
      d.closeCamera();
      if (d.recovery.fault(now)) {
        spdlog::warn(
            "{}: the camera disconnected; re-acquiring {} when it is back (backoff from "
            "{} ms)",
            name_, d.camera_id, d.config.recovery.backoff_initial_ns / 1'000'000);
      }
      d.state.store(d.recovery.state(), std::memory_order_relaxed);
      d.sequence.resync();
    }
    if (d.recovery.attemptDue(now)) {
      d.closeCamera();
      Result<void> r = d.openCamera(false);
      if (r) {
        r = d.startCamera();
      }
      if (r) {
        d.recovery.attemptSucceeded();
        d.state.store(DeviceState::Streaming, std::memory_order_relaxed);
        spdlog::info("{}: streaming again (episode {}, {} attempts so far)", name_,
                     d.recovery.counters().episodes, d.recovery.counters().attempts);
      } else {
        d.closeCamera();
        d.recovery.attemptFailed(now);
        d.state.store(d.recovery.state(), std::memory_order_relaxed);
        if (d.recovery.state() == DeviceState::Failed) {
          spdlog::error("{}: giving up after {} attempts: {}", name_,
                        d.config.recovery.max_attempts, r.error().message);
        } else {
          spdlog::debug("{}: re-acquire failed: {}", name_, r.error().message);
        }
      }
    }
    if (d.state.load(std::memory_order_relaxed) == DeviceState::Failed) {
      return pipeline::SourceStatus::EndOfStream;
    }
    pollfd pfd{d.event_fd, POLLIN, 0};
    const int pr = ::poll(&pfd, 1, kSliceMs);
    std::uint64_t count = 0;
    if (pr > 0) {
      (void)::read(d.event_fd, &count, sizeof count);
    }
    if (!d.completed->tryPop(s)) {
      if (d.state.load(std::memory_order_relaxed) == DeviceState::Streaming) {
        d.waited_ms += kSliceMs;
        if (d.waited_ms >= d.config.timeout_ms) {
          d.timeouts.fetch_add(1, std::memory_order_relaxed);
          d.waited_ms = 0;
        }
      }
      return pipeline::SourceStatus::NoFrame;
    }
  }
  d.waited_ms = 0;
  Impl::Staged& st = d.staged[s];
  pipeline::SourceStatus result = pipeline::SourceStatus::NoFrame;
  if (!st.ok || slot.raw.width() != st.image.width() || slot.raw.height() != st.image.height()) {
    d.buffer_errors.fetch_add(1, std::memory_order_relaxed);
  } else {
    std::memcpy(slot.raw.data(), st.image.data(), st.image.pixelCount());
    pipeline::FrameMeta& meta = slot.meta;
    meta = st.meta;
    const SequenceTracker::Step step =
        d.sequence.next(static_cast<std::uint32_t>(st.meta.sequence), st.meta.t_sensor_ns);
    meta.sequence = step.sequence;
    if (step.gap) {
      meta.flags |= pipeline::FlagDroppedBefore;
      d.gaps.fetch_add(1, std::memory_order_relaxed);
      d.frames_lost.fetch_add(step.lost, std::memory_order_relaxed);
    }
    if (meta.has(pipeline::FlagExposureUnknown)) {
      d.exposure_unknown.fetch_add(1, std::memory_order_relaxed);
    }
    if (meta.has(pipeline::FlagGainUnknown)) {
      d.gain_unknown.fetch_add(1, std::memory_order_relaxed);
    }
    meta.t_enqueue_ns = pipeline::monotonicNs();
    d.frames.fetch_add(1, std::memory_order_relaxed);
    result = pipeline::SourceStatus::Frame;
  }
  d.free_slots->tryPush(s);
  return result;
}

bool LibcameraSource::controlsExposure() const {
  return negotiated_.exposure_control && impl_->config.exposure == "manual";
}

int LibcameraSource::exposureLatencyFrames() const {
  // The handler requeues each completed request at once: a request made after frame n rides
  // with the next completion's request, filled after the buffers already queued (the pipeline
  // handler may add its own control delay; not measured: vimc has no ExposureTime).
  return std::max(impl_->config.buffers, 1) + 1;
}

void LibcameraSource::requestExposure(double exposure_us) {
  impl_->next_exposure_us.store(static_cast<std::int32_t>(std::lround(exposure_us)),
                                std::memory_order_relaxed);
}

DeviceState LibcameraSource::state() const {
  return impl_->state.load(std::memory_order_relaxed);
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
  s.dropped_behind = d.dropped_behind.load(std::memory_order_relaxed);
  s.disconnects = d.disconnects.load(std::memory_order_relaxed);
  s.libcamera_thread_allocations = d.handler_allocations.load(std::memory_order_relaxed);
  s.recovery = d.recovery.counters();
  s.state = d.state.load(std::memory_order_relaxed);
  return s;
}

}  // namespace lumaslam::drivers::libcam
