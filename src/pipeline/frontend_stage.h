#pragma once
// The front half of tracking, on the tracking thread (DESIGN.md §2): builds the coarser pyramid
// levels from the rectified level 0, tracks ORB features on the raw 8-bit frame (the features the
// calibration and, later, the indirect SLAM share), and offers each frame with its tracks to the
// inline calibration (a copy into a preallocated record; never waits).
//
// Why features are tracked on the raw frame: the calibration needs the pixel values M the camera
// produced; FAST/BRIEF compare intensities locally, so a monotone response and a smooth vignette
// change little in what they find.
//
// Thread-safety: thread-bound (the tracking thread).

#include <atomic>
#include <cstdint>
#include <optional>
#include <span>

#include "core/error.h"
#include "core/image.h"
#include "pipeline/inline_calibration.h"
#include "pipeline/stage.h"
#include "slam/features/feature_tracker.h"

namespace lumaslam::pipeline {

struct FrontEndConfig {
  int width = 0;
  int height = 0;
  bool build_pyramid = true;
  // Offer frames to the calibration as if their exposure were unknown (tests the estimated-ratio
  // path on data that has metadata).
  bool ignore_exposure = false;
  // Track features (needed by the inline calibration; later by tracking itself).
  std::optional<features::TrackerConfig> tracker;
  // 1: with the inline calibration, features are tracked on the raw frame halved (2x2 box
  // mean; the embedded preset, whose SLAM runs at half resolution too), at about a quarter of
  // the full frame's cost. `tracker` is given for the full frame; the halving stands in for its
  // first pyramid levels (halvedTrackerConfig). Tracks are reported in full-frame pixels (the
  // slot's, for the SLAM) and with the full frame's level of the same scale (the
  // calibration's), which samples the full frame as before. Without a calibration nothing is
  // halved: the tracks then only initialise the SLAM, and the full frame's did that better.
  int downscale = 0;
};

// `full`, a tracker for a full frame, on the frame halved: the pyramid levels the halving
// covers (log 2 / log scale_factor, rounded) are dropped, and the level-0 grid cells halved so
// that features are as dense in the scene as before. The search radii (pixels of a track's
// level) stay: the same motion is half as many pixels, so the windows reach twice as far.
features::TrackerConfig halvedTrackerConfig(const features::TrackerConfig& full);
// Pyramid levels a halving stands for at this scale factor (4 at 1.2).
int levelsPerHalving(float scale_factor);

class FrontEndStage final : public Stage {
 public:
  // calibration: where frames and tracks are offered (nullptr: none). Allocates.
  Result<void> configure(const FrontEndConfig& config, CalibrationFeed* calibration);

  [[nodiscard]] const char* name() const override { return "frontend"; }
  [[nodiscard]] const char* threadName() const override { return "tracking"; }
  StageResult process(FrameSlot& slot) override;

  // A consumer downstream (the SLAM while it initialises) asks for tracks through this flag;
  // without the calibration, features are tracked only while it is set (nullptr: always).
  // Resuming after a pause starts new tracks (the old ones are stale).
  void setTracksWanted(const std::atomic<bool>* wanted) { tracks_wanted_ = wanted; }

  // Counters (tracking thread, or after join()).
  [[nodiscard]] std::uint64_t trackedFeatures() const { return tracked_features_; }
  [[nodiscard]] std::uint64_t trackingErrors() const { return tracking_errors_; }
  // 1: features are tracked on the frame halved (FrontEndConfig::downscale, with a calibration).
  [[nodiscard]] int downscale() const { return halved_ ? 1 : 0; }
  [[nodiscard]] bool tracking() const { return tracker_enabled_; }

 private:
  FrontEndConfig config_;
  bool tracker_enabled_ = false;
  // Hands a frame and its tracks to the calibration.
  void offer(const FrameSlot& slot, std::span<const features::Track> tracks);
  // Full-frame pixel coordinate of a tracked one (the pyramid's pixel-centre convention when
  // halved: half-frame pixel u covers full-frame pixels 2u and 2u + 1).
  [[nodiscard]] float toFullFrame(float v) const { return halved_ ? 2.0F * v + 0.5F : v; }

  features::FeatureTracker tracker_;  // on the frame, or on half_
  bool halved_ = false;
  ImageU8 half_;          // the raw frame halved
  int level_offset_ = 0;  // full-frame levels a halving stands for
  CalibrationFeed* calibration_ = nullptr;
  std::uint64_t tracked_features_ = 0;
  std::uint64_t tracking_errors_ = 0;
  const std::atomic<bool>* tracks_wanted_ = nullptr;
  bool paused_ = false;
};

}  // namespace lumaslam::pipeline
