#include "pipeline/frontend_stage.h"

#include <algorithm>
#include <cstring>

#include "pipeline/frame.h"

namespace lumaslam::pipeline {

Result<void> FrontEndStage::configure(const FrontEndConfig& config,
                                      InlineCalibration* calibration) {
  if (config.width <= 0 || config.height <= 0) {
    return usageError("front end: image size not set");
  }
  if (calibration != nullptr && !config.tracker) {
    return usageError("front end: the inline calibration needs feature tracking");
  }
  config_ = config;
  calibration_ = calibration;
  tracker_enabled_ = config.tracker.has_value();
  if (tracker_enabled_) {
    if (auto r = tracker_.configure(config.width, config.height, *config.tracker); !r) {
      return r;
    }
  }
  return ok();
}

StageResult FrontEndStage::process(FrameSlot& slot) {
  // Whatever happens to the frame here, the calibration's replay gate hears of it after.
  struct Handled {
    InlineCalibration* c;
    std::uint64_t seq;
    Handled(InlineCalibration* calibration, std::uint64_t sequence)
        : c(calibration), seq(sequence) {}
    Handled(const Handled&) = delete;
    Handled& operator=(const Handled&) = delete;
    Handled(Handled&&) = delete;
    Handled& operator=(Handled&&) = delete;
    ~Handled() {
      if (c != nullptr) {
        c->frameHandled(seq);
      }
    }
  } const handled{calibration_, slot.meta.sequence};
  if (slot.pyramid.levels() == 0) {
    return StageResult::Error;
  }
  if (config_.build_pyramid) {
    slot.pyramid.buildFromLevel0();
  }
  slot.tracks_valid = false;
  slot.num_tracks = 0;
  if (!tracker_enabled_) {
    return StageResult::Forward;
  }
  if (calibration_ == nullptr && tracks_wanted_ != nullptr &&
      !tracks_wanted_->load(std::memory_order_relaxed)) {
    paused_ = true;
    return StageResult::Forward;
  }
  if (paused_) {
    tracker_.reset();
    paused_ = false;
  }
  auto tracks = tracker_.track(slot.raw.view());
  tracks_ok_ = tracks.has_value();
  slot.tracks_valid = tracks_ok_;
  slot.num_tracks = 0;
  if (tracks) {
    const std::size_t n = std::min(tracks->size(), slot.tracks.size());
    for (std::size_t i = 0; i < n; ++i) {
      slot.tracks[i] = {(*tracks)[i].track_id, (*tracks)[i].x, (*tracks)[i].y};
    }
    slot.num_tracks = static_cast<std::uint32_t>(n);
  }
  if (!tracks) {
    ++tracking_errors_;
    return StageResult::Forward;  // the frame itself is fine; calibration skips it
  }
  tracked_features_ += tracks->size();
  if (calibration_ == nullptr) {
    return StageResult::Forward;
  }
  photometric::CalibrationFrame* rec = calibration_->beginFrame();
  if (rec == nullptr) {
    return StageResult::Forward;
  }
  rec->sequence = slot.meta.sequence;
  rec->t_s = static_cast<double>(slot.meta.t_sensor_ns) * 1e-9;
  rec->exposure_known = !config_.ignore_exposure && !slot.meta.has(FlagExposureUnknown) &&
                        slot.meta.exposure_us > 0.0F;
  rec->exposure_ms = rec->exposure_known ? static_cast<double>(slot.meta.exposure_us) * 1e-3 *
                                               static_cast<double>(slot.meta.analogue_gain)
                                         : 0.0;
  std::memcpy(rec->raw.data(), slot.raw.data(), slot.raw.pixelCount());
  const std::size_t n = std::min(tracks->size(), rec->tracks.capacity());
  rec->tracks.resize(n);  // within the reserved capacity
  for (std::size_t i = 0; i < n; ++i) {
    const features::Track& t = (*tracks)[i];
    rec->tracks[i] = {t.track_id, t.x, t.y, t.level};
  }
  calibration_->commitFrame();
  return StageResult::Forward;
}

}  // namespace lumaslam::pipeline
