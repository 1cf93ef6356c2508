#pragma once
// `--source sim:PRESET[:SEED[:FRAMES]]`: the simulator (src/sim) as a live camera, rendering each
// frame when the pipeline asks for it. Unlike a sequence written by `lumaslam sim` it can be
// driven: with lumaslam's exposure control (exposure_control.mode: lumaslam) each frame is
// rendered with the exposure last requested (clamped to the frame period), so the closed loop of
// auto-exposure, calibration sweep and inline calibration runs as it would on a camera that
// takes per-frame exposures; otherwise the preset's own exposure (its auto-exposure).
//
// Frames come as fast as they render (no pacing); the run replays them like a dataset. What the
// recording of a `lumaslam sim` folder holds is written by writeTruth() after the run:
// groundtruth.txt, times.txt (the exposures the frames got), camera.txt, pcalib.txt, vignette.png
// and truth.json, so that `lumaslam eval --gt DIR --calib ...` scores the run.
//
// Rendering allocates (the renderer's scratch), on the source thread: a simulation tool, not a
// camera; stats.json's allocation figures count it.
//
// Thread-safety: like every FrameSource; writeTruth() after the run.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/error.h"
#include "io/dataset.h"
#include "io/trajectory.h"
#include "pipeline/frame_source.h"
#include "sim/simulator.h"

namespace lumaslam::app {

struct SimSourceSpec {
  std::string preset;
  std::uint64_t seed = 1;
  int frames = 0;  // 0: the preset's
};
// "autoexp", "autoexp:2", "autoexp:2:600".
Result<SimSourceSpec> parseSimSourceSpec(const std::string& text);

class SimSource final : public pipeline::FrameSource {
 public:
  // `external_exposure`: the exposure comes from requestExposure() (lumaslam's control).
  static Result<std::unique_ptr<SimSource>> create(const SimSourceSpec& spec,
                                                   bool external_exposure);

  [[nodiscard]] const char* name() const override { return "sim"; }
  [[nodiscard]] int width() const override { return sim_->config().width; }
  [[nodiscard]] int height() const override { return sim_->config().height; }
  Result<void> start() override { return ok(); }
  Result<pipeline::SourceStatus> next(pipeline::FrameSlot& slot) override;
  void stop() override {}
  [[nodiscard]] bool controlsExposure() const override { return external_; }
  void requestExposure(double exposure_us) override { requested_us_ = exposure_us; }

  [[nodiscard]] const sim::Simulator& simulator() const { return *sim_; }
  [[nodiscard]] int frames() const { return sim_->config().frames; }
  // The true calibration, as a dataset's pcalib.txt / vignette.png would give it.
  [[nodiscard]] io::PhotometricFiles truePhotometric() const;
  // The truth of the frames rendered so far into `dir` (created; each file written atomically).
  Result<void> writeTruth(const std::string& dir) const;

 private:
  SimSource(std::unique_ptr<sim::Simulator> sim, bool external);

  std::unique_ptr<sim::Simulator> sim_;
  bool external_ = false;
  double requested_us_ = 0.0;
  std::vector<sim::FrameInfo> rendered_;  // reserved for the sequence's frames
};

}  // namespace lumaslam::app
