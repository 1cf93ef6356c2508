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

#include "core/error.h"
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
};

class FrontEndStage final : public Stage {
 public:
  // calibration: where frames and tracks are offered (nullptr: none). Allocates.
  Result<void> configure(const FrontEndConfig& config, InlineCalibration* calibration);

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
  // The tracker's tracks() belong to the last processed frame (its tracking did not fail).
  [[nodiscard]] bool tracksOk() const { return tracks_ok_; }
  [[nodiscard]] const features::FeatureTracker* tracker() const {
    return tracker_enabled_ ? &tracker_ : nullptr;
  }

 private:
  FrontEndConfig config_;
  bool tracker_enabled_ = false;
  features::FeatureTracker tracker_;
  InlineCalibration* calibration_ = nullptr;
  std::uint64_t tracked_features_ = 0;
  std::uint64_t tracking_errors_ = 0;
  bool tracks_ok_ = false;
  const std::atomic<bool>* tracks_wanted_ = nullptr;
  bool paused_ = false;
};

}  // namespace lumaslam::pipeline
