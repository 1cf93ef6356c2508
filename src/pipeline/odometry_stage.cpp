#include "pipeline/odometry_stage.h"

#include <algorithm>
#include <chrono>
#include <thread>
#include <utility>

#include "photometric/correction.h"
#include "pipeline/clock.h"
#include "pipeline/frame.h"

namespace lumaslam::pipeline {

namespace {
// The frame's pyramid at the odometry's resolution: the slot's own, or (downscale 1) its level
// 1 and below copied into `half`. nullptr when the slot's pyramid has no level 1.
const PyramidF32* odometryPyramid(const FrameSlot& slot, int downscale, PyramidF32& half) {
  if (downscale == 0) {
    return &slot.pyramid;
  }
  if (slot.pyramid.levels() < 2) {
    return nullptr;
  }
  copyPixels(slot.pyramid.level(1), half.level(0));
  half.buildFromLevel0();
  return &half;
}

bool calibratedFrame(const OdometryStageConfig& c, const FrameSlot& slot) {
  return c.trusted_calibration ||
         (slot.meta.correction_flags & photometric::CorrectionValidated) != 0U;
}
}  // namespace

Result<void> MappingStage::configure(const OdometryStageConfig& config,
                                     const FrontEndStage* frontend) {
  if (frontend == nullptr || !frontend->tracking()) {
    return usageError("odometry: the front end must track features (initialisation uses them)");
  }
  if (config.downscale < 0 || config.downscale > 1 ||
      (config.downscale == 1 && (config.width % 2 != 0 || config.height % 2 != 0))) {
    return usageError("odometry: downscale must be 0 or 1 (1 needs an even width and height)");
  }
  if (config.max_backlog < 0 || config.max_lead < -1) {
    return usageError("odometry: max_backlog must be >= 0, max_lead >= -1");
  }
  config_ = config;
  frontend_ = frontend;
  version_ = 0;
  const int d = config.downscale;
  direct::OdometryConfig oc = config.odometry;
  oc.raw_downscale = d;
  config_.odometry = oc;
  const int w = config.width >> d;
  const int h = config.height >> d;
  if (d > 0) {
    half_.allocate(w, h, oc.levels);
    tracks_.assign(config.max_tracks, features::TrackPoint{});
  }
  if (auto r = odometry_.configure(oc, config.camera.atLevel(d), w, h); !r) {
    return r;
  }
  const int max_points = direct::frameTrackerConfig(oc).max_points;
  references_.init(
      [&](direct::TrackingReference& r) { r.allocate(w, h, oc.levels, max_points, d); });
  published_serial_ = 0;
  published_ = 0;
  mapped_up_to_.store(0, std::memory_order_relaxed);
  tracked_up_to_.store(0, std::memory_order_relaxed);
  return {};
}

StageResult MappingStage::process(FrameSlot& slot) {
  const bool calibrated = calibratedFrame(config_, slot);
  const std::uint64_t version = slot.meta.correction_version;
  if (version != version_ && config_.photometric != nullptr) {
    if (const photometric::CorrectionTables* t = config_.photometric->tablesFor(version)) {
      odometry_.recorrect(*t, calibrated);
    }
    config_.photometric->releaseTablesUpTo(version);
  }
  version_ = version;
  odometry_.setFrameCorrection(calibrated, version);
  odometry_.setRawFrame(slot.raw.view(), slot.meta.correction_scale);
  std::span<const features::TrackPoint> tracks =
      slot.tracks_valid ? std::span<const features::TrackPoint>(slot.tracks.data(), slot.num_tracks)
                        : std::span<const features::TrackPoint>{};
  const PyramidF32* pyramid = odometryPyramid(slot, config_.downscale, half_);
  const std::uint64_t seq = slot.meta.sequence;
  if (pyramid == nullptr) {
    mapped_up_to_.store(seq + 1, std::memory_order_release);
    return StageResult::Error;
  }
  if (config_.downscale == 1) {
    const std::size_t n = std::min(tracks.size(), tracks_.size());
    for (std::size_t i = 0; i < n; ++i) {
      const features::TrackPoint& t = tracks[i];
      tracks_[i] = {t.track_id, static_cast<float>(direct::Pinhole::toLevel(t.x, 1)),
                    static_cast<float>(direct::Pinhole::toLevel(t.y, 1))};
    }
    tracks = {tracks_.data(), n};
  }
  // Behind: the tracking has forwarded frames beyond this one.
  const std::uint64_t ahead = tracked_up_to_.load(std::memory_order_acquire);
  const bool skip_trace = config_.mode == MappingMode::Async && config_.max_backlog > 0 &&
                          ahead > seq + 1 + static_cast<std::uint64_t>(config_.max_backlog);
  odometry_.map(static_cast<std::int64_t>(seq), slot.meta.t_sensor_ns, *pyramid, tracks, slot.track,
                skip_trace);
  if (odometry_.referenceSerial() != published_serial_) {
    published_serial_ = odometry_.referenceSerial();
    references_.back().assign(odometry_.reference());
    references_.publish();
    ++published_;
  }
  tracks_wanted_.store(odometry_.state() == direct::OdometryState::Initializing,
                       std::memory_order_relaxed);
  mapped_up_to_.store(seq + 1, std::memory_order_release);
  return StageResult::Forward;
}

Result<void> TrackingStage::configure(MappingStage* mapping) {
  if (mapping == nullptr) {
    return usageError("tracking: needs its mapping stage");
  }
  mapping_ = mapping;
  const OdometryStageConfig& c = mapping->config();
  const int d = c.downscale;
  const int w = c.width >> d;
  const int h = c.height >> d;
  if (d > 0) {
    half_.allocate(w, h, c.odometry.levels);
  }
  gp_.allocate(w, h, c.odometry.levels);
  forwarded_up_to_ = 0;
  waited_ns_ = 0;
  return tracker_.configure(direct::frameTrackerConfig(c.odometry), c.camera.atLevel(d), w, h);
}

StageResult TrackingStage::process(FrameSlot& slot) {
  const OdometryStageConfig& c = mapping_->config();
  // Sync: every frame against the reference the mapping made of all frames before it.
  const int lead = c.mode == MappingMode::Sync ? 0 : c.max_lead;
  if (lead >= 0 && mapping_->mappedUpTo() + static_cast<std::uint64_t>(lead) < forwarded_up_to_) {
    const std::int64_t t0 = monotonicNs();
    while (mapping_->mappedUpTo() + static_cast<std::uint64_t>(lead) < forwarded_up_to_) {
      // A sleep, not a yield: under SCHED_FIFO a yield never lets the mapping (SCHED_OTHER) run.
      std::this_thread::sleep_for(std::chrono::microseconds(50));
    }
    waited_ns_ += monotonicNs() - t0;
  }
  if (mapping_->references().acquire()) {
    tracker_.adopt(mapping_->references().front().view());
  }
  const bool calibrated = calibratedFrame(c, slot);
  const std::uint64_t version = slot.meta.correction_version;
  tracker_.setFrameCorrection(calibrated, version);
  if (tracker_.hasReference() && tracker_.referenceVersion() != version &&
      c.photometric != nullptr) {
    // The reference was corrected with other tables than this frame: new tables before the
    // mapping re-corrected its window, or a keyframe the mapping made of a frame from before
    // them. This thread's copy of the reference is corrected again first (the mapping holds
    // this version's tables until it has seen this frame).
    if (const photometric::CorrectionTables* t = c.photometric->tablesFor(version)) {
      tracker_.recorrectReference(*t, calibrated);
    }
  }
  const PyramidF32* pyramid = odometryPyramid(slot, c.downscale, half_);
  if (pyramid == nullptr) {
    return StageResult::Error;
  }
  gp_.build(*pyramid);
  slot.track = tracker_.track(static_cast<std::int64_t>(slot.meta.sequence), gp_);
  forwarded_up_to_ = slot.meta.sequence + 1;
  mapping_->setTrackedUpTo(forwarded_up_to_);
  return StageResult::Forward;
}

}  // namespace lumaslam::pipeline
