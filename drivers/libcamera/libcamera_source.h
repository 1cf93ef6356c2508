#pragma once
// A camera through libcamera (Debian 12: libcamera 0.0.3), behind pipeline::FrameSource. The
// libcamera types stay in the .cpp: this header is plain C++.
//
//   open     camera manager started, the camera picked by id or by index into its list,
//            acquired; one stream (Viewfinder role) configured at the camera file's size in the
//            first of R8, YUV420, NV12, YUYV, BGR888, RGB888 the camera accepts (a grey plane:
//            R8 or the luma plane; colour is turned into BT.601 luma); `buffers` frame buffers
//            allocated and mapped, one request per buffer created once and reused for ever.
//   start    the camera starts with the configured controls (exposure/gain manual or auto,
//            frame duration) and every request is queued.
//   frames   libcamera's thread (the completion handler) converts each completed buffer into
//            one of `buffers` staging images the source owns, reads the metadata of DESIGN.md
//            §3 from the request (controls::SensorTimestamp, else the buffer's time stamp,
//            counted; ExposureTime and AnalogueGain, else flagged unknown and counted: vimc
//            reports neither) and requeues the request at once. The libcamera buffer's lifetime
//            ends in the handler; the source thread never calls into libcamera per frame, so
//            the allocations libcamera makes to requeue (Request::reuse(), the message
//            Camera::queueRequest() posts to its pipeline thread) happen on libcamera's own
//            thread, counted in `libcamera_thread_allocations`. With no staging image free (the
//            pipeline is behind) the frame is dropped there, counted, and the request requeued.
//   next     pops a staged frame (a lock-free ring; the handler signals an eventfd that next()
//            polls in 100 ms slices), copies it into the slot (one memcpy), extends the 32-bit
//            sequence to 64 bits with gaps flagged (common/sequence.h) and returns the staging
//            image. The source thread allocates nothing per frame.
//
// Faults (common/recovery.h): a camera that disconnects (Camera::disconnected: unplugged, its
// driver unbound) is torn down and re-acquired by id with backoff once libcamera's hotplug sees
// it again; next() returns NoFrame meanwhile; the re-acquired camera must take the same format
// and size; past `recovery.max_attempts` (0 = never) the stream ends. Timeouts are counted.
//
// Thread-safety: FrameSource's (open/start on the owner's thread, next/stop on the source
// thread); stats() from any thread (relaxed counters).

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "common/recovery.h"
#include "core/error.h"
#include "pipeline/frame_source.h"

namespace lumaslam::drivers::libcam {

struct LibcameraConfig {
  std::string camera;  // id, or an index into the camera manager's list ("0")
  int width = 0;       // 0 x 0: the camera's default size for the stream
  int height = 0;
  std::string pixel_format = "auto";  // auto | R8 | YUV420 | NV12 | YUYV | BGR888 | RGB888
  int buffers = 4;
  double fps = 0.0;                // > 0: FrameDurationLimits, when the camera has it
  std::string exposure = "leave";  // leave | auto | manual (exposure_us)
  double exposure_us = 0.0;
  double gain = -1.0;       // >= 0: AnalogueGain, when the camera has it
  int timeout_ms = 1000;    // no frame for this long: counted as a timeout
  RecoveryConfig recovery;  // re-acquire after a disconnect
};

struct LibcameraNegotiated {
  std::string id;
  std::string model;         // properties::Model, if the camera says
  std::string pixel_format;  // libcamera's name (R8, BGR888, ...)
  int width = 0;
  int height = 0;
  int stride = 0;
  int buffers = 0;
  bool exposure_control = false;  // the camera offers controls::ExposureTime
  bool gain_control = false;      // ... controls::AnalogueGain
  std::string libcamera_version;
};

struct LibcameraStats {
  std::uint64_t frames = 0;
  std::uint64_t gaps = 0;
  std::uint64_t frames_lost = 0;
  std::uint64_t timeouts = 0;
  std::uint64_t buffer_errors = 0;   // completed with a buffer status other than success
  std::uint64_t cancelled = 0;       // requests that came back cancelled
  std::uint64_t requeue_errors = 0;  // queueRequest failed
  std::uint64_t exposure_unknown = 0;
  std::uint64_t gain_unknown = 0;
  std::uint64_t timestamps_substituted = 0;  // no SensorTimestamp: the buffer's time stamp
  std::uint64_t dropped_behind = 0;  // completed with no staging image free (pipeline behind)
  std::uint64_t disconnects = 0;     // Camera::disconnected seen
  // Allocations on libcamera's thread inside the completion handler (requeueing), all frames.
  std::uint64_t libcamera_thread_allocations = 0;
  RecoveryCounters recovery;
  DeviceState state = DeviceState::Closed;
};

// The cameras libcamera sees: "index: id (model)" lines, for messages and `probe`.
Result<std::vector<std::string>> listCameras();

class LibcameraSource final : public pipeline::FrameSource {
 public:
  static Result<std::unique_ptr<LibcameraSource>> open(const LibcameraConfig& config);
  LibcameraSource(const LibcameraSource&) = delete;
  LibcameraSource& operator=(const LibcameraSource&) = delete;
  LibcameraSource(LibcameraSource&&) = delete;
  LibcameraSource& operator=(LibcameraSource&&) = delete;
  ~LibcameraSource() override;

  [[nodiscard]] const char* name() const override { return name_.c_str(); }
  [[nodiscard]] int width() const override { return negotiated_.width; }
  [[nodiscard]] int height() const override { return negotiated_.height; }

  Result<void> start() override;
  Result<pipeline::SourceStatus> next(pipeline::FrameSlot& slot) override;
  void stop() override;
  // lumaslam's exposure control: with exposure "manual" on a camera with ExposureTime, every
  // request requeued after a request carries it (libcamera's thread reads it, an atomic).
  [[nodiscard]] bool controlsExposure() const override;
  [[nodiscard]] int exposureLatencyFrames() const override;
  void requestExposure(double exposure_us) override;

  [[nodiscard]] const LibcameraNegotiated& negotiated() const { return negotiated_; }
  [[nodiscard]] LibcameraStats stats() const;
  [[nodiscard]] DeviceState state() const;

  struct Impl;  // libcamera's objects (the .cpp)

 private:
  explicit LibcameraSource(std::unique_ptr<Impl> impl);

  std::unique_ptr<Impl> impl_;
  std::string name_;
  LibcameraNegotiated negotiated_;
};

}  // namespace lumaslam::drivers::libcam
