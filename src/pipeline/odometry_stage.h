#pragma once
// The direct visual odometry on the tracking thread (DESIGN.md §2, §5), after the front end: it
// reads the frame's corrected pyramid and the front end's ORB tracks of the same frame and runs
// direct::Odometry (tracking, and in this synchronous build the mapping too: keyframes, window
// optimisation, marginalisation). A separate mapping thread is not in this build.
//
// Affine brightness: frames corrected with a validated or file calibration and normalised by
// their exposure have a = b = 0, so the odometry puts a prior on them; frames passed with the
// identity tables or a not yet validated estimate leave (a, b) free. The mode is taken per frame
// from the slot's correction flags.
//
// New tables (the inline calibration published an estimate or its validated result): with the
// photometric stage's table history (PhotometricConfig::keep_history), the first frame with the
// new version has the odometry re-correct its keyframes from their raw images with the same
// tables (direct::Odometry::recorrect) before it is tracked, then releases the older versions.
//
// Thread-safety: thread-bound (the tracking thread); read the results after the Runner joined.

#include <atomic>
#include <cstdint>
#include <vector>

#include "core/error.h"
#include "pipeline/frontend_stage.h"
#include "pipeline/photometric_stage.h"
#include "pipeline/stage.h"
#include "slam/direct/odometry.h"

namespace lumaslam::pipeline {

struct OdometryStageConfig {
  direct::OdometryConfig odometry;
  direct::Pinhole camera;
  int width = 0;
  int height = 0;
  // The frames are normalised by exposure and corrected with a trusted calibration (file mode):
  // brightness prior on. false: decided per frame from the correction flags.
  bool trusted_calibration = false;
  // The stage that corrected the frames, configured with keep_history: the window is
  // re-corrected when the tables change. nullptr: it is not (tables that never change).
  PhotometricStage* photometric = nullptr;
  // 1: the odometry runs at half resolution, on the frames' pyramid level 1 (the embedded
  // preset; width and height must be even and the pool's pyramid must have a level 1); camera,
  // width and height above are the full resolution's. 0: full resolution.
  int downscale = 0;
  std::uint32_t max_tracks = 4096;  // ORB tracks per frame (scaled copies at half resolution)
};

class OdometryStage final : public Stage {
 public:
  // frontend: must track features (their positions travel with the slot, FrameSlot::tracks, and
  // the pool must carry them: FramePoolConfig::max_tracks). Allocates.
  Result<void> configure(const OdometryStageConfig& config, const FrontEndStage* frontend);

  [[nodiscard]] const char* name() const override { return "odometry"; }
  [[nodiscard]] const char* threadName() const override { return "tracking"; }
  StageResult process(FrameSlot& slot) override;

  // Set while the odometry needs ORB tracks (initialising); the front end reads it.
  [[nodiscard]] const std::atomic<bool>* tracksWanted() const { return &tracks_wanted_; }

  [[nodiscard]] direct::Odometry& odometry() { return odometry_; }
  [[nodiscard]] const direct::Odometry& odometry() const { return odometry_; }

 private:
  OdometryStageConfig config_;
  const FrontEndStage* frontend_ = nullptr;
  direct::Odometry odometry_;
  std::atomic<bool> tracks_wanted_{true};
  std::uint64_t version_ = 0;                 // tables of the last frame
  PyramidF32 half_;                           // downscale 1: level 1 of the frame and below
  std::vector<features::TrackPoint> tracks_;  // downscale 1: tracks in half-resolution pixels
};

}  // namespace lumaslam::pipeline
