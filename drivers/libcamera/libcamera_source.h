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
//   next     waits (poll on an eventfd the completion handler signals, in 100 ms slices) for
//            a completed request; converts its buffer into the slot; fills the metadata of
//            DESIGN.md §3 from the request's metadata: controls::SensorTimestamp (else the
//            buffer's time stamp, counted), controls::ExposureTime and AnalogueGain (else
//            flagged unknown and counted: vimc reports neither); sequence from the buffer,
//            64-bit and with gaps flagged; then reuses and requeues the request.
//
// Completed requests cross from libcamera's thread to the source thread through a lock-free
// ring of request indices; the handler never blocks. A camera that disconnects ends the stream
// (logged, counted; no re-acquire yet). Per frame our code allocates nothing, but requeueing
// does (Request::reuse() and Camera::queueRequest(), which posts a message to libcamera's
// pipeline thread): the source thread's count is about 5 per frame on this driver, measured in
// the HIL test, against 0 for V4L2.
//
// Thread-safety: FrameSource's (open/start on the owner's thread, next/stop on the source
// thread); stats() from any thread (relaxed counters).

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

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
  double gain = -1.0;     // >= 0: AnalogueGain, when the camera has it
  int timeout_ms = 1000;  // no frame for this long: counted as a timeout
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
  bool disconnected = false;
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

  [[nodiscard]] const LibcameraNegotiated& negotiated() const { return negotiated_; }
  [[nodiscard]] LibcameraStats stats() const;

  struct Impl;  // libcamera's objects (the .cpp)

 private:
  explicit LibcameraSource(std::unique_ptr<Impl> impl);

  std::unique_ptr<Impl> impl_;
  std::string name_;
  LibcameraNegotiated negotiated_;
};

}  // namespace lumaslam::drivers::libcam
