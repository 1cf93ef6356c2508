#pragma once
// The frame-rate half of the direct odometry (DESIGN.md §2 "tracking", §5): every frame is
// aligned against the newest keyframe the mapping has published (a reference), the motion model
// advanced, and the keyframe rule evaluated; the mapping half (odometry.h) does the rest.
//
// The reference: the mapping publishes one after each keyframe, re-correction or
// re-initialisation (ReferenceView: the keyframe's gradient pyramid, the window's points
// projected into it, its pose and brightness, and the latest pose of every window keyframe).
// adopt() takes it when its serial is newer. The frames the tracker has already aligned against
// the previous reference while the mapping worked carry over: the last frame's pose and
// brightness are re-expressed relative to the new reference through the two keyframes' latest
// world poses (DSO does the same); when the new reference is the last tracked frame itself they
// are the identity, which is the synchronous case.
//
// New photometric tables before the mapping has re-corrected the window: recorrectReference()
// corrects the reference's raw image with the frame's tables and rebuilds it, so a frame is
// never aligned against a keyframe corrected with other tables (a non-affine brightness map
// that (a, b) cannot absorb).
//
// Memory: configure() allocates; adopt(), recorrectReference() and track() allocate nothing.
//
// Thread-safety: thread-bound (the tracking thread, or the mapping thread in the synchronous
// odometry and for the frames it tracks itself).

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "core/error.h"
#include "core/image.h"
#include "core/pyramid.h"
#include "core/se3.h"
#include "slam/direct/direct_tracker.h"
#include "slam/direct/frame_track.h"
#include "slam/direct/gradient_pyramid.h"
#include "slam/direct/pinhole.h"
#include "slam/direct/residual.h"
#include "slam/direct/window.h"

namespace lumaslam::photometric {
struct CorrectionTables;
}

namespace lumaslam::direct {

struct FrameTrackerConfig {
  int levels = 5;
  DirectTrackerConfig tracker;  // levels, max_points and full_pattern set by configure()
  int max_points = 4000;        // reference points kept (the window's, projected)
  bool full_pattern = false;
  // Keyframe rule (see OdometryConfig).
  double kf_weight_t = 0.04;
  double kf_weight_rt = 0.02;
  double kf_weight_affine = 2.0;
  double kf_rmse_factor = 2.0;
  double retry_rmse_factor = 1.5;
  double affine_prior_a = 1e6;
  double affine_prior_b = 1.0;
  // The reference's raw image is at this level's resolution times 2^raw_downscale (0 or 1).
  int raw_downscale = 0;
};

// The latest pose and brightness of one window keyframe (by keyframe record).
struct WindowPose {
  std::int32_t record = -1;
  SE3d T_cw;
  AffineBrightness affine;
};

// The newest keyframe as the mapping has it. A view: valid while the mapping does not change
// its window (the synchronous odometry), or as long as the TrackingReference it came from.
struct ReferenceView {
  std::uint64_t serial = 0;  // publication counter, increasing; 0: nothing published
  std::uint64_t epoch = 0;   // map epoch: a re-initialisation starts a new one
  const GradientPyramid* pyramid = nullptr;  // nullptr: no map (initialising)
  std::span<const ReferencePoint> points;
  std::int32_t record = -1;  // keyframe record
  std::int64_t frame = -1;   // the keyframe's frame
  SE3d T_cw;
  AffineBrightness affine;  // absolute
  bool calibrated = false;  // corrected with trusted tables of `version`
  std::uint64_t version = 0;
  ImageView<const std::uint8_t> raw;  // empty: no raw image (cannot be re-corrected)
  float raw_scale = 1.0F;
  std::span<const WindowPose> window;
  SE3d velocity;  // motion per frame at the start of the epoch (initialisation)
};

// A published reference that owns its storage (the hand-over between threads: one per buffer of
// a TripleBuffer). allocate() at start-up; assign() copies without allocating.
struct TrackingReference {
  void allocate(int width, int height, int levels, int max_points, int raw_downscale);
  void assign(const ReferenceView& v);
  [[nodiscard]] ReferenceView view() const;

  ReferenceView meta;  // pointers/spans rebuilt by view()
  GradientPyramid pyramid;
  std::vector<ReferencePoint> points;
  std::size_t num_points = 0;
  ImageU8 raw;
  bool has_raw = false;
  bool has_pyramid = false;
  std::array<WindowPose, kMaxWindow> window{};
  std::size_t num_window = 0;
};

struct FrameTrackerCounters {
  std::uint64_t adopted = 0;       // references taken
  std::uint64_t carried_over = 0;  // ... of which the last frame was not the keyframe itself
  std::uint64_t recorrected = 0;   // references re-corrected here
  std::int64_t track_ns = 0;
};

// The direct alignment's settings out of the tracker's (levels, point store, pattern).
DirectTrackerConfig directTrackerConfig(const FrameTrackerConfig& config);

// Rectifies a raw keyframe image with `tables` into out's level 0 and rebuilds out; with
// downscale 1 at full resolution into `full` (2 levels) first and halved as the frames'
// pyramid does, so that the result equals what the frame path made of it.
void correctRaw(ImageView<const std::uint8_t> raw, const photometric::CorrectionTables& tables,
                float scale, int downscale, PyramidF32& full, PyramidF32& out);

class FrameTracker {  // NOLINT(clang-analyzer-optin.performance.Padding)
 public:
  Result<void> configure(const FrameTrackerConfig& config, const Pinhole& camera, int width,
                         int height);

  // Takes `ref` if its serial is newer than the one held (cheap otherwise).
  void adopt(const ReferenceView& ref);
  // How the next frames are corrected (see Odometry::setFrameCorrection).
  void setFrameCorrection(bool calibrated, std::uint64_t tables_version);
  // The reference corrected again from its raw image with `tables` (the next frame's); false
  // when it has no raw image. Call when the frame's version differs from referenceVersion().
  bool recorrectReference(const photometric::CorrectionTables& tables, bool calibrated);

  // One frame (its gradient pyramid at the configured size).
  FrameTrack track(std::int64_t frame, const GradientPyramid& frame_gp);

  [[nodiscard]] bool hasReference() const { return has_ref_; }
  [[nodiscard]] std::uint64_t referenceVersion() const { return ref_version_; }
  [[nodiscard]] std::uint64_t serial() const { return serial_; }
  [[nodiscard]] const FrameTrackerCounters& counters() const { return counters_; }

 private:
  bool needKeyframe(const TrackResult& tr) const;
  [[nodiscard]] bool brightnessFixed() const;

  FrameTrackerConfig config_;
  Pinhole camera_;
  int width_ = 0;
  int height_ = 0;
  DirectTracker tracker_;
  FrameTrackerCounters counters_;

  // The reference.
  bool has_ref_ = false;
  std::uint64_t serial_ = 0;
  std::uint64_t epoch_ = 0;
  std::int32_t ref_record_ = -1;
  SE3d T_ref_w_;
  AffineBrightness ref_affine_;
  bool ref_calibrated_ = false;
  std::uint64_t ref_version_ = 0;
  std::vector<ReferencePoint> ref_points_;
  std::size_t num_ref_points_ = 0;
  ImageU8 ref_raw_;
  bool ref_has_raw_ = false;
  float ref_raw_scale_ = 1.0F;
  PyramidF32 scratch_;       // re-correction
  PyramidF32 scratch_full_;  // ... at full resolution (raw_downscale 1)
  GradientPyramid scratch_gp_;

  // The frames.
  bool frame_calibrated_ = false;
  std::uint64_t frame_version_ = 0;
  std::uint64_t last_tables_version_ = 0;
  std::int64_t last_frame_ = -1;  // the last frame seen (tracked or not)
  SE3d T_last_ref_;               // last tracked frame relative to the reference
  SE3d T_velocity_;               // last frame relative to the one before
  AffineBrightness last_affine_;  // relative to the reference
  double first_rmse_ = -1.0;      // first tracked frame after the reference
  double last_rmse_ = -1.0;
  std::array<SE3d, 16> guesses_;
};

}  // namespace lumaslam::direct
