#pragma once
// `lumaslam sim`: photometrically realistic synthetic sequences with exact truth.
//
// A SimConfig (from a named preset, then overridden by the command line) fixes everything; the
// sequence is deterministic in it (same config + seed -> same files on the same target).
// Simulator renders frames in order (the auto-exposure has state); writeSequence() writes a
// TUM monoVO folder (DESIGN.md §8) plus groundtruth.txt and truth.json, staged in a temporary
// sibling folder and renamed into place at the end, so an interrupted run leaves nothing
// half-written.
//
// Presets: const, autoexp, lowtex, fast, dark, loop (presetNames(); docs/SIMULATION.md).
//
// Thread-safety: a Simulator is thread-bound.

#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/camera_spec.h"
#include "core/error.h"
#include "core/image.h"
#include "core/se3.h"
#include "photometric/response.h"
#include "photometric/vignette.h"
#include "sim/path.h"
#include "sim/renderer.h"
#include "sim/scene.h"
#include "sim/sensor.h"

namespace lumaslam::sim {

struct SimConfig {
  std::string preset = "const";
  std::uint64_t seed = 1;
  int frames = 300;
  int width = 640;
  int height = 480;
  double fps = 30.0;
  double hfov_deg = 80.0;
  double t0_s = 1000.0;  // timestamp of frame 0
  // Response source: "auto" (EMoR from the data folder if present, else built-in), "builtin",
  // "emor", or a path to a 256-value inverse-response table (pcalib.txt / ShutTUM gamma.txt).
  std::string response = "auto";
  std::string data_dir;  // where emor/emor.txt is looked for ("" = default search)
  double vignette_corner_min = 0.4;
  double vignette_corner_max = 0.7;
  SceneConfig scene;
  MotionConfig motion;
  ExposureConfig exposure;
  SensorConfig sensor;
  RenderSettings render;
};

std::vector<std::string> presetNames();
// The preset's configuration for `seed` (frames, motion duration etc. at their defaults).
Result<SimConfig> presetConfig(const std::string& name, std::uint64_t seed);
// Re-derives what depends on frames/fps (motion duration) after overrides.
void finalizeConfig(SimConfig& config);

struct FrameInfo {
  int index = 0;
  double t_s = 0.0;
  double exposure_ms = 0.0;
  SE3d T_world_cam;
  double mean_grey = 0.0;
  int blur_samples = 1;
};

class Simulator {
 public:
  static Result<std::unique_ptr<Simulator>> create(const SimConfig& config);

  // Renders the next frame into `out` (8-bit); `radiance` (optional) receives the linear
  // radiance image it was made from.
  FrameInfo next(ImageU8& out, ImageF32* radiance = nullptr);
  [[nodiscard]] int nextIndex() const { return next_; }
  // ExposureConfig::Mode::External: the exposure of the frames from the next one on.
  void setNextExposureMs(double ms) { exposure_->setExternal(ms); }
  // The exposure of frame 0 (the camera's auto-exposure settled on the first view).
  [[nodiscard]] double initialExposureMs() const { return initial_exposure_ms_; }

  [[nodiscard]] const SimConfig& config() const { return config_; }
  [[nodiscard]] const Intrinsics& intrinsics() const { return k_; }
  [[nodiscard]] CameraSpec cameraSpec() const;
  [[nodiscard]] const photometric::Response& response() const { return response_; }
  [[nodiscard]] const photometric::VignetteModel& vignette() const { return vignette_; }
  [[nodiscard]] const Sensor& sensor() const { return *sensor_; }
  [[nodiscard]] const Scene& scene() const { return scene_; }
  [[nodiscard]] const CameraPath& path() const { return *path_; }
  [[nodiscard]] Renderer& renderer() { return *renderer_; }
  [[nodiscard]] double timeOf(int i) const { return static_cast<double>(i) / config_.fps; }
  [[nodiscard]] const std::string& responseSource() const { return response_source_; }
  [[nodiscard]] nlohmann::json truth() const;

 private:
  Simulator() = default;

  SimConfig config_;
  Intrinsics k_;
  photometric::Response response_;
  std::string response_source_;
  std::vector<double> emor_coeffs_;
  photometric::VignetteModel vignette_;
  Scene scene_;
  std::unique_ptr<CameraPath> path_;
  std::unique_ptr<Sensor> sensor_;
  std::unique_ptr<Renderer> renderer_;
  std::unique_ptr<ExposureController> exposure_;
  double initial_exposure_ms_ = 0.0;
  ImageF32 radiance_;
  int next_ = 0;
  int max_blur_samples_ = 1;
  double exposure_min_seen_ = 0.0;
  double exposure_max_seen_ = 0.0;
};

struct WriteOptions {
  std::string contact_sheet;   // PNG of 4 frames (optional)
  bool force = false;          // replace an existing non-empty output folder
  bool progress = false;       // progress line on stderr
  std::function<bool()> stop;  // polled per frame (SIGINT/SIGTERM)
};

struct WriteSummary {
  int frames = 0;
  double render_s = 0.0;  // rendering only (scene, sensor)
  double encode_s = 0.0;  // PNG encoding and writing
  double total_s = 0.0;
  std::string response_source;
};

Result<WriteSummary> writeSequence(const SimConfig& config, const std::string& out_dir,
                                   const WriteOptions& options);

// The truth of the frames `s` rendered, into the existing folder `dir`, each file atomically:
// times.txt (id, time, exposure), groundtruth.txt, camera.txt, pcalib.txt, vignette.png and
// truth.json (s.truth() with the keys of `extra` added). writeSequence() writes its folder with
// it; the sim source (`--source sim:`) writes the frames it rendered for the pipeline.
Result<void> writeTruthFiles(const Simulator& s, const std::vector<FrameInfo>& frames,
                             const std::string& dir, const nlohmann::json& extra);

}  // namespace lumaslam::sim
