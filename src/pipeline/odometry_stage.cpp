#include "pipeline/odometry_stage.h"

#include <algorithm>
#include <utility>

#include "photometric/correction.h"
#include "pipeline/frame.h"

namespace lumaslam::pipeline {

Result<void> OdometryStage::configure(const OdometryStageConfig& config,
                                      const FrontEndStage* frontend) {
  if (frontend == nullptr || frontend->tracker() == nullptr) {
    return usageError("odometry: the front end must track features (initialisation uses them)");
  }
  if (config.downscale < 0 || config.downscale > 1 ||
      (config.downscale == 1 && (config.width % 2 != 0 || config.height % 2 != 0))) {
    return usageError("odometry: downscale must be 0 or 1 (1 needs an even width and height)");
  }
  config_ = config;
  frontend_ = frontend;
  version_ = 0;
  const int d = config.downscale;
  direct::OdometryConfig oc = config.odometry;
  oc.raw_downscale = d;
  const int w = config.width >> d;
  const int h = config.height >> d;
  if (d > 0) {
    half_.allocate(w, h, oc.levels);
    tracks_.assign(config.max_tracks, features::TrackPoint{});
  }
  return odometry_.configure(oc, config.camera.atLevel(d), w, h);
}

StageResult OdometryStage::process(FrameSlot& slot) {
  const bool calibrated = config_.trusted_calibration ||
                          (slot.meta.correction_flags & photometric::CorrectionValidated) != 0U;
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
  const PyramidF32* pyramid = &slot.pyramid;
  if (config_.downscale == 1) {
    if (slot.pyramid.levels() < 2) {
      return StageResult::Error;
    }
    copyPixels(std::as_const(slot.pyramid).level(1), half_.level(0));
    half_.buildFromLevel0();
    pyramid = &half_;
    const std::size_t n = std::min(tracks.size(), tracks_.size());
    for (std::size_t i = 0; i < n; ++i) {
      const features::TrackPoint& t = tracks[i];
      tracks_[i] = {t.track_id, static_cast<float>(direct::Pinhole::toLevel(t.x, 1)),
                    static_cast<float>(direct::Pinhole::toLevel(t.y, 1))};
    }
    tracks = {tracks_.data(), n};
  }
  odometry_.process(static_cast<std::int64_t>(slot.meta.sequence), slot.meta.t_sensor_ns, *pyramid,
                    tracks);
  tracks_wanted_.store(odometry_.state() == direct::OdometryState::Initializing,
                       std::memory_order_relaxed);
  return StageResult::Forward;
}

}  // namespace lumaslam::pipeline
