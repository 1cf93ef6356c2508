#include "pipeline/frontend_stage.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <span>

#include "core/pyramid.h"
#include "pipeline/frame.h"

namespace lumaslam::pipeline {

int levelsPerHalving(float scale_factor) {
  return std::max(1, static_cast<int>(
                         std::lround(std::log(2.0) / std::log(static_cast<double>(scale_factor)))));
}

features::TrackerConfig halvedTrackerConfig(const features::TrackerConfig& full) {
  features::TrackerConfig h = full;
  h.orb.levels = std::max(1, full.orb.levels - levelsPerHalving(full.orb.scale_factor));
  h.orb.cell_size = std::max(8, full.orb.cell_size / 2);
  h.new_track_cell = std::max(1, full.new_track_cell / 2);
  return h;
}

Result<void> FrontEndStage::configure(const FrontEndConfig& config, CalibrationFeed* calibration) {
  if (config.width <= 0 || config.height <= 0) {
    return usageError("front end: image size not set");
  }
  if (calibration != nullptr && !config.tracker) {
    return usageError("front end: the inline calibration needs feature tracking");
  }
  if (config.downscale < 0 || config.downscale > 1 ||
      (config.downscale == 1 && (config.width % 2 != 0 || config.height % 2 != 0))) {
    return usageError("front end: downscale must be 0 or 1 (1 needs an even width and height)");
  }
  config_ = config;
  calibration_ = calibration;
  tracker_enabled_ = config.tracker.has_value();
  // Halved only for the calibration: without it, tracks only initialise the SLAM (a few
  // frames), and the full frame's initialised it better (docs/DIRECT.md).
  halved_ = tracker_enabled_ && calibration != nullptr && config.downscale == 1;
  level_offset_ = 0;
  half_ = {};
  if (tracker_enabled_) {
    const int w = halved_ ? config.width / 2 : config.width;
    const int h = halved_ ? config.height / 2 : config.height;
    if (auto r = tracker_.configure(
            w, h, halved_ ? halvedTrackerConfig(*config.tracker) : *config.tracker);
        !r) {
      return r;
    }
  }
  if (halved_) {
    half_.resize(config.width / 2, config.height / 2);
    level_offset_ = levelsPerHalving(config.tracker->orb.scale_factor);
  }
  paused_ = false;
  return ok();
}

StageResult FrontEndStage::process(FrameSlot& slot) {
  // Whatever happens to the frame here, the calibration's replay gate hears of it after.
  struct Handled {
    CalibrationFeed* c;
    std::uint64_t seq;
    Handled(CalibrationFeed* calibration, std::uint64_t sequence) : c(calibration), seq(sequence) {}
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
  if (halved_) {
    ImagePyramid<std::uint8_t>::downsample(slot.raw.view(), half_.view());
  }
  auto tracks = tracker_.track(halved_ ? half_.view() : slot.raw.view());
  if (!tracks) {
    ++tracking_errors_;
    return StageResult::Forward;  // the frame itself is fine; the calibration skips it
  }
  const std::size_t n = std::min(tracks->size(), slot.tracks.size());
  for (std::size_t i = 0; i < n; ++i) {
    const features::Track& t = (*tracks)[i];
    slot.tracks[i] = {t.track_id, toFullFrame(t.x), toFullFrame(t.y)};
  }
  slot.num_tracks = static_cast<std::uint32_t>(n);
  slot.tracks_valid = true;
  tracked_features_ += tracks->size();
  if (calibration_ != nullptr) {
    offer(slot, *tracks);
  }
  return StageResult::Forward;
}

void FrontEndStage::offer(const FrameSlot& slot, std::span<const features::Track> tracks) {
  photometric::CalibrationFrame* rec = calibration_->beginFrame();
  if (rec == nullptr) {
    return;
  }
  rec->sequence = slot.meta.sequence;
  rec->t_s = static_cast<double>(slot.meta.t_sensor_ns) * 1e-9;
  rec->exposure_known = !config_.ignore_exposure && !slot.meta.has(FlagExposureUnknown) &&
                        slot.meta.exposure_us > 0.0F;
  rec->exposure_ms = rec->exposure_known ? static_cast<double>(slot.meta.exposure_us) * 1e-3 *
                                               static_cast<double>(slot.meta.analogue_gain)
                                         : 0.0;
  std::memcpy(rec->raw.data(), slot.raw.data(), slot.raw.pixelCount());
  // In full-frame pixels, with the full frame's level of the same scale.
  const std::size_t n = std::min(tracks.size(), rec->tracks.capacity());
  rec->tracks.resize(n);  // within the reserved capacity
  for (std::size_t i = 0; i < n; ++i) {
    const features::Track& t = tracks[i];
    rec->tracks[i] = {t.track_id, toFullFrame(t.x), toFullFrame(t.y), t.level + level_offset_};
  }
  calibration_->commitFrame();
}

}  // namespace lumaslam::pipeline
