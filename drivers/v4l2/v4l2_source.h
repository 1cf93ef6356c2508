#pragma once
// A V4L2 capture device behind pipeline::FrameSource (DESIGN.md §6, issue 7).
//
// open() negotiates everything that may allocate or fail for a configuration reason: the
// capabilities (single-planar video capture with streaming I/O), the input, the pixel format
// (kAutoOrder, or the one configured) at exactly the configured size, the frame rate, the
// exposure and gain controls, and `buffers` mmap buffers. start() queues them and streams.
//
// Per frame, next() polls for at most `poll_slice_ms` (so the Runner's shutdown stays prompt),
// dequeues, converts the buffer into the slot's 8-bit plane (pixel_format.h; a copy: the mmap
// buffer goes back to the driver at once, so no lifetime crosses the pipeline), reads exposure
// and gain back with VIDIOC_G_CTRL right after the dequeue, and requeues. No heap allocation:
// the buffers are mapped once, the controls are looked up at open().
//
// Metadata: sequence = the driver's v4l2_buffer.sequence, widened to 64 bits and continued
// across a reopen (a gap sets FlagDroppedBefore and counts the lost frames); t_sensor_ns = the
// buffer's timestamp when the driver says it is CLOCK_MONOTONIC (V4L2_BUF_FLAG_TIMESTAMP_
// MONOTONIC), else the dequeue time (counted as timestamps_substituted); exposure in µs from
// V4L2_CID_EXPOSURE_ABSOLUTE (100 µs units) or V4L2_CID_EXPOSURE times `exposure_unit_us` (its
// unit is the driver's: unknown unless configured), else FlagExposureUnknown; gain from
// V4L2_CID_ANALOGUE_GAIN or V4L2_CID_GAIN times `gain_scale` (driver units), else
// FlagGainUnknown. Read-back after DQBUF is the current control value, which a driver applies
// at a frame boundary of its own choosing: a value that changed in the last frame or two may
// belong to the next frame (docs/CAMERAS.md).
//
// Faults (drivers/common/recovery.h): EIO or ENODEV/ENXIO from an ioctl or POLLERR (a device
// that vanished), or `timeouts_before_reopen` poll slices of `timeout_ms` each without a
// frame, close the device and reopen it with backoff; next() returns NoFrame meanwhile, so the
// service keeps running and reports the state. A reopened device must offer the same format and
// size; past `max_reopen_attempts` (0 = never) the stream ends. Buffers the driver marks
// V4L2_BUF_FLAG_ERROR or delivers short are requeued and counted, not passed on.
//
// Thread-safety: thread-bound (FrameSource). stats() is a plain copy: read it on the source
// thread or after the run.

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "common/recovery.h"
#include "common/sequence.h"
#include "core/error.h"
#include "pipeline/frame_source.h"
#include "v4l2/pixel_format.h"

namespace lumaslam::pipeline {
struct FrameMeta;
}  // namespace lumaslam::pipeline

namespace lumaslam::drivers::v4l2 {

struct V4l2Config {
  std::string device;  // /dev/videoN
  int width = 640;
  int height = 480;
  std::string pixel_format = "auto";  // auto | GREY | Y10 | Y12 | Y16 | YUYV
  double fps = 30.0;                  // requested with VIDIOC_S_PARM when supported; 0 = leave
  int input = -1;                     // VIDIOC_S_INPUT index; -1 = leave the current one
  int buffers = 4;                    // mmap buffers (2..32)
  // Exposure: "auto" (V4L2_CID_EXPOSURE_AUTO aperture priority, if the device has it),
  // "manual" (exposure_us set once at open and after each reopen), "leave" (touch nothing).
  std::string exposure_mode = "leave";
  double exposure_us = 0.0;
  double exposure_unit_us = 0.0;  // µs per V4L2_CID_EXPOSURE unit; 0 = unknown (flagged)
  // Gain: < 0 leaves it (auto gain untouched); >= 0 turns auto gain off and sets it (driver units).
  double gain = -1.0;
  double gain_scale = 1.0;  // frame metadata analogue_gain = control value * gain_scale
  // How the per-frame exposure and gain are known: "read" (VIDIOC_G_CTRL after each DQBUF: the
  // control's current value) or "request" (the Request API: each buffer is queued with a
  // request carrying that frame's controls, and the values the driver applied to that frame are
  // read from the completed request; needs a driver with requests and its media device).
  std::string controls = "read";
  std::string media_device;  // request mode: "" = the video node's own (found in sysfs)
  int timeout_ms = 1000;     // no frame for this long is one timeout
  int timeouts_before_reopen = 3;
  int poll_slice_ms = 100;  // next() returns within about this (shutdown latency)
  RecoveryConfig recovery;
  std::uint32_t max_reopen_attempts = 0;  // per episode; 0 = keep trying (the service runs on)
};

struct V4l2Stats {
  std::uint64_t frames = 0;                  // delivered to the pipeline
  std::uint64_t gaps = 0;                    // sequence jumps
  std::uint64_t frames_lost = 0;             // frames missing in those jumps
  std::uint64_t buffer_errors = 0;           // V4L2_BUF_FLAG_ERROR
  std::uint64_t short_buffers = 0;           // bytesused below one frame
  std::uint64_t timeouts = 0;                // timeout_ms without a frame
  std::uint64_t io_errors = 0;               // EIO and other ioctl failures while streaming
  std::uint64_t device_lost = 0;             // ENODEV / ENXIO / POLLERR
  std::uint64_t timestamps_substituted = 0;  // non-monotonic driver clock: dequeue time used
  std::uint64_t exposure_unknown = 0;        // frames delivered without an exposure value
  std::uint64_t request_errors = 0;  // request mode: controls not set / not read per request
  RecoveryCounters recovery;
  DeviceState state = DeviceState::Closed;
};

// What open() found and chose (for the log, `lumaslam probe` and stats.json).
struct V4l2Negotiated {
  std::string driver;
  std::string card;
  std::string bus;
  PixelFormat format = PixelFormat::Grey;
  int width = 0;
  int height = 0;
  std::uint32_t bytes_per_line = 0;
  std::uint32_t size_image = 0;
  double fps = 0.0;  // what the driver reports after S_PARM; 0 = unknown
  int buffers = 0;
  std::string exposure_control;       // "exposure_absolute", "exposure", or "" (none)
  std::string gain_control;           // "analogue_gain", "gain", or ""
  bool monotonic_timestamps = false;  // known after the first frame
};

class V4l2Source final : public pipeline::FrameSource {
 public:
  // Opens and negotiates (see the header comment). Errors name the device and the problem.
  static Result<std::unique_ptr<V4l2Source>> open(const V4l2Config& config);
  ~V4l2Source() override;
  V4l2Source(const V4l2Source&) = delete;
  V4l2Source& operator=(const V4l2Source&) = delete;
  V4l2Source(V4l2Source&&) = delete;
  V4l2Source& operator=(V4l2Source&&) = delete;

  [[nodiscard]] const char* name() const override { return "v4l2"; }
  [[nodiscard]] int width() const override { return config_.width; }
  [[nodiscard]] int height() const override { return config_.height; }

  Result<void> start() override;
  Result<pipeline::SourceStatus> next(pipeline::FrameSlot& slot) override;
  void stop() override;
  // lumaslam's exposure control: in request mode with an exposure control of known unit, not
  // under the camera's own auto-exposure; a request goes into the buffers queued from then on.
  // next() requeues a frame's buffer before it returns the frame, so a request made after frame
  // n rides with the buffer requeued at frame n + 1, which the driver fills `buffers` later.
  [[nodiscard]] bool controlsExposure() const override;
  [[nodiscard]] int exposureLatencyFrames() const override { return config_.buffers + 1; }
  void requestExposure(double exposure_us) override { setNextControls(exposure_us, -1.0); }

  [[nodiscard]] const V4l2Negotiated& negotiated() const { return negotiated_; }
  [[nodiscard]] V4l2Stats stats() const;
  // The device's state, readable from any thread (the status/watchdog path).
  [[nodiscard]] DeviceState state() const { return state_.load(std::memory_order_relaxed); }

  // Sets a control by id now (tests and the probe tool; not for the per-frame path).
  Result<void> setControl(std::uint32_t id, std::int32_t value);
  // Request mode: the exposure (µs, <= 0 = unchanged) and gain (metadata units, < 0 =
  // unchanged) to put in the requests queued from now on, i.e. applied to the frames
  // `buffers` ahead (the exposure plan of a calibration). Source thread only; no allocation.
  void setNextControls(double exposure_us, double gain);
  // Request mode is active (the media device that was found, else "").
  [[nodiscard]] const std::string& mediaDevice() const { return media_path_; }
  Result<std::int32_t> getControl(std::uint32_t id) const;

 private:
  explicit V4l2Source(V4l2Config config);

  struct Buffer {
    void* data = nullptr;
    std::size_t length = 0;
  };
  static constexpr int kMaxBuffers = 32;

  Result<void> openDevice();  // open + negotiate + map; fills negotiated_ (first time) or checks
  Result<void> startStreaming();
  void closeDevice();
  Result<void> applyControlsChecked();
  void fault(const char* what, int err);
  bool tryRecover();
  void setState(DeviceState s);
  void readControls(pipeline::FrameMeta& m) const;
  Result<void> openRequests(std::uint32_t queue_caps);
  // Queues buffer `index` (with its request in request mode); returns 0 or the errno.
  int queueBuffer(std::uint32_t index, bool fresh_request);
  bool readControlsFromRequest(std::uint32_t index, pipeline::FrameMeta& m);

  V4l2Config config_;
  V4l2Negotiated negotiated_;
  bool first_open_done_ = false;
  int fd_ = -1;
  std::array<Buffer, kMaxBuffers> buffers_{};
  int num_buffers_ = 0;
  int media_fd_ = -1;
  std::array<int, kMaxBuffers> request_fds_{};
  int num_requests_ = 0;
  std::string media_path_;
  double next_exposure_us_ = 0.0;
  double next_gain_ = -1.0;
  bool streaming_ = false;
  Recovery recovery_;
  std::atomic<DeviceState> state_{DeviceState::Closed};
  V4l2Stats stats_;
  std::uint32_t exposure_cid_ = 0;
  double exposure_scale_us_ = 0.0;  // µs per unit of exposure_cid_; 0 = unknown
  std::uint32_t gain_cid_ = 0;
  // Sequence continuity: 64-bit output sequence = base_ + driver sequence.
  SequenceTracker sequence_;
  std::int64_t last_frame_ns_ = 0;
  int timeouts_in_row_ = 0;
};

}  // namespace lumaslam::drivers::v4l2
