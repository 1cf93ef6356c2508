#pragma once
// What tracking made of one frame: the result of the direct alignment (direct_tracker.h) and
// the FrameTrack a tracker hands to the mapping with the frame (frame_tracker.h). Small and
// trivially copyable: it travels in the frame slot between the two threads.

#include <cstdint>

#include "core/se3.h"

namespace lumaslam::direct {

struct AffineBrightness {
  double a = 0.0;  // I_t = e^a I_h + b
  double b = 0.0;
};

struct TrackResult {
  SE3d T_target_ref;
  AffineBrightness affine;
  double rmse = 0.0;  // grey levels, inliers at the finest level
  float inlier_fraction = 0.0F;
  int points_used = 0;  // finest level, in view
  int iterations = 0;   // all levels
  int hypothesis = -1;  // index of the initial guess that won
  bool ok = false;      // false: lost
};

enum class FrameTrackStatus : std::uint8_t { NoReference = 0, Tracked, Lost };

struct FrameTrack {
  FrameTrackStatus status = FrameTrackStatus::NoReference;
  bool wants_keyframe = false;  // the keyframe rule fired against ref_record
  std::int32_t ref_record = -1;
  std::uint64_t ref_epoch = 0;
  TrackResult track;  // T_target_ref and affine relative to ref_record
};

}  // namespace lumaslam::direct
