#pragma once
// Monocular direct visual odometry on photometrically corrected frames (DESIGN.md §5, issue 6):
// the pieces of src/slam/direct put together.
//
// Per frame (process()):
//   Initialising: the first frame is the reference; ORB tracks (the front end's, shared with
//     the calibration) that survive to a later frame give correspondences; once their median
//     flow is large enough, two-view geometry (two_view.h) gives the relative pose, which must
//     show parallax (a camera at rest or rotating in place never gives a map: it waits). The
//     reference's selected points are then traced along their epipolar lines into that frame
//     (immature_point.h), the ones found become the first active points, the two frames the
//     first two keyframes, and a window optimisation refines all of it. Scale: the median
//     depth of the triangulated features is 1.
//   Tracking: coarse-to-fine direct alignment (direct_tracker.h) against the window's points
//     projected into the newest keyframe, from a constant-velocity guess and a few others;
//     then every immature point of the window is traced into the frame.
//   Keyframe (DSO's rule): mean flow of the reference points under the new pose (translation
//     only, and full), the brightness change, or the alignment RMSE grown past twice that of
//     the first frame after the keyframe. A new keyframe: marginalise one when the window is
//     full (the oldest but the newest two, or any whose points the newest no longer sees),
//     activate immature points with tight depth intervals (and, while the window is still short
//     of points, optionally those whose depth hardly moves them in the last traced frame),
//     spread over the new keyframe, optimise the window, select new candidates in the new
//     keyframe.
//   Lost: the tracker's verdict. After max_lost_frames lost frames in a row the map is dropped
//     and initialisation starts again (a new, unrelated coordinate frame: counted in
//     reinitialisations; relocalisation is the loop-closure issue's).
//
// Outputs: per frame its pose relative to its reference keyframe (composed with that
// keyframe's final pose at the end, as DSO writes its trajectory), per keyframe its pose
// (updated while it is in the window), the marginalised points (the map).
//
// Two halves (DESIGN.md §2): the tracking of every frame (frame_tracker.h) and the mapping
// (this class: initialisation, keyframes, tracing, the window, the records). process() runs
// both on the calling thread, one frame after the other (synchronous, deterministic). Threaded:
// a FrameTracker on the tracking thread aligns each frame against the last reference() it
// adopted and map() takes its FrameTrack on the mapping thread; the mapping publishes a new
// reference after each keyframe, re-correction and re-initialisation (reference(), serial
// increasing), which the tracking thread copies (TrackingReference) and adopts. Frames the
// tracker aligned against an older keyframe are placed through that keyframe's latest pose; a
// frame that wants a keyframe becomes one only if it was tracked against the newest (else the
// tracker would start a burst of keyframes relative to a stale one); frames tracked before the
// tracker had the current map (just after initialisation) are tracked here.
//
// Memory: configure() allocates everything, bounded by the config (window, point stores,
// immature points per keyframe, trajectory, keyframe and map records); process() and map()
// allocate nothing.
//
// Thread-safety: thread-bound (the mapping thread).

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "core/error.h"
#include "core/pyramid.h"
#include "core/se3.h"
#include "slam/direct/direct_tracker.h"
#include "slam/direct/frame_tracker.h"
#include "slam/direct/gradient_pyramid.h"
#include "slam/direct/immature_point.h"
#include "slam/direct/pinhole.h"
#include "slam/direct/pixel_selector.h"
#include "slam/direct/two_view.h"
#include "slam/direct/window.h"
#include "slam/features/feature_tracker.h"

namespace lumaslam::photometric {
struct CorrectionTables;
}

namespace lumaslam::direct {

struct OdometryConfig {
  int levels = 5;
  DirectTrackerConfig tracker;
  WindowConfig window;
  SelectorConfig selector;  // target: candidates per keyframe
  TraceConfig trace;
  TwoViewConfig two_view;
  int active_points = 2000;  // wanted in the window
  int optimize_iterations = 6;
  // Frame tracking with the whole pattern per point (else its centre pixel, DSO's choice).
  bool track_full_pattern = false;
  // Keyframe rule (DSO's weights): w_t sqrt(mean |flow_t|^2) + w_rt sqrt(mean |flow|^2) scaled
  // to 640x480 (times 1120 / (w + h)), + w_a |a| > 1, or RMSE > factor x the first after it.
  double kf_weight_t = 0.04;
  double kf_weight_rt = 0.02;
  double kf_weight_affine = 2.0;
  double kf_rmse_factor = 2.0;
  // Activation: an immature point qualifies when its last trace was good (or skipped with a
  // bounded interval), quality >= min_quality and (max - min) / mid <= max_relative_interval.
  float min_quality = 2.0F;
  float max_relative_interval = 0.5F;
  // Second pass, only while the window is short of active_points after the first: a point
  // also qualifies when its last trace left it within max_pixel_interval px along the epipolar
  // line (ImmaturePoint::lastPixelInterval, DSO's activation test), however wide its interval.
  // In a pan the new part of the view has no parallax yet, so no tight interval, and the window
  // empties; such points project the same at any depth in that view, and the window
  // optimisation refines their depth once the baseline grows. 0: off (the default preset:
  // measured worse there, docs/DIRECT.md), 8 in the embedded preset.
  float max_pixel_interval = 0.0F;
  // Initialisation.
  float init_min_flow = 0.02F;  // median track flow, fraction of (w + h)
  int init_min_tracks = 60;
  int init_min_points = 200;  // traced points needed to start
  int init_max_frames = 90;   // the reference is renewed after this many frames
  // Frames waiting for parallax kept (level-0 image each) and tracked once the map exists, so
  // that the trajectory starts at the reference; beyond it the oldest stay untracked.
  int init_buffer_frames = 30;
  // Waiting frames tracked per map() call once the map has enough keyframes (0: all in the one
  // call). At a camera's pace a catch-up of ~20 ms per frame at 640x480 in one call overran the
  // ring in front of the mapping (18 frames: ~400 ms). The poses are the same either way: every
  // waiting frame is tracked against the copy of the first keyframe taken when the catch-up
  // starts (the rest is tracked at once before that keyframe can leave the window).
  int init_catchup_per_map = 2;
  int max_lost_frames = 10;
  // The other motion guesses are tried when the constant-velocity one is lost or its RMSE is
  // above this factor times the last frame's.
  double retry_rmse_factor = 1.5;
  // Affine brightness: calibrated frames (normalised by exposure) have a = b = 0; prior weights
  // per residual pixel when `calibrated`, free otherwise.
  bool calibrated = true;
  double affine_prior_a = 1e6;
  double affine_prior_b = 1.0;
  // Record sizes (bounded memory): frames, keyframes, map points.
  int max_frames = 100000;
  int max_keyframes = 20000;
  int max_map_points = 1000000;
  // The odometry runs on the frames' pyramid level raw_downscale (0: full resolution, 1: half;
  // width/height/camera given to configure() are that level's), while setRawFrame() gets the
  // camera's full-resolution image: re-correction rectifies it and averages 2x2 as the pyramid
  // does, so a re-corrected keyframe equals what the frame path made of it.
  int raw_downscale = 0;
};

enum class OdometryState : std::uint8_t { Initializing = 0, Tracking, Lost };
const char* toString(OdometryState s);

struct FrameRecord {
  std::int64_t frame = -1;
  std::int64_t t_ns = 0;
  std::int32_t keyframe = -1;  // index into keyframes(); -1 when not tracked
  SE3d T_f_kf;                 // frame pose relative to its keyframe
};

struct KeyframeRecord {
  std::int64_t frame = -1;
  std::int64_t t_ns = 0;
  SE3d T_cw;                 // latest estimate (final once marginalised)
  std::int32_t segment = 0;  // map segment (increases at each re-initialisation)
};

struct OdometryCounters {
  std::uint64_t frames = 0;
  std::uint64_t tracked = 0;
  std::uint64_t lost = 0;
  std::uint64_t initializing = 0;  // frames spent waiting for parallax
  std::uint64_t keyframes = 0;
  std::uint64_t reinitializations = 0;
  std::uint64_t marginalized_points = 0;
  std::uint64_t map_points_dropped = 0;  // beyond max_map_points
  std::int64_t initialized_at_frame = -1;
  std::uint64_t init_attempts = 0;
  std::uint64_t init_frames_tracked = 0;  // waiting frames tracked after initialisation
  std::uint64_t activated = 0;
  std::uint64_t activated_by_pixel_interval = 0;  // of which in the second pass
  std::uint64_t optimizations = 0;
  std::uint64_t recorrections = 0;       // window re-corrected with new photometric tables
  std::uint64_t tracked_by_mapping = 0;  // map(): the tracker did not have the map yet
  std::uint64_t keyframes_declined = 0;  // wanted, but tracked against an older keyframe
  std::uint64_t traces_skipped = 0;      // map(skip_trace): the mapping was behind
  double last_rmse = 0.0;
};

// Time spent per part (steady clock), summed over the run.
struct OdometryTiming {
  std::int64_t track_ns = 0;        // direct alignment (this odometry's own tracker)
  std::int64_t trace_ns = 0;        // immature point tracing
  std::int64_t keyframe_ns = 0;     // keyframe: marginalisation, activation, window optimisation
  std::int64_t marginalize_ns = 0;  // ... of which marginalisation
  std::int64_t activate_ns = 0;     // ... activation
  std::int64_t optimize_ns = 0;     // ... window optimisation
};

struct FrameResult {
  OdometryState state = OdometryState::Initializing;
  bool tracked = false;
  bool keyframe = false;
  SE3d T_cw;  // when tracked
  TrackResult track;
};

// The tracker's settings out of the odometry's.
FrameTrackerConfig frameTrackerConfig(const OdometryConfig& config);

class Odometry {  // NOLINT(clang-analyzer-optin.performance.Padding)
 public:
  Result<void> configure(const OdometryConfig& config, const Pinhole& camera, int width,
                         int height);

  // One frame: its corrected pyramid (level 0 = rectified image) and the ORB tracks of it;
  // tracked here, then mapped.
  FrameResult process(std::int64_t frame, std::int64_t t_ns, const PyramidF32& pyramid,
                      std::span<const features::TrackPoint> tracks);
  // The mapping half: one frame with what a FrameTracker on another thread made of it (its
  // reference adopted from reference()). skip_trace: the mapping is behind; a frame that is not
  // a keyframe is only recorded (its immature points are not traced into it).
  FrameResult map(std::int64_t frame, std::int64_t t_ns, const PyramidF32& pyramid,
                  std::span<const features::TrackPoint> tracks, const FrameTrack& track,
                  bool skip_trace = false);
  // The newest reference for a tracker; valid until the next map()/process()/recorrect().
  [[nodiscard]] const ReferenceView& reference() const { return reference_; }
  [[nodiscard]] std::uint64_t referenceSerial() const { return reference_.serial; }

  // How the next frames are corrected: calibrated (trusted tables, exposure-normalised) and the
  // tables' version. The brightness prior a = b = 0 applies between frames of one trusted
  // version only; otherwise (a, b) are free.
  void setFrameCorrection(bool calibrated, std::uint64_t tables_version);

  // The next frame's 8-bit image as the camera delivered it and the exposure scale its
  // correction used (I' = scale * lut[M] * invV(x)); kept with each keyframe so that recorrect()
  // can apply new tables to the window. Valid until process() returns; without it (the frames
  // are corrected elsewhere, e.g. tests), recorrect() cannot re-correct that keyframe.
  void setRawFrame(ImageView<const std::uint8_t> raw, float exposure_scale);
  // The photometric tables changed (the inline calibration published an estimate or its
  // validated result): every window keyframe is corrected again from its raw image with `tables`
  // (the ones the next frame was corrected with), its points re-sampled, the brightness
  // parameters restarted, so that tracking and the window never compare images corrected with
  // different tables. Call before process() of the first frame with the new tables.
  // Allocation-free. Returns the keyframes re-corrected.
  int recorrect(const photometric::CorrectionTables& tables, bool calibrated);

  [[nodiscard]] OdometryState state() const { return state_; }
  [[nodiscard]] const OdometryCounters& counters() const { return counters_; }
  [[nodiscard]] OdometryTiming timing() const {
    OdometryTiming t = timing_;
    t.track_ns = frame_tracker_.counters().track_ns;
    return t;
  }
  // In the order recorded: the frames that waited for parallax come after the first keyframes
  // (sort by time for a trajectory).
  [[nodiscard]] std::span<const FrameRecord> frames() const {
    return {frames_.data(), num_frames_};
  }
  [[nodiscard]] std::span<const KeyframeRecord> keyframes() const {
    return {keyframes_.data(), num_keyframes_};
  }
  // Marginalised points, then (after finish()) the window's.
  [[nodiscard]] std::span<const MapPoint> mapPoints() const { return {map_.data(), num_map_}; }
  [[nodiscard]] int activePoints() const { return window_.points(); }
  [[nodiscard]] const Window& window() const { return window_; }
  // Writes the window's keyframe poses into their records and its points into the map (end of
  // a run).
  void finish();
  // Camera-to-world pose of a recorded frame with its keyframe's latest pose.
  [[nodiscard]] SE3d worldPose(const FrameRecord& r) const;

 private:
  struct InitTrack {
    std::uint32_t id = 0;
    float x = 0.0F;
    float y = 0.0F;
  };
  struct SlotImmature {
    std::vector<ImmaturePoint> points;
    std::vector<std::uint8_t> alive;
    std::size_t count = 0;
    std::int32_t record = -1;  // keyframe record of the slot
  };

  FrameResult initialize(std::int64_t frame, std::int64_t t_ns, const PyramidF32& pyramid,
                         std::span<const features::TrackPoint> tracks);
  void startReference(std::int64_t frame, std::int64_t t_ns, const PyramidF32& pyramid,
                      std::span<const features::TrackPoint> tracks);
  FrameResult mapBuilt(std::int64_t frame, std::int64_t t_ns, const PyramidF32& pyramid,
                       std::span<const features::TrackPoint> tracks, const FrameTrack& track,
                       bool skip_trace, bool own_track);
  FrameResult mapTracked(std::int64_t frame, std::int64_t t_ns, const PyramidF32& pyramid,
                         const FrameTrack& ft, bool skip_trace);
  void publishReference();
  void selectCandidates(int slot, const PyramidF32& pyramid);
  void makeKeyframe(std::int64_t frame, std::int64_t t_ns, const SE3d& T_cw,
                    const AffineBrightness& affine, const PyramidF32& pyramid);
  void activatePoints(int new_slot);
  // The activation test: a bounded, unambiguous, tight inverse-depth interval.
  [[nodiscard]] bool readyToActivate(const ImmaturePoint& p, bool relaxed) const;
  void marginalizeOne();
  void marginalizeSlot(int slot);
  void bufferInitFrame(std::int64_t frame, std::int64_t t_ns, const PyramidF32& pyramid);
  // Tracks up to max_frames (0: all) of the frames that waited for the initialisation, starting
  // the catch-up first when one is pending.
  void trackBufferedInitFrames(std::size_t max_frames);
  void beginInitCatchUp();
  int addKeyframeRecord(std::int64_t frame, std::int64_t t_ns, const SE3d& T_cw);
  void recordFrame(std::int64_t frame, std::int64_t t_ns, std::int32_t kf, const SE3d& T_f_kf);
  void resetMap();
  [[nodiscard]] bool brightnessFixed(int slot) const;
  void stampSlot(int slot);
  void updateWindowPrior();

  OdometryConfig config_;
  Pinhole camera_;
  int width_ = 0;
  int height_ = 0;
  OdometryState state_ = OdometryState::Initializing;
  OdometryCounters counters_;
  OdometryTiming timing_;
  std::uint64_t tables_version_ = 0;
  std::array<bool, kMaxWindow> slot_calibrated_{};
  std::array<std::uint64_t, kMaxWindow> slot_version_{};
  // Each window keyframe's raw image and exposure scale (recorrect()).
  std::array<ImageU8, kMaxWindow> slot_raw_;
  std::array<float, kMaxWindow> slot_scale_{};
  std::array<bool, kMaxWindow> slot_has_raw_{};
  ImageView<const std::uint8_t> frame_raw_;
  float frame_scale_ = 1.0F;
  bool frame_has_raw_ = false;
  PyramidF32 recorrect_pyramid_;
  PyramidF32 recorrect_full_;  // raw_downscale 1: the full-resolution rectified image, halved

  FrameTracker frame_tracker_;  // process(), and map() for frames tracked before the map existed
  DirectTracker init_tracker_;  // the frames that waited for parallax
  Window window_;
  PixelSelector selector_;
  GradientPyramid frame_gp_;
  std::vector<Candidate> candidates_;
  std::array<SlotImmature, kMaxWindow> immature_;
  std::vector<ReferencePoint> ref_points_;
  int num_ref_points_ = 0;
  std::vector<std::uint8_t> occupancy_;
  int occ_cell_ = 8;
  int occ_w_ = 0;
  int occ_h_ = 0;

  // Initialisation.
  bool have_init_ref_ = false;
  std::int64_t init_ref_frame_ = -1;
  std::int64_t init_ref_t_ = 0;
  std::vector<InitTrack> init_ref_tracks_;
  std::size_t num_init_ref_tracks_ = 0;
  std::vector<Eigen::Vector2d> init_x1_;
  std::vector<Eigen::Vector2d> init_x2_;
  std::vector<float> flow_scratch_;
  std::vector<ImageF32> init_images_;  // ring of waiting frames' level 0
  std::vector<std::pair<std::int64_t, std::int64_t>> init_frames_;  // (frame, t_ns) per entry
  std::vector<std::uint64_t> init_versions_;  // tables each entry was corrected with
  std::size_t init_buffer_start_ = 0;
  std::size_t init_buffer_count_ = 0;
  struct InitPending {
    int slot0 = -1;  // the first two keyframes' slots, -1: nothing pending
    std::int32_t rec0 = -1;
    int slot1 = -1;
    std::int64_t age = 0;  // frames between them
  } init_pending_;
  struct InitCatchUp {
    bool active = false;
    std::size_t next = 0;  // buffered frames done
    std::int32_t rec0 = -1;
    std::int64_t age = 0;
    Eigen::Matrix<double, 6, 1> xi = Eigen::Matrix<double, 6, 1>::Zero();  // log T_10
    SE3d T_prev;
    SE3d velocity;
    bool ref_calibrated = false;  // the reference's tables when init_tracker_ took it
    std::uint64_t ref_version = 0;
  } catchup_;
  PyramidF32 init_pyramid_;
  GradientPyramid init_gp_;
  TwoViewEstimator two_view_;
  TwoViewEstimator two_view_e_;  // essential matrix only

  // The reference published for tracking.
  int ref_slot_ = -1;   // the newest keyframe
  SE3d init_velocity_;  // motion per frame at initialisation
  std::uint64_t serial_ = 0;
  std::uint64_t epoch_ = 0;
  ReferenceView reference_;
  std::array<WindowPose, kMaxWindow> window_poses_{};
  int lost_in_row_ = 0;
  std::int32_t segment_ = 0;

  std::vector<FrameRecord> frames_;
  std::size_t num_frames_ = 0;
  std::vector<KeyframeRecord> keyframes_;
  std::size_t num_keyframes_ = 0;
  std::vector<MapPoint> map_;
  std::size_t num_map_ = 0;
};

}  // namespace lumaslam::direct
