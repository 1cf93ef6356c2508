#include "slam/direct/frame_tracker.h"

#include <algorithm>
#include <cmath>

#include <spdlog/spdlog.h>

#include "core/clock.h"
#include "photometric/correction.h"

namespace lumaslam::direct {

namespace {
constexpr std::size_t kMaxGuesses = 16;

const WindowPose* findPose(std::span<const WindowPose> window, std::int32_t record) {
  for (const WindowPose& p : window) {
    if (p.record == record) {
      return &p;
    }
  }
  return nullptr;
}
}  // namespace

void correctRaw(ImageView<const std::uint8_t> raw, const photometric::CorrectionTables& tables,
                float scale, int downscale, PyramidF32& full, PyramidF32& out) {
  if (downscale == 0) {
    photometric::rectify(raw, tables, scale, out.level(0));
  } else {
    photometric::rectify(raw, tables, scale, full.level(0));
    full.buildFromLevel0();  // level 1: the frame path's half resolution
    copyPixels(std::as_const(full).level(1), out.level(0));
  }
  out.buildFromLevel0();
}

DirectTrackerConfig directTrackerConfig(const FrameTrackerConfig& config) {
  DirectTrackerConfig tc = config.tracker;
  tc.levels = config.levels;
  tc.max_points = std::max(tc.max_points, config.max_points);
  tc.full_pattern = config.full_pattern;
  return tc;
}

void TrackingReference::allocate(int width, int height, int levels, int max_points,
                                 int raw_downscale) {
  pyramid.allocate(width, height, levels);
  points.assign(static_cast<std::size_t>(max_points), ReferencePoint{});
  raw.resize(width << raw_downscale, height << raw_downscale);
}

void TrackingReference::assign(const ReferenceView& v) {
  meta = v;
  has_pyramid = v.pyramid != nullptr;
  if (has_pyramid) {
    pyramid.copyFrom(*v.pyramid);
  }
  num_points = std::min(v.points.size(), points.size());
  std::copy_n(v.points.begin(), num_points, points.begin());
  has_raw = !v.raw.empty() && v.raw.width() == raw.width() && v.raw.height() == raw.height();
  if (has_raw) {
    copyPixels(v.raw, raw.view());
  }
  num_window = std::min(v.window.size(), window.size());
  std::copy_n(v.window.begin(), num_window, window.begin());
}

ReferenceView TrackingReference::view() const {
  ReferenceView v = meta;
  v.pyramid = has_pyramid ? &pyramid : nullptr;
  v.points = {points.data(), num_points};
  v.raw = has_raw ? raw.view() : ImageView<const std::uint8_t>{};
  v.window = {window.data(), num_window};
  return v;
}

Result<void> FrameTracker::configure(const FrameTrackerConfig& config, const Pinhole& camera,
                                     int width, int height) {
  if (config.raw_downscale < 0 || config.raw_downscale > 1 || config.max_points < 1) {
    return usageError("frame tracker: raw_downscale must be 0 or 1, max_points positive");
  }
  config_ = config;
  camera_ = camera;
  width_ = width;
  height_ = height;
  if (auto r = tracker_.configure(directTrackerConfig(config), camera, width, height); !r) {
    return r;
  }
  ref_points_.assign(static_cast<std::size_t>(config.max_points), ReferencePoint{});
  ref_raw_.resize(width << config.raw_downscale, height << config.raw_downscale);
  scratch_.allocate(width, height, config.levels);
  if (config.raw_downscale > 0) {
    scratch_full_.allocate(width << 1, height << 1, 2);
  }
  scratch_gp_.allocate(width, height, config.levels);
  counters_ = {};
  has_ref_ = false;
  serial_ = 0;
  epoch_ = 0;
  last_frame_ = -1;
  return {};
}

void FrameTracker::setFrameCorrection(bool calibrated, std::uint64_t tables_version) {
  frame_calibrated_ = calibrated;
  frame_version_ = tables_version;
}

bool FrameTracker::brightnessFixed() const {
  return frame_calibrated_ && ref_calibrated_ && ref_version_ == frame_version_;
}

void FrameTracker::adopt(const ReferenceView& ref) {
  if (ref.serial <= serial_) {
    return;
  }
  serial_ = ref.serial;
  const bool new_epoch = ref.epoch != epoch_ || !has_ref_;
  epoch_ = ref.epoch;
  if (ref.pyramid == nullptr) {
    has_ref_ = false;  // the map was dropped: nothing to track against until the next one
    return;
  }
  ++counters_.adopted;
  if (new_epoch) {
    // The first keyframes of a map: the last frame seen is `steps` frames after the reference,
    // moving at the initialisation's velocity.
    const auto steps = static_cast<double>(std::max<std::int64_t>(0, last_frame_ - ref.frame));
    T_velocity_ = ref.velocity;
    T_last_ref_ = steps > 0.0 ? SE3d::exp(steps * ref.velocity.log()) : SE3d();
    last_affine_ = {};
    last_rmse_ = -1.0;
    first_rmse_ = -1.0;
  } else if (ref.record == ref_record_) {
    // The same keyframe re-published (re-corrected with new tables): brightness restarts, and
    // the reference and the frames agree again.
    if (ref.version != ref_version_) {
      last_affine_ = {};
      last_tables_version_ = ref.version;
    }
  } else if (ref.frame == last_frame_) {
    T_last_ref_ = SE3d();  // the last tracked frame is the new keyframe
    last_affine_ = {};
    first_rmse_ = -1.0;
  } else {
    // Carried over: last frame -> old reference -> world -> new reference, with the latest
    // estimates of both keyframes (the old one's as held here when it left the window).
    const WindowPose* old_pose = findPose(ref.window, ref_record_);
    const SE3d T_old_w = old_pose != nullptr ? old_pose->T_cw : T_ref_w_;
    const AffineBrightness old_abs = old_pose != nullptr ? old_pose->affine : ref_affine_;
    T_last_ref_ = T_last_ref_ * T_old_w * ref.T_cw.inverse();
    last_affine_ = relativeAffine(ref.affine, composeAffine(old_abs, last_affine_));
    first_rmse_ = -1.0;
    ++counters_.carried_over;
  }
  has_ref_ = true;
  ref_record_ = ref.record;
  T_ref_w_ = ref.T_cw;
  ref_affine_ = ref.affine;
  ref_calibrated_ = ref.calibrated;
  ref_version_ = ref.version;
  num_ref_points_ = std::min(ref.points.size(), ref_points_.size());
  std::copy_n(ref.points.begin(), num_ref_points_, ref_points_.begin());
  ref_has_raw_ = !ref.raw.empty() && ref.raw.width() == ref_raw_.width() &&
                 ref.raw.height() == ref_raw_.height();
  if (ref_has_raw_) {
    copyPixels(ref.raw, ref_raw_.view());
    ref_raw_scale_ = ref.raw_scale;
  }
  tracker_.setReference(*ref.pyramid, {ref_points_.data(), num_ref_points_});
  spdlog::debug("tracker: reference {} (keyframe {}, frame {}, tables {}) adopted after frame {}",
                ref.serial, ref.record, ref.frame, ref.version, last_frame_);
}

bool FrameTracker::recorrectReference(const photometric::CorrectionTables& tables,
                                      bool calibrated) {
  if (!has_ref_ || !ref_has_raw_) {
    return false;
  }
  correctRaw(ref_raw_.view(), tables, ref_raw_scale_, config_.raw_downscale, scratch_full_,
             scratch_);
  scratch_gp_.build(scratch_);
  tracker_.setReference(scratch_gp_, {ref_points_.data(), num_ref_points_});
  ref_calibrated_ = calibrated;
  ref_version_ = tables.version;
  ref_affine_ = {};  // as the mapping's window restarts it
  last_affine_ = {};
  last_tables_version_ = tables.version;
  ++counters_.recorrected;
  spdlog::debug("tracker: reference keyframe {} re-corrected with tables {} after frame {}",
                ref_record_, tables.version, last_frame_);
  return true;
}

FrameTrack FrameTracker::track(std::int64_t frame, const GradientPyramid& frame_gp) {
  FrameTrack out;
  last_frame_ = frame;
  out.ref_epoch = epoch_;
  if (!has_ref_) {
    return out;
  }
  out.ref_record = ref_record_;
  // Guesses: constant velocity, no motion, twice and half the velocity, and the constant
  // velocity with small rotations about each axis.
  std::size_t ng = 0;
  const SE3d cv = T_velocity_ * T_last_ref_;
  guesses_[ng++] = cv;
  guesses_[ng++] = T_last_ref_;
  guesses_[ng++] = T_velocity_ * T_velocity_ * T_last_ref_;
  guesses_[ng++] = SE3d::exp(0.5 * T_velocity_.log()) * T_last_ref_;
  constexpr double kRot = 0.02;  // rad
  for (int axis = 0; axis < 3 && ng + 2 <= kMaxGuesses; ++axis) {
    for (double sgn : {-1.0, 1.0}) {
      Eigen::Matrix<double, 6, 1> xi = Eigen::Matrix<double, 6, 1>::Zero();
      xi(3 + axis) = sgn * kRot;
      guesses_[ng++] = SE3d::exp(xi) * cv;
    }
  }
  AffinePrior prior;
  // The photometric correction changed and the reference could not follow: brightness may have
  // jumped; guess it from the means instead of the last frame's.
  AffineBrightness affine_guess = last_affine_;
  const bool tables_changed = frame_version_ != last_tables_version_;
  last_tables_version_ = frame_version_;
  if (tables_changed) {
    affine_guess = tracker_.estimateAffine(frame_gp, cv);
  }
  if (brightnessFixed()) {
    prior.mean = relativeAffine(ref_affine_, {});  // towards absolute (0, 0)
    prior.weight_a = config_.affine_prior_a;
    prior.weight_b = config_.affine_prior_b;
  }
  const std::int64_t t0 = monotonicNs();
  // The constant-velocity guess alone first (DSO's order); the others only when it ends lost or
  // fits clearly worse than the last frame did.
  TrackResult tr = tracker_.track(frame_gp, {guesses_.data(), 1}, affine_guess, prior);
  if (!tr.ok || (last_rmse_ > 0.0 && tr.rmse > config_.retry_rmse_factor * last_rmse_)) {
    const TrackResult all = tracker_.track(frame_gp, {guesses_.data(), ng}, affine_guess, prior);
    if (all.ok && (!tr.ok || all.rmse < tr.rmse)) {
      tr = all;
    }
  }
  counters_.track_ns += monotonicNs() - t0;
  out.track = tr;
  spdlog::debug(
      "odometry: frame {} {} rmse {:.2f} inliers {:.3f} points {} hyp {} it {} a {:.3f} b {:.2f}",
      frame, tr.ok ? "ok" : "LOST", tr.rmse, tr.inlier_fraction, tr.points_used, tr.hypothesis,
      tr.iterations, tr.affine.a, tr.affine.b);
  if (!tr.ok) {
    out.status = FrameTrackStatus::Lost;
    return out;
  }
  out.status = FrameTrackStatus::Tracked;
  last_rmse_ = tr.rmse;
  T_velocity_ = tr.T_target_ref * T_last_ref_.inverse();
  T_last_ref_ = tr.T_target_ref;
  last_affine_ = tr.affine;
  out.wants_keyframe = needKeyframe(tr);
  if (!out.wants_keyframe && first_rmse_ < 0.0) {
    first_rmse_ = tr.rmse;
  }
  return out;
}

bool FrameTracker::needKeyframe(const TrackResult& tr) const {
  if (first_rmse_ > 0.0 && tr.rmse > config_.kf_rmse_factor * first_rmse_) {
    return true;
  }
  const Eigen::Matrix3d R = tr.T_target_ref.rotationMatrix();
  const Eigen::Vector3d t = tr.T_target_ref.translation();
  double sum_t = 0.0;
  double sum_rt = 0.0;
  int n = 0;
  const auto count = static_cast<int>(num_ref_points_);
  const int step = std::max(1, count / 500);
  for (int i = 0; i < count; i += step) {
    const ReferencePoint& p = ref_points_[static_cast<std::size_t>(i)];
    const Eigen::Vector3d X = camera_.unproject(p.u, p.v) / static_cast<double>(p.idepth);
    const Eigen::Vector3d Xt = X + t;
    const Eigen::Vector3d X_rt = R * X + t;
    if (Xt.z() <= 1e-6 || X_rt.z() <= 1e-6) {
      continue;
    }
    const auto pu = static_cast<double>(p.u);
    const auto pv = static_cast<double>(p.v);
    const double ut = camera_.fx * Xt.x() / Xt.z() + camera_.cx - pu;
    const double vt = camera_.fy * Xt.y() / Xt.z() + camera_.cy - pv;
    const double urt = camera_.fx * X_rt.x() / X_rt.z() + camera_.cx - pu;
    const double vrt = camera_.fy * X_rt.y() / X_rt.z() + camera_.cy - pv;
    sum_t += ut * ut + vt * vt;
    sum_rt += urt * urt + vrt * vrt;
    ++n;
  }
  if (n == 0) {
    return true;
  }
  const double scale = 1120.0 / static_cast<double>(width_ + height_);
  const double score = config_.kf_weight_t * scale * std::sqrt(sum_t / n) +
                       config_.kf_weight_rt * scale * std::sqrt(sum_rt / n) +
                       config_.kf_weight_affine * std::abs(tr.affine.a);
  return score > 1.0;
}

}  // namespace lumaslam::direct
