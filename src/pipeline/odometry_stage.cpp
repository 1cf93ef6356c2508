#include "pipeline/odometry_stage.h"

#include "photometric/correction.h"
#include "pipeline/frame.h"

namespace lumaslam::pipeline {

Result<void> OdometryStage::configure(const OdometryStageConfig& config,
                                      const FrontEndStage* frontend) {
  if (frontend == nullptr || frontend->tracker() == nullptr) {
    return usageError("odometry: the front end must track features (initialisation uses them)");
  }
  config_ = config;
  frontend_ = frontend;
  version_ = 0;
  return odometry_.configure(config.odometry, config.camera, config.width, config.height);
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
  const std::span<const features::TrackPoint> tracks =
      slot.tracks_valid ? std::span<const features::TrackPoint>(slot.tracks.data(), slot.num_tracks)
                        : std::span<const features::TrackPoint>{};
  odometry_.process(static_cast<std::int64_t>(slot.meta.sequence), slot.meta.t_sensor_ns,
                    slot.pyramid, tracks);
  tracks_wanted_.store(odometry_.state() == direct::OdometryState::Initializing,
                       std::memory_order_relaxed);
  return StageResult::Forward;
}

}  // namespace lumaslam::pipeline
