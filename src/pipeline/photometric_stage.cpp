#include "pipeline/photometric_stage.h"

#include <algorithm>
#include <chrono>
#include <string>
#include <thread>
#include <utility>

#include "pipeline/frame.h"

namespace lumaslam::pipeline {

Result<void> PhotometricStage::configure(PhotometricConfig config) {
  if (config.width <= 0 || config.height <= 0) {
    return usageError("photometric stage: image size not set");
  }
  if (config.inverse_vignette.has_value() && (config.inverse_vignette->width() != config.width ||
                                              config.inverse_vignette->height() != config.height)) {
    return usageError("photometric stage: inverse vignette is " +
                      std::to_string(config.inverse_vignette->width()) + "x" +
                      std::to_string(config.inverse_vignette->height()) + ", frames are " +
                      std::to_string(config.width) + "x" + std::to_string(config.height));
  }
  width_ = config.width;
  height_ = config.height;
  normalize_exposure_ = config.normalize_exposure;
  if (config.saturated_from < 1 || config.saturated_from > 256) {
    return usageError("photometric stage: saturated_from " + std::to_string(config.saturated_from) +
                      " is not a level in 1..256");
  }
  tables_.init([&](photometric::CorrectionTables& t) {
    t.reserve(width_, height_);
    t.saturated_from = config.saturated_from;
  });
  photometric::CorrectionTables& t = tables_.back();
  if (config.inverse_response.has_value()) {
    ImageF32 v;
    if (config.inverse_vignette.has_value()) {
      v.resize(width_, height_);
      for (int y = 0; y < height_; ++y) {
        for (int x = 0; x < width_; ++x) {
          v(x, y) = 1.0F / (*config.inverse_vignette)(x, y);
        }
      }
    }
    if (auto r = photometric::bakeTables(*config.inverse_response, v.view(), t); !r) {
      return tl::unexpected(r.error());
    }
  } else {
    photometric::bakeIdentity(t);
    if (config.inverse_vignette.has_value()) {
      const ImageF32& iv = *config.inverse_vignette;
      for (std::size_t i = 0; i < iv.pixelCount(); ++i) {
        t.inverse_vignette.data()[i] =
            photometric::inverseVignetteEntry(1.0 / static_cast<double>(iv.data()[i]));
      }
      t.has_vignette = true;
      t.flags = photometric::CorrectionFromFile;
    }
  }
  t.version = 1;
  tables_.publish();
  tables_.acquire();
  keep_history_ = config.keep_history;
  history_next_ = 0;
  released_.store(0, std::memory_order_relaxed);
  for (std::size_t i = 0; i < kTableHistory; ++i) {
    history_version_[i].store(0, std::memory_order_relaxed);
    if (keep_history_) {
      history_[i].reserve(width_, height_);
      history_[i].saturated_from = config.saturated_from;
    }
  }
  if (keep_history_) {
    keep(tables_.front());
  }
  return ok();
}

void PhotometricStage::keep(const photometric::CorrectionTables& t) {
  photometric::CorrectionTables& h = history_[history_next_];
  history_version_[history_next_].store(0, std::memory_order_relaxed);
  photometric::copyTables(t, h);
  history_version_[history_next_].store(t.version, std::memory_order_release);
  history_next_ = (history_next_ + 1) % kTableHistory;
}

const photometric::CorrectionTables* PhotometricStage::tablesFor(std::uint64_t version) const {
  if (!keep_history_ || version == 0) {
    return nullptr;
  }
  for (std::size_t i = 0; i < kTableHistory; ++i) {
    if (history_version_[i].load(std::memory_order_acquire) == version) {
      return &history_[i];
    }
  }
  return nullptr;
}

StageResult PhotometricStage::process(FrameSlot& slot) {
  if (slot.raw.width() != width_ || slot.raw.height() != height_ || slot.pyramid.levels() == 0) {
    return StageResult::Error;
  }
  bool due = true;
  if (gate_ != nullptr && slot.meta.sequence >= gate_delay_) {
    const std::uint64_t t = slot.meta.sequence - gate_delay_;
    // Replays only: wait for the calibration to have seen frame t (or for tables that are due
    // now, which the calibration waits for before it publishes the next).
    while (!gate_->replayedUpTo(t) &&
           !(tables_.pending() && published_after_.load(std::memory_order_relaxed) <= t)) {
      std::this_thread::sleep_for(std::chrono::microseconds(50));
    }
    due = published_after_.load(std::memory_order_relaxed) <= t;
  }
  if (!due) {
    // Published after a frame later than t: applied at its own frame + delay.
  } else if (!keep_history_) {
    if (tables_.acquire()) {
      ++swaps_;
    }
  } else if (history_version_[history_next_].load(std::memory_order_relaxed) >
             released_.load(std::memory_order_acquire)) {
    // The entry the next tables would take is still the consumer's: switch a frame later.
    deferred_swaps_ += tables_.pending() ? 1 : 0;
  } else if (tables_.acquire()) {
    ++swaps_;
    keep(tables_.front());
  }
  const photometric::CorrectionTables& t = tables_.front();
  float scale = 1.0F;
  if (normalize_exposure_) {
    if (!slot.meta.has(FlagExposureUnknown) && slot.meta.exposure_us > 0.0F) {
      exposure_last_us_ = slot.meta.exposure_us * slot.meta.analogue_gain;
      if (exposure_ref_us_ <= 0.0F) {
        exposure_ref_us_ = exposure_last_us_;
      }
    }
    if (exposure_ref_us_ > 0.0F) {
      scale = exposure_ref_us_ / exposure_last_us_;
    }
  }
  photometric::rectify(slot.raw.view(), t, scale, slot.image());
  slot.meta.correction_version = t.version;
  slot.meta.correction_scale = scale;
  slot.meta.correction_flags = t.flags;
  return StageResult::Forward;
}

StageResult PyramidStage::process(FrameSlot& slot) {
  if (slot.pyramid.levels() == 0) {
    return StageResult::Error;
  }
  slot.pyramid.buildFromLevel0();
  return StageResult::Forward;
}

}  // namespace lumaslam::pipeline
