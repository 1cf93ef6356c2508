#include "slam/direct/odometry.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "core/clock.h"
#include "photometric/correction.h"

namespace lumaslam::direct {

namespace {
// Keyframes in the window before the frames that waited for parallax are tracked.
constexpr int kInitFlushKeyframes = 4;

}  // namespace

const char* toString(OdometryState s) {
  switch (s) {
    case OdometryState::Initializing:
      return "initializing";
    case OdometryState::Tracking:
      return "tracking";
    case OdometryState::Lost:
      return "lost";
  }
  return "?";
}

Result<void> Odometry::configure(const OdometryConfig& config, const Pinhole& camera, int width,
                                 int height) {
  if (config.active_points < 1 || config.max_frames < 1 || config.max_keyframes < 2 ||
      config.max_map_points < 0 || config.init_min_tracks < 8 || config.max_lost_frames < 1 ||
      config.raw_downscale < 0 || config.raw_downscale > 1) {
    return usageError(
        "odometry: active_points, max_frames, max_keyframes, init_min_tracks (>= 8) and "
        "max_lost_frames must be positive, raw_downscale 0 or 1");
  }
  config_ = config;
  camera_ = camera;
  width_ = width;
  height_ = height;
  // The frames that waited for parallax are aligned with the same settings as every other.
  const FrameTrackerConfig ftc = frameTrackerConfig(config);
  if (auto r = init_tracker_.configure(directTrackerConfig(ftc), camera, width, height); !r) {
    return r;
  }
  if (auto r = frame_tracker_.configure(ftc, camera, width, height); !r) {
    return r;
  }
  frame_tracker_.setFrameCorrection(config.calibrated, 0);
  WindowConfig wc = config.window;
  wc.levels = config.levels;  // the tracker aligns against the newest keyframe's pyramid
  wc.max_points = std::max(wc.max_points, config.active_points + config.active_points / 2);
  wc.affine_prior_a = config.calibrated ? config.affine_prior_a : 0.0;
  wc.affine_prior_b = config.calibrated ? config.affine_prior_b : 0.0;
  config_.window = wc;
  if (auto r = window_.configure(wc, camera, width, height); !r) {
    return r;
  }
  if (auto r = selector_.configure(width, height, config.selector); !r) {
    return r;
  }
  frame_gp_.allocate(width, height, config.levels);
  init_images_.clear();
  init_images_.reserve(static_cast<std::size_t>(config.init_buffer_frames));
  for (int i = 0; i < config.init_buffer_frames; ++i) {
    init_images_.emplace_back(width, height);
  }
  init_frames_.assign(static_cast<std::size_t>(config.init_buffer_frames), {-1, 0});
  init_versions_.assign(static_cast<std::size_t>(config.init_buffer_frames), 0);
  init_buffer_count_ = 0;
  init_buffer_start_ = 0;
  init_pyramid_.allocate(width, height, config.levels);
  recorrect_pyramid_.allocate(width, height, config.levels);
  const int raw_w = width << config.raw_downscale;
  const int raw_h = height << config.raw_downscale;
  for (auto& r : slot_raw_) {
    r.resize(raw_w, raw_h);
  }
  if (config.raw_downscale > 0) {
    recorrect_full_.allocate(raw_w, raw_h, 2);
  }
  init_gp_.allocate(width, height, config.levels);
  const auto cand = static_cast<std::size_t>(config.selector.target) * 2;
  candidates_.assign(cand, Candidate{});
  for (auto& s : immature_) {
    s.points.assign(cand, ImmaturePoint{});
    s.alive.assign(cand, 0);
    s.count = 0;
  }
  ref_points_.assign(static_cast<std::size_t>(wc.max_points), ReferencePoint{});
  occ_cell_ = std::max(
      2, static_cast<int>(std::sqrt(static_cast<double>(width) * height / config.active_points)));
  occ_w_ = (width + occ_cell_ - 1) / occ_cell_;
  occ_h_ = (height + occ_cell_ - 1) / occ_cell_;
  occupancy_.assign(static_cast<std::size_t>(occ_w_) * occ_h_, 0);
  const std::size_t max_tracks = 4096;
  init_ref_tracks_.assign(max_tracks, InitTrack{});
  init_x1_.assign(max_tracks, Eigen::Vector2d::Zero());
  init_x2_.assign(max_tracks, Eigen::Vector2d::Zero());
  flow_scratch_.assign(max_tracks, 0.0F);
  TwoViewConfig e_only = config.two_view;
  e_only.homography_ratio = 2.0;  // never the homography
  if (!two_view_.configure(static_cast<int>(max_tracks), config.two_view) ||
      !two_view_e_.configure(static_cast<int>(max_tracks), e_only)) {
    return usageError("odometry: invalid two-view configuration");
  }
  frames_.assign(static_cast<std::size_t>(config.max_frames), FrameRecord{});
  keyframes_.assign(static_cast<std::size_t>(config.max_keyframes), KeyframeRecord{});
  map_.assign(static_cast<std::size_t>(config.max_map_points), MapPoint{});
  num_frames_ = 0;
  num_keyframes_ = 0;
  num_map_ = 0;
  counters_ = {};
  serial_ = 0;
  epoch_ = 0;
  resetMap();
  return {};
}

FrameTrackerConfig frameTrackerConfig(const OdometryConfig& config) {
  FrameTrackerConfig c;
  c.levels = config.levels;
  c.tracker = config.tracker;
  c.max_points = std::max(config.tracker.max_points, config.active_points * 2);
  c.full_pattern = config.track_full_pattern;
  c.kf_weight_t = config.kf_weight_t;
  c.kf_weight_rt = config.kf_weight_rt;
  c.kf_weight_affine = config.kf_weight_affine;
  c.kf_rmse_factor = config.kf_rmse_factor;
  c.retry_rmse_factor = config.retry_rmse_factor;
  c.affine_prior_a = config.affine_prior_a;
  c.affine_prior_b = config.affine_prior_b;
  c.raw_downscale = config.raw_downscale;
  return c;
}

void Odometry::publishReference() {
  ReferenceView& r = reference_;
  r = {};
  r.serial = ++serial_;
  r.epoch = epoch_;
  if (state_ == OdometryState::Initializing || ref_slot_ < 0) {
    frame_tracker_.adopt(r);  // no map
    return;
  }
  num_ref_points_ = window_.projectInto(ref_slot_, ref_points_);
  const WindowKeyframeState& kf = window_.keyframe(ref_slot_);
  const auto s = static_cast<std::size_t>(ref_slot_);
  r.pyramid = &window_.pyramid(ref_slot_);
  r.points = {ref_points_.data(), static_cast<std::size_t>(num_ref_points_)};
  r.record = static_cast<std::int32_t>(kf.id);
  r.frame = kf.id >= 0 ? keyframes_[static_cast<std::size_t>(kf.id)].frame : -1;
  r.T_cw = kf.T_cw;
  r.affine = kf.affine;
  r.calibrated = slot_calibrated_[s];
  r.version = slot_version_[s];
  if (slot_has_raw_[s]) {
    r.raw = slot_raw_[s].view();
    r.raw_scale = slot_scale_[s];
  }
  std::size_t n = 0;
  for (int o : window_.order()) {
    const WindowKeyframeState& k = window_.keyframe(o);
    window_poses_[n++] = {static_cast<std::int32_t>(k.id), k.T_cw, k.affine};
  }
  r.window = {window_poses_.data(), n};
  r.velocity = init_velocity_;
  frame_tracker_.adopt(r);
}

void Odometry::setFrameCorrection(bool calibrated, std::uint64_t tables_version) {
  config_.calibrated = calibrated;
  tables_version_ = tables_version;
  frame_tracker_.setFrameCorrection(calibrated, tables_version);
}

bool Odometry::brightnessFixed(int slot) const {
  const auto s = static_cast<std::size_t>(slot);
  return config_.calibrated && slot_calibrated_[s] && slot_version_[s] == tables_version_;
}

void Odometry::stampSlot(int slot) {
  const auto s = static_cast<std::size_t>(slot);
  slot_calibrated_[s] = config_.calibrated;
  slot_version_[s] = tables_version_;
  slot_has_raw_[s] = frame_has_raw_;
  if (frame_has_raw_) {
    copyPixels(frame_raw_, slot_raw_[s].view());
    slot_scale_[s] = frame_scale_;
  }
}

void Odometry::setRawFrame(ImageView<const std::uint8_t> raw, float exposure_scale) {
  // The keyframe stores are sized at the raw resolution (width_, height_ << raw_downscale).
  frame_has_raw_ = raw.width() == slot_raw_[0].width() && raw.height() == slot_raw_[0].height();
  frame_raw_ = raw;
  frame_scale_ = exposure_scale;
}

int Odometry::recorrect(const photometric::CorrectionTables& tables, bool calibrated) {
  int n = 0;
  for (int s : window_.order()) {
    const auto ss = static_cast<std::size_t>(s);
    if (!slot_has_raw_[ss]) {
      continue;
    }
    correctRaw(slot_raw_[ss].view(), tables, slot_scale_[ss], config_.raw_downscale,
               recorrect_full_, recorrect_pyramid_);
    window_.pyramid(s).build(recorrect_pyramid_);
    window_.refreshHost(s);
    SlotImmature& im = immature_[ss];
    for (std::size_t i = 0; i < im.count; ++i) {
      if (im.alive[i] != 0U) {
        im.points[i].resample(window_.pyramid(s), config_.tracker.gradient_weight_c);
      }
    }
    slot_calibrated_[ss] = calibrated;
    slot_version_[ss] = tables.version;
    ++n;
  }
  if (n == 0) {
    return 0;
  }
  ++counters_.recorrections;
  window_.forgetBrightness();
  if (ref_slot_ >= 0 && state_ != OdometryState::Initializing) {
    publishReference();  // the trackers follow (the one that tracked this frame already has)
  }
  spdlog::debug("odometry: {} keyframes re-corrected with tables version {} ({})", n,
                tables.version, calibrated ? "trusted" : "estimate");
  return n;
}

void Odometry::updateWindowPrior() {
  // The prior a = b = 0 holds only between frames corrected with the same trusted tables; a
  // window mixing tables (the calibration was just validated or re-estimated) stays free.
  bool fixed = true;
  for (int s : window_.order()) {
    fixed = fixed && brightnessFixed(s);
  }
  window_.setAffinePrior(fixed ? config_.affine_prior_a : 0.0,
                         fixed ? config_.affine_prior_b : 0.0);
}

void Odometry::resetMap() {
  window_.reset();
  init_pending_ = {};
  catchup_ = {};
  for (auto& s : immature_) {
    s.count = 0;
    s.record = -1;
  }
  state_ = OdometryState::Initializing;
  have_init_ref_ = false;
  ref_slot_ = -1;
  num_ref_points_ = 0;
  lost_in_row_ = 0;
  init_velocity_ = SE3d();
  ++epoch_;  // the trackers drop their reference
  publishReference();
}

int Odometry::addKeyframeRecord(std::int64_t frame, std::int64_t t_ns, const SE3d& T_cw) {
  if (num_keyframes_ >= keyframes_.size()) {
    return -1;
  }
  KeyframeRecord& r = keyframes_[num_keyframes_];
  r.frame = frame;
  r.t_ns = t_ns;
  r.T_cw = T_cw;
  r.segment = segment_;
  return static_cast<int>(num_keyframes_++);
}

void Odometry::recordFrame(std::int64_t frame, std::int64_t t_ns, std::int32_t kf,
                           const SE3d& T_f_kf) {
  ++counters_.tracked;
  if (num_frames_ >= frames_.size()) {
    return;
  }
  frames_[num_frames_++] = {frame, t_ns, kf, T_f_kf};
}

SE3d Odometry::worldPose(const FrameRecord& r) const {
  if (r.keyframe < 0) {
    return {};
  }
  return (r.T_f_kf * keyframes_[static_cast<std::size_t>(r.keyframe)].T_cw).inverse();
}

FrameResult Odometry::process(std::int64_t frame, std::int64_t t_ns, const PyramidF32& pyramid,
                              std::span<const features::TrackPoint> tracks) {
  frame_gp_.build(pyramid);
  FrameTrack ft;
  if (state_ != OdometryState::Initializing) {
    ft = frame_tracker_.track(frame, frame_gp_);
  }
  return mapBuilt(frame, t_ns, pyramid, tracks, ft, false, true);
}

FrameResult Odometry::map(std::int64_t frame, std::int64_t t_ns, const PyramidF32& pyramid,
                          std::span<const features::TrackPoint> tracks, const FrameTrack& track,
                          bool skip_trace) {
  frame_gp_.build(pyramid);
  return mapBuilt(frame, t_ns, pyramid, tracks, track, skip_trace, false);
}

FrameResult Odometry::mapBuilt(std::int64_t frame, std::int64_t t_ns, const PyramidF32& pyramid,
                               std::span<const features::TrackPoint> tracks,
                               const FrameTrack& track, bool skip_trace, bool own_track) {
  ++counters_.frames;
  FrameResult r;
  if (state_ == OdometryState::Initializing) {
    r = initialize(frame, t_ns, pyramid, tracks);
  } else if (!own_track &&
             (track.status == FrameTrackStatus::NoReference || track.ref_epoch != epoch_)) {
    // Tracked before the tracker had this map (just after an initialisation): tracked here.
    ++counters_.tracked_by_mapping;
    r = mapTracked(frame, t_ns, pyramid, frame_tracker_.track(frame, frame_gp_), skip_trace);
  } else {
    r = mapTracked(frame, t_ns, pyramid, track, skip_trace);
  }
  if (catchup_.active && config_.init_catchup_per_map > 0) {
    trackBufferedInitFrames(static_cast<std::size_t>(config_.init_catchup_per_map));
  }
  frame_has_raw_ = false;  // the view is the caller's, for this frame only
  return r;
}

void Odometry::selectCandidates(int slot, const PyramidF32& pyramid) {
  SlotImmature& s = immature_[static_cast<std::size_t>(slot)];
  s.count = 0;
  const int n = selector_.select(pyramid.level(0), {}, candidates_);
  const GradientPyramid& gp = window_.pyramid(slot);
  for (int i = 0; i < n && s.count < s.points.size(); ++i) {
    const Candidate& c = candidates_[static_cast<std::size_t>(i)];
    if (s.points[s.count].init(gp, c.x, c.y, config_.tracker.gradient_weight_c)) {
      s.alive[s.count] = 1;
      ++s.count;
    }
  }
}

void Odometry::startReference(std::int64_t frame, std::int64_t t_ns, const PyramidF32& pyramid,
                              std::span<const features::TrackPoint> tracks) {
  if (have_init_ref_ && num_keyframes_ > 0) {
    --num_keyframes_;  // the previous reference never became a keyframe
  }
  window_.reset();
  for (auto& s : immature_) {
    s.count = 0;
    s.record = -1;
  }
  const int rec = addKeyframeRecord(frame, t_ns, SE3d());
  const int slot = window_.addKeyframe(rec, SE3d(), {});
  std::swap(window_.pyramid(slot), frame_gp_);
  stampSlot(slot);
  immature_[static_cast<std::size_t>(slot)].record = rec;
  selectCandidates(slot, pyramid);
  num_init_ref_tracks_ = 0;
  for (const features::TrackPoint& t : tracks) {
    if (num_init_ref_tracks_ >= init_ref_tracks_.size()) {
      break;
    }
    init_ref_tracks_[num_init_ref_tracks_++] = {t.track_id, t.x, t.y};
  }
  std::sort(init_ref_tracks_.begin(),
            init_ref_tracks_.begin() + static_cast<std::ptrdiff_t>(num_init_ref_tracks_),
            [](const InitTrack& a, const InitTrack& b) { return a.id < b.id; });
  have_init_ref_ = true;
  init_pending_ = {};
  catchup_ = {};
  init_buffer_count_ = 0;
  init_buffer_start_ = 0;
  init_ref_frame_ = frame;
  init_ref_t_ = t_ns;
}

FrameResult Odometry::initialize(std::int64_t frame, std::int64_t t_ns, const PyramidF32& pyramid,
                                 std::span<const features::TrackPoint> tracks) {
  FrameResult res;
  res.state = OdometryState::Initializing;
  ++counters_.initializing;
  if (!have_init_ref_) {
    startReference(frame, t_ns, pyramid, tracks);
    return res;
  }
  // Correspondences with the reference by track id.
  std::size_t n = 0;
  const auto* begin = init_ref_tracks_.data();
  const auto* end = begin + num_init_ref_tracks_;
  for (const features::TrackPoint& t : tracks) {
    const auto* it = std::lower_bound(
        begin, end, t.track_id, [](const InitTrack& a, std::uint32_t id) { return a.id < id; });
    if (it == end || it->id != t.track_id || n >= init_x1_.size()) {
      continue;
    }
    init_x1_[n] = camera_.unproject(it->x, it->y).head<2>();
    init_x2_[n] = camera_.unproject(t.x, t.y).head<2>();
    flow_scratch_[n] = std::hypot(t.x - it->x, t.y - it->y);
    ++n;
  }
  const std::int64_t age = frame - init_ref_frame_;
  if (static_cast<int>(n) < config_.init_min_tracks || age > config_.init_max_frames) {
    // The reference is lost or stale (a camera at rest stays here for good: no map from no
    // parallax).
    startReference(frame, t_ns, pyramid, tracks);
    return res;
  }
  // Kept for tracking once the map exists (unless this frame becomes the second keyframe; then
  // it is dropped again below).
  bufferInitFrame(frame, t_ns, pyramid);
  const auto mid = static_cast<std::ptrdiff_t>(n / 2);
  std::nth_element(flow_scratch_.begin(), flow_scratch_.begin() + mid,
                   flow_scratch_.begin() + static_cast<std::ptrdiff_t>(n));
  const float median_flow = flow_scratch_[static_cast<std::size_t>(mid)];
  if (median_flow < config_.init_min_flow * static_cast<float>(width_ + height_)) {
    return res;
  }
  ++counters_.init_attempts;
  const TwoViewResult* tvp =
      &two_view_.estimate({init_x1_.data(), n}, {init_x2_.data(), n}, camera_.fx);
  if (!tvp->ok && tvp->model == TwoViewModel::Homography) {
    // At a small baseline a homography explains a 3-D scene about as well as the essential
    // matrix (the ratio rule then picks it) and its decomposition is two-fold ambiguous: the
    // essential matrix decides.
    tvp = &two_view_e_.estimate({init_x1_.data(), n}, {init_x2_.data(), n}, camera_.fx);
  }
  const TwoViewResult& tv = *tvp;
  if (!tv.ok) {
    spdlog::debug(
        "odometry: init frame {}: two-view refused: {} ({} tracks, flow {:.1f} px, model {}, "
        "inliers {}, good {} vs {}, SH {:.0f} SE {:.0f}, parallax {:.2f})",
        frame, tv.reason, n, median_flow, static_cast<int>(tv.model), tv.model_inliers,
        tv.best_good, tv.second_good, tv.score_homography, tv.score_essential,
        tv.median_parallax_deg);
    return res;
  }
  // Scale: median depth of the triangulated features = 1.
  for (std::size_t i = 0, k = 0; i < n; ++i) {
    if (tv.inlier[i] != 0U) {
      flow_scratch_[k++] = static_cast<float>(tv.points_1[i].z());
    }
  }
  const auto good = static_cast<std::size_t>(std::count(tv.inlier.begin(), tv.inlier.end(), 1));
  if (good < 8) {
    return res;
  }
  std::nth_element(flow_scratch_.begin(),
                   flow_scratch_.begin() + static_cast<std::ptrdiff_t>(good / 2),
                   flow_scratch_.begin() + static_cast<std::ptrdiff_t>(good));
  const double median_depth = flow_scratch_[good / 2];
  if (!(median_depth > 0.0)) {
    return res;
  }
  const SE3d T_21(tv.T_2_1.rotationMatrix(), tv.T_2_1.translation() / median_depth);

  // Trace the reference's candidates into this frame with the two-view pose.
  const int slot0 = window_.order()[0];
  SlotImmature& im = immature_[static_cast<std::size_t>(slot0)];
  TraceConfig trace = config_.trace;
  trace.max_search_px = std::max(trace.max_search_px, 3.0F * median_flow);
  int found = 0;
  for (std::size_t i = 0; i < im.count; ++i) {
    const TraceStatus st = im.points[i].trace(frame_gp_, camera_, T_21, {}, trace);
    if (st == TraceStatus::Good && im.points[i].bounded()) {
      ++found;
    }
  }
  if (found < config_.init_min_points) {
    spdlog::debug("odometry: init frame {}: only {} of {} points traced", frame, found, im.count);
    return res;
  }
  for (std::size_t i = 0; i < im.count; ++i) {
    ImmaturePoint& p = im.points[i];
    if (p.lastStatus() == TraceStatus::Good && p.bounded() &&
        window_.addPoint(slot0, p.u(), p.v(), p.idepth())) {
      im.alive[i] = 0;
    }
  }
  const std::int32_t rec0 = im.record;
  // This frame becomes the second keyframe: not one of the frames in between.
  init_buffer_count_ = init_buffer_count_ > 0 ? init_buffer_count_ - 1 : 0;
  const int rec1 = addKeyframeRecord(frame, t_ns, T_21);
  const int slot1 = window_.addKeyframe(rec1, T_21, {});
  std::swap(window_.pyramid(slot1), frame_gp_);
  stampSlot(slot1);
  immature_[static_cast<std::size_t>(slot1)].record = rec1;
  updateWindowPrior();
  ++counters_.optimizations;
  const OptimizeStats os = window_.optimize(config_.optimize_iterations * 2);
  counters_.last_rmse = os.rmseAfter();
  spdlog::info(
      "odometry: initialised at frame {} from frame {} ({} tracks, {} inliers, parallax {:.2f} "
      "deg, {} points traced); window rmse {:.2f}",
      frame, init_ref_frame_, n, tv.inliers, tv.median_parallax_deg, found, os.rmseAfter());
  for (int s : window_.order()) {
    keyframes_[static_cast<std::size_t>(window_.keyframe(s).id)].T_cw = window_.keyframe(s).T_cw;
  }
  selectCandidates(slot1, pyramid);
  ref_slot_ = slot1;
  const SE3d T_21_opt = window_.keyframe(slot1).T_cw * window_.keyframe(slot0).T_cw.inverse();
  init_velocity_ = SE3d::exp(T_21_opt.log() / static_cast<double>(std::max<std::int64_t>(1, age)));
  have_init_ref_ = false;
  state_ = OdometryState::Tracking;
  publishReference();
  counters_.initialized_at_frame = frame;
  counters_.keyframes += 2;
  // The reference frame and this one are tracked (their waits are not).
  counters_.initializing -= std::min<std::uint64_t>(counters_.initializing, 2);
  recordFrame(init_ref_frame_, init_ref_t_, rec0, SE3d());
  // The waiting frames are tracked once a few more keyframes have refined the first one's
  // depths (from the two-view baseline alone they are a few % off; measured: ATE 0.27 % instead
  // of 0.06 % on autoexp when tracked right away).
  init_pending_ = {slot0, rec0, slot1, age};
  recordFrame(frame, t_ns, rec1, SE3d());
  res.state = state_;
  res.tracked = true;
  res.keyframe = true;
  res.T_cw = window_.keyframe(slot1).T_cw;
  return res;
}

void Odometry::bufferInitFrame(std::int64_t frame, std::int64_t t_ns, const PyramidF32& pyramid) {
  if (init_images_.empty()) {
    return;
  }
  // A ring: when more frames wait than it holds, the oldest are overwritten (and stay untracked).
  const std::size_t cap = init_images_.size();
  const std::size_t idx = (init_buffer_start_ + init_buffer_count_) % cap;
  if (init_buffer_count_ == cap) {
    init_buffer_start_ = (init_buffer_start_ + 1) % cap;
  } else {
    ++init_buffer_count_;
  }
  copyPixels(pyramid.level(0), init_images_[idx].view());
  init_frames_[idx] = {frame, t_ns};
  init_versions_[idx] = tables_version_;
}

void Odometry::beginInitCatchUp() {
  const int slot0 = init_pending_.slot0;
  catchup_.active = true;
  catchup_.next = 0;
  catchup_.rec0 = init_pending_.rec0;
  catchup_.age = init_pending_.age;
  catchup_.xi =
      (window_.keyframe(init_pending_.slot1).T_cw * window_.keyframe(slot0).T_cw.inverse()).log();
  catchup_.T_prev = SE3d();  // the reference frame itself
  catchup_.velocity =
      SE3d::exp(catchup_.xi / static_cast<double>(std::max<std::int64_t>(1, catchup_.age)));
  catchup_.ref_calibrated = slot_calibrated_[static_cast<std::size_t>(slot0)];
  catchup_.ref_version = slot_version_[static_cast<std::size_t>(slot0)];
  init_pending_ = {};
  // Against the first keyframe and its points, from the pose interpolated along the two-view
  // motion (the frames lie between the two keyframes in time).
  num_ref_points_ = window_.projectInto(slot0, ref_points_);
  init_tracker_.setReference(window_.pyramid(slot0),
                             {ref_points_.data(), static_cast<std::size_t>(num_ref_points_)});
}

void Odometry::trackBufferedInitFrames(std::size_t max_frames) {
  if (!catchup_.active) {
    if (init_buffer_count_ == 0 || init_pending_.slot0 < 0) {
      return;
    }
    beginInitCatchUp();
  }
  const std::size_t cap = init_images_.size();
  const std::size_t end = max_frames == 0
                              ? init_buffer_count_
                              : std::min(init_buffer_count_, catchup_.next + max_frames);
  for (std::size_t k = catchup_.next; k < end; ++k) {
    const std::size_t idx = (init_buffer_start_ + k) % cap;
    const auto [frame, t_ns] = init_frames_[idx];
    init_pyramid_.build(init_images_[idx].view());
    init_gp_.build(init_pyramid_);
    const double f = static_cast<double>(frame - init_ref_frame_) /
                     static_cast<double>(std::max<std::int64_t>(1, catchup_.age));
    // Two guesses: the previous waiting frame's pose moved on by its velocity, and the pose
    // interpolated along the motion between the two keyframes.
    const std::array<SE3d, 2> guess = {catchup_.velocity * catchup_.T_prev,
                                       SE3d::exp(f * catchup_.xi)};
    AffinePrior prior;
    // Corrected with the tables the tracker's reference was (not older ones it was re-corrected
    // from).
    if (catchup_.ref_calibrated && init_versions_[idx] == catchup_.ref_version) {
      prior.weight_a = config_.affine_prior_a;
      prior.weight_b = config_.affine_prior_b;
    }
    const TrackResult tr = init_tracker_.trackBest(init_gp_, guess, {}, prior);
    if (tr.ok) {
      catchup_.velocity = tr.T_target_ref * catchup_.T_prev.inverse();
      catchup_.T_prev = tr.T_target_ref;
      recordFrame(frame, t_ns, catchup_.rec0, tr.T_target_ref);
      if (counters_.initializing > 0) {
        --counters_.initializing;
      }
      ++counters_.init_frames_tracked;
    }
  }
  catchup_.next = end;
  if (end >= init_buffer_count_) {
    catchup_ = {};
    init_buffer_count_ = 0;
    init_buffer_start_ = 0;
  }
}

FrameResult Odometry::mapTracked(std::int64_t frame, std::int64_t t_ns, const PyramidF32& pyramid,
                                 const FrameTrack& ft, bool skip_trace) {
  FrameResult res;
  const TrackResult& tr = ft.track;
  res.track = tr;
  if (ft.status != FrameTrackStatus::Tracked) {
    ++counters_.lost;
    ++lost_in_row_;
    state_ = OdometryState::Lost;
    res.state = state_;
    if (lost_in_row_ >= config_.max_lost_frames) {
      spdlog::warn("odometry: lost for {} frames at frame {}: re-initialising", lost_in_row_,
                   frame);
      ++counters_.reinitializations;
      ++segment_;
      resetMap();
      startReference(frame, t_ns, pyramid, {});
    }
    return res;
  }
  const std::int64_t t1 = monotonicNs();
  lost_in_row_ = 0;
  state_ = OdometryState::Tracking;
  // The reference keyframe's latest estimate (it may have moved, or left the window, since the
  // tracker aligned this frame against it).
  const auto ref_rec = ft.ref_record;
  const SE3d T_ref_w = keyframes_[static_cast<std::size_t>(ref_rec)].T_cw;
  AffineBrightness ref_abs;
  for (int s : window_.order()) {
    if (window_.keyframe(s).id == ref_rec) {
      ref_abs = window_.keyframe(s).affine;
    }
  }
  const SE3d T_fw = tr.T_target_ref * T_ref_w;
  const AffineBrightness f_abs = composeAffine(ref_abs, tr.affine);
  res.state = state_;
  res.tracked = true;
  res.T_cw = T_fw;
  // A keyframe only against the newest one: frames the tracker aligned against an older
  // reference while this thread made the newest want one too, but relative to the wrong one.
  if (ft.wants_keyframe && window_.keyframe(window_.newest()).id == ref_rec) {
    makeKeyframe(frame, t_ns, T_fw, f_abs, pyramid);
    timing_.keyframe_ns += monotonicNs() - t1;
    res.keyframe = true;
    recordFrame(frame, t_ns, immature_[static_cast<std::size_t>(ref_slot_)].record, SE3d());
    res.T_cw = window_.keyframe(ref_slot_).T_cw;
    return res;
  }
  if (ft.wants_keyframe) {
    ++counters_.keyframes_declined;
  }
  if (skip_trace) {
    ++counters_.traces_skipped;
  } else {
    // Every immature point of the window learns from this frame.
    for (int s : window_.order()) {
      SlotImmature& im = immature_[static_cast<std::size_t>(s)];
      const WindowKeyframeState& kf = window_.keyframe(s);
      const SE3d T_fh = T_fw * kf.T_cw.inverse();
      const AffineBrightness rel = relativeAffine(kf.affine, f_abs);
      for (std::size_t i = 0; i < im.count; ++i) {
        if (im.alive[i] == 0U) {
          continue;
        }
        const TraceStatus st = im.points[i].trace(frame_gp_, camera_, T_fh, rel, config_.trace);
        if (st == TraceStatus::Outlier || st == TraceStatus::OutOfBounds) {
          im.alive[i] = 0;
        }
      }
    }
    timing_.trace_ns += monotonicNs() - t1;
  }
  recordFrame(frame, t_ns, ref_rec, tr.T_target_ref);
  return res;
}

void Odometry::marginalizeSlot(int slot) {
  const WindowKeyframeState& kf = window_.keyframe(slot);
  if (kf.id >= 0) {
    keyframes_[static_cast<std::size_t>(kf.id)].T_cw = kf.T_cw;
  }
  const std::size_t room = map_.size() - num_map_;
  const int written = window_.marginalize(slot, {map_.data() + num_map_, room});
  num_map_ += static_cast<std::size_t>(written);
  counters_.marginalized_points += static_cast<std::uint64_t>(written);
  immature_[static_cast<std::size_t>(slot)].count = 0;
  immature_[static_cast<std::size_t>(slot)].record = -1;
}

void Odometry::marginalizeOne() {
  const auto order = window_.order();
  const int newest = window_.newest();
  int chosen = order[0];
  // A keyframe whose points the newest hardly sees any more goes first (DSO's rule).
  for (std::size_t i = 0; i + 2 < order.size(); ++i) {
    const int s = order[i];
    int hosted = 0;
    for (const WindowPoint& p : window_.pointStore()) {
      hosted += p.host == s ? 1 : 0;
    }
    const int seen = window_.pointsSeenIn(s, newest);
    if (hosted > 0 && seen < hosted / 20) {
      chosen = s;
      break;
    }
  }
  marginalizeSlot(chosen);
}

bool Odometry::readyToActivate(const ImmaturePoint& p, bool relaxed) const {
  const TraceStatus st = p.lastStatus();
  const float mid = p.idepth();
  return p.bounded() && (st == TraceStatus::Good || st == TraceStatus::Skipped) &&
         p.quality() >= config_.min_quality && mid > 0.0F &&
         ((p.idepthMax() - p.idepthMin()) <= config_.max_relative_interval * mid ||
          (relaxed && p.lastPixelInterval() <= config_.max_pixel_interval));
}

void Odometry::activatePoints(int new_slot) {
  std::fill(occupancy_.begin(), occupancy_.end(), 0);
  const int n_proj = window_.projectInto(new_slot, ref_points_);
  for (int i = 0; i < n_proj; ++i) {
    const ReferencePoint& p = ref_points_[static_cast<std::size_t>(i)];
    const int cx = static_cast<int>(p.u) / occ_cell_;
    const int cy = static_cast<int>(p.v) / occ_cell_;
    occupancy_[static_cast<std::size_t>(cy) * occ_w_ + cx] = 1;
  }
  const WindowKeyframeState& nk = window_.keyframe(new_slot);
  if (spdlog::should_log(spdlog::level::debug)) {
    int alive = 0;
    int bounded = 0;
    int ready = 0;
    int ready_relaxed = 0;
    std::array<int, 5> status{};  // per TraceStatus
    for (int s : window_.order()) {
      const SlotImmature& im = immature_[static_cast<std::size_t>(s)];
      for (std::size_t i = 0; i < im.count; ++i) {
        if (im.alive[i] == 0U) {
          continue;
        }
        const ImmaturePoint& p = im.points[i];
        ++alive;
        bounded += p.bounded() ? 1 : 0;
        ++status[static_cast<std::size_t>(p.lastStatus())];
        ready += readyToActivate(p, false) ? 1 : 0;
        ready_relaxed += readyToActivate(p, true) ? 1 : 0;
      }
    }
    spdlog::debug(
        "immature: alive {} bounded {} good {} skipped {} oob {} outlier {} badcond {} ready {} "
        "(relaxed {}), window {} points",
        alive, bounded, status[0], status[1], status[2], status[3], status[4], ready, ready_relaxed,
        window_.points());
  }
  const auto activate = [&](bool relaxed) {
    for (int s : window_.order()) {
      if (s == new_slot || window_.points() >= config_.active_points) {
        continue;
      }
      SlotImmature& im = immature_[static_cast<std::size_t>(s)];
      const SE3d T_nh = nk.T_cw * window_.keyframe(s).T_cw.inverse();
      for (std::size_t i = 0; i < im.count && window_.points() < config_.active_points; ++i) {
        if (im.alive[i] == 0U) {
          continue;
        }
        const ImmaturePoint& p = im.points[i];
        if (!readyToActivate(p, relaxed)) {
          continue;
        }
        const float mid = p.idepth();
        const Eigen::Vector3d X =
            T_nh * (camera_.unproject(p.u(), p.v()) / static_cast<double>(mid));
        if (X.z() <= 1e-6) {
          continue;
        }
        const double u = camera_.fx * X.x() / X.z() + camera_.cx;
        const double v = camera_.fy * X.y() / X.z() + camera_.cy;
        if (!(u >= 0.0 && v >= 0.0 && u < width_ && v < height_)) {
          continue;
        }
        const std::size_t cell =
            static_cast<std::size_t>(static_cast<int>(v) / occ_cell_) * occ_w_ +
            static_cast<std::size_t>(static_cast<int>(u) / occ_cell_);
        if (occupancy_[cell] != 0U) {
          continue;
        }
        if (window_.addPoint(s, p.u(), p.v(), mid)) {
          occupancy_[cell] = 1;
          im.alive[i] = 0;
          ++counters_.activated;
          counters_.activated_by_pixel_interval += relaxed ? 1 : 0;
        }
      }
    }
  };
  // Tight intervals first; the pixel-interval rule only fills what they leave empty.
  activate(false);
  if (config_.max_pixel_interval > 0.0F && window_.points() < config_.active_points) {
    activate(true);
  }
}

void Odometry::makeKeyframe(std::int64_t frame, std::int64_t t_ns, const SE3d& T_cw,
                            const AffineBrightness& affine, const PyramidF32& pyramid) {
  const std::int64_t k0 = monotonicNs();
  // The frames that waited for the initialisation, once the map has a few keyframes: a few per
  // map() call from here on (mapBuilt), and all that are left before the first keyframe can
  // leave the window.
  const bool due =
      init_pending_.slot0 >= 0 && (window_.keyframes() >= kInitFlushKeyframes || window_.full());
  if (due && config_.init_catchup_per_map > 0 && !window_.full() && init_buffer_count_ > 0) {
    beginInitCatchUp();
  } else if (due || (catchup_.active && window_.full())) {
    trackBufferedInitFrames(0);
  }
  if (window_.full()) {
    marginalizeOne();
  }
  const std::int64_t k1 = monotonicNs();
  timing_.marginalize_ns += k1 - k0;
  const int rec = addKeyframeRecord(frame, t_ns, T_cw);
  const int slot = window_.addKeyframe(rec < 0 ? -1 : rec, T_cw, affine);
  std::swap(window_.pyramid(slot), frame_gp_);
  stampSlot(slot);
  immature_[static_cast<std::size_t>(slot)].record = rec;
  ++counters_.keyframes;
  updateWindowPrior();
  activatePoints(slot);
  const std::int64_t k2 = monotonicNs();
  timing_.activate_ns += k2 - k1;
  ++counters_.optimizations;
  const OptimizeStats os = window_.optimize(config_.optimize_iterations);
  timing_.optimize_ns += monotonicNs() - k2;
  counters_.last_rmse = os.rmseAfter();
  spdlog::debug(
      "odometry: keyframe {} (frame {}): window {} kf, {} points ({} activated), energy {:.0f} -> "
      "{:.0f}, rmse {:.2f}, {} it ({} accepted), {} residuals, {} dropped pts",
      rec, frame, window_.keyframes(), window_.points(), counters_.activated, os.energy_before,
      os.energy_after, os.rmseAfter(), os.iterations, os.accepted, os.residuals, os.removed_points);
  for (int s : window_.order()) {
    const auto id = window_.keyframe(s).id;
    if (id >= 0) {
      keyframes_[static_cast<std::size_t>(id)].T_cw = window_.keyframe(s).T_cw;
    }
  }
  selectCandidates(slot, pyramid);
  ref_slot_ = slot;
  publishReference();
}

void Odometry::finish() {
  trackBufferedInitFrames(0);  // a run that ended before the window filled
  for (int s : window_.order()) {
    const WindowKeyframeState& kf = window_.keyframe(s);
    if (kf.id >= 0) {
      keyframes_[static_cast<std::size_t>(kf.id)].T_cw = kf.T_cw;
    }
  }
  for (const WindowPoint& p : window_.pointStore()) {
    if (num_map_ >= map_.size()) {
      ++counters_.map_points_dropped;
      continue;
    }
    map_[num_map_++] = window_.worldPoint(p);
  }
}

}  // namespace lumaslam::direct
