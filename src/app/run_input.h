#pragma once
// What `lumaslam run` reads from: a recorded dataset (through the DatasetPlayer) or a live
// camera (drivers/v4l2, drivers/libcamera), behind the one FrameSource interface, with what the
// rest of the run needs to know about it: the frame size, the camera intrinsics, the photometric
// files (if any) and a description for stats.json.
//
// A live camera's intrinsics come from a DSO camera.txt (`--camera` or the `camera:` key); the
// capture size is that file's unless v4l2.width/height say otherwise (then they must agree);
// pcalib.txt / vignette.png beside the camera file are its `--photometric file` calibration.
// With a `trigger:` mode the camera is wrapped in a TriggeredSource (GPIO trigger or strobe).
//
// Thread-safety: thread-bound (the run command's main thread; the source itself then runs on
// the Runner's source thread).

#include <cstddef>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "app/config.h"
#include "app/sim_source.h"
#include "app/source_spec.h"
#include "core/camera_spec.h"
#include "core/error.h"
#include "gpio/triggered_source.h"
#include "io/dataset.h"
#include "libcamera/libcamera_source.h"
#include "pipeline/dataset_player.h"
#include "pipeline/exposure_control.h"
#include "v4l2/v4l2_source.h"

namespace lumaslam::app {

struct RunInput {
  bool live = false;  // a camera: frames come at its pace (real time, drops instead of lag)
  std::string path;   // dataset folder or device node
  int width = 0;
  int height = 0;
  CameraSpec camera;
  io::PhotometricFiles live_photometric;  // a live source's (the dataset keeps its own)
  std::size_t frames_available = 0;       // dataset frames; 0 for a live source
  std::unique_ptr<io::Dataset> dataset;
  std::unique_ptr<pipeline::DatasetPlayer> player;
  std::unique_ptr<drivers::v4l2::V4l2Source> v4l2;
  std::unique_ptr<drivers::libcam::LibcameraSource> libcamera;
  std::unique_ptr<drivers::gpio::TriggeredSource> trigger;  // wraps the camera when configured
  std::unique_ptr<SimSource> sim;  // --source sim:...: the simulator as a camera

  [[nodiscard]] pipeline::FrameSource& source() const;
  [[nodiscard]] const io::PhotometricFiles& photometric() const {
    return dataset ? dataset->photometric() : live_photometric;
  }
  // The source's static facts (kind, path, size, format, ...), for stats.json "source".
  [[nodiscard]] nlohmann::json describe(const std::string& spec_text) const;
  // The driver's counters after the run (null for a dataset).
  [[nodiscard]] nlohmann::json driverStats() const;
  // The GPIO trigger/strobe counters after the run (null without one).
  [[nodiscard]] nlohmann::json triggerStats() const;
  // The trigger's settings and line (null without one).
  [[nodiscard]] nlohmann::json describeTrigger() const;
};

// The V4L2 settings of the config for `device`, at `width` x `height`.
drivers::v4l2::V4l2Config v4l2Config(const AppConfig& cfg, const std::string& device, int width,
                                     int height);

// The libcamera settings of the config for `camera` (id or index), at `width` x `height`.
drivers::libcam::LibcameraConfig libcameraConfig(const AppConfig& cfg, const std::string& camera,
                                                 int width, int height);

// The GPIO settings of the config; the trigger rate defaults to the camera's (fps).
drivers::gpio::TriggerConfig triggerConfig(const AppConfig& cfg, double fps);

// lumaslam's exposure control for the opened source (exposure_control.mode: lumaslam): its
// settings (the camera's frame rate, the driver's latency) and the exposure it starts from (the
// configured manual exposure or trigger pulse; 0: a quarter of the frame period). A Usage error
// naming the source and what it would need when the source cannot take a per-frame exposure.
struct ExposureControlSetup {
  pipeline::ExposureControlConfig config;
  double initial_us = 0.0;
};
Result<ExposureControlSetup> exposureControlSetup(const AppConfig& cfg, const RunInput& in);

// Opens the source. `camera_path` overrides the config's `camera:` key (empty: keep it).
Result<RunInput> openRunInput(const SourceSpec& spec, const AppConfig& cfg,
                              const std::string& camera_path, bool realtime);

}  // namespace lumaslam::app
