#pragma once
// The direct visual odometry as two pipeline stages (DESIGN.md §2, §5), after the front end:
//
//   ... ──► tracking (TrackingStage, "tracking" thread) ──ring──► mapping (MappingStage,
//           "mapping" thread)
//
// The tracking stage aligns every frame against the newest keyframe the mapping has published
// (direct::FrameTracker) and writes the result into the slot (FrameSlot::track); the mapping
// stage runs direct::Odometry::map() on it: initialisation, tracing, keyframes, the window
// optimisation and marginalisation, the records. After each keyframe (re-correction,
// re-initialisation) the mapping publishes a new reference through a triple buffer of
// preallocated copies (direct::TrackingReference); the tracking stage adopts the newest at the
// start of a frame. Lock-free and allocation-free on both sides.
//
// Modes (MappingMode):
//   Async: the tracking runs ahead of the mapping, aligning frames against the keyframe it has
//     while a newer one is being optimised (DSO's design). From a camera (DropOldest) it never
//     waits; when the mapping is behind by more than max_backlog frames, it records the frames
//     that are not keyframes without tracing its immature points into them (never a keyframe:
//     the keyframe rule keeps firing until one is made). Replaying a dataset as fast as
//     possible, the tracking would otherwise run a whole ring ahead, which no camera's pace
//     allows; there it waits when it is more than max_lead frames ahead. Not deterministic.
//   Sync: the tracking of a frame waits until the mapping has finished the previous one, so
//     every frame is tracked against exactly the reference a single thread would have; the
//     other stages still run in parallel. Deterministic: same input, same output, bit for bit
//     (with a fixed calibration). Only with a source that waits for space (a dataset replayed
//     as fast as possible): under DropOldest a frame the mapping never sees would stall it.
//
// Affine brightness: frames corrected with a validated or file calibration and normalised by
// their exposure have a = b = 0, so tracking and the window put a prior on them; frames passed
// with the identity tables or a not yet validated estimate leave (a, b) free. The mode is taken
// per frame from the slot's correction flags.
//
// New tables (the inline calibration published an estimate or its validated result): with the
// photometric stage's table history (PhotometricConfig::keep_history), the tracking stage
// re-corrects its reference keyframe whenever a frame's tables differ from the reference's (new
// tables, or a keyframe the mapping made of a frame from before them), and the mapping stage
// its whole window at the first frame of a new version (direct::Odometry::recorrect), from
// their raw images with that frame's tables before it is used; the mapping then releases the
// older versions (the tracking, ahead of it, only ever asks for versions not yet released).
//
// Thread-safety: each stage is thread-bound to its thread; read the results after the Runner
// joined.

#include <atomic>
#include <cstdint>
#include <vector>

#include "core/error.h"
#include "pipeline/frontend_stage.h"
#include "pipeline/photometric_stage.h"
#include "pipeline/stage.h"
#include "pipeline/triple_buffer.h"
#include "slam/direct/frame_tracker.h"
#include "slam/direct/odometry.h"

namespace lumaslam::pipeline {

enum class MappingMode : std::uint8_t { Async = 0, Sync };

struct OdometryStageConfig {
  direct::OdometryConfig odometry;
  direct::Pinhole camera;
  int width = 0;
  int height = 0;
  // The frames are normalised by exposure and corrected with a trusted calibration (file mode):
  // brightness prior on. false: decided per frame from the correction flags.
  bool trusted_calibration = false;
  // The stage that corrected the frames, configured with keep_history: the keyframes are
  // re-corrected when the tables change. nullptr: they are not (tables that never change).
  PhotometricStage* photometric = nullptr;
  // 1: the odometry runs at half resolution, on the frames' pyramid level 1 (the embedded
  // preset; width and height must be even and the pool's pyramid must have a level 1); camera,
  // width and height above are the full resolution's. 0: full resolution.
  int downscale = 0;
  std::uint32_t max_tracks = 4096;  // ORB tracks per frame (scaled copies at half resolution)
  MappingMode mode = MappingMode::Async;
  // Async: frames behind the tracking beyond which the mapping skips tracing (0: never).
  int max_backlog = 2;
  // Async: frames the tracking may run ahead of the mapping before it waits (-1: never waits,
  // the only choice under DropOldest). Sync is 0.
  int max_lead = -1;
};

class MappingStage final : public Stage {
 public:
  // frontend: must track features (their positions travel with the slot, FrameSlot::tracks, and
  // the pool must carry them: FramePoolConfig::max_tracks). Allocates.
  Result<void> configure(const OdometryStageConfig& config, const FrontEndStage* frontend);

  [[nodiscard]] const char* name() const override { return "mapping"; }
  [[nodiscard]] const char* threadName() const override { return "mapping"; }
  StageResult process(FrameSlot& slot) override;

  // Set while the odometry needs ORB tracks (initialising); the front end reads it.
  [[nodiscard]] const std::atomic<bool>* tracksWanted() const { return &tracks_wanted_; }

  [[nodiscard]] direct::Odometry& odometry() { return odometry_; }
  [[nodiscard]] const direct::Odometry& odometry() const { return odometry_; }
  [[nodiscard]] const OdometryStageConfig& config() const { return config_; }

  // The hand-over to the tracking stage.
  [[nodiscard]] pipeline::TripleBuffer<direct::TrackingReference>& references() {
    return references_;
  }
  // Sequence of the last frame mapped + 1 (0: none yet); read by the tracking stage.
  [[nodiscard]] std::uint64_t mappedUpTo() const {
    return mapped_up_to_.load(std::memory_order_acquire);
  }
  // Written by the tracking stage: sequence of the last frame it forwarded + 1.
  void setTrackedUpTo(std::uint64_t s) { tracked_up_to_.store(s, std::memory_order_release); }
  [[nodiscard]] std::uint64_t referencesPublished() const { return published_; }

 private:
  OdometryStageConfig config_;
  const FrontEndStage* frontend_ = nullptr;
  direct::Odometry odometry_;
  pipeline::TripleBuffer<direct::TrackingReference> references_;
  std::uint64_t published_serial_ = 0;
  std::uint64_t published_ = 0;
  std::atomic<bool> tracks_wanted_{true};
  std::atomic<std::uint64_t> mapped_up_to_{0};
  std::atomic<std::uint64_t> tracked_up_to_{0};
  std::uint64_t version_ = 0;                 // tables of the last frame
  PyramidF32 half_;                           // downscale 1: level 1 of the frame and below
  std::vector<features::TrackPoint> tracks_;  // downscale 1: tracks in half-resolution pixels
};

class TrackingStage final : public Stage {
 public:
  // The mapping stage it tracks for (configured first; same config). Allocates.
  Result<void> configure(MappingStage* mapping);

  [[nodiscard]] const char* name() const override { return "tracking"; }
  [[nodiscard]] const char* threadName() const override { return "tracking"; }
  StageResult process(FrameSlot& slot) override;

  [[nodiscard]] const direct::FrameTracker& tracker() const { return tracker_; }
  // Time spent waiting for the mapping (max_lead, sync), summed (ns).
  [[nodiscard]] std::int64_t waitedNs() const { return waited_ns_; }

 private:
  MappingStage* mapping_ = nullptr;
  direct::FrameTracker tracker_;
  direct::GradientPyramid gp_;
  PyramidF32 half_;
  std::uint64_t forwarded_up_to_ = 0;  // sequence of the last frame forwarded + 1
  std::int64_t waited_ns_ = 0;
};

}  // namespace lumaslam::pipeline
