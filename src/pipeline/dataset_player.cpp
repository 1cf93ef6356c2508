#include "pipeline/dataset_player.h"

#include <algorithm>
#include <string>

#include "pipeline/frame.h"

namespace lumaslam::pipeline {

DatasetPlayer::DatasetPlayer(io::Dataset& dataset, PlayerConfig config)
    : dataset_(dataset),
      config_(config),
      clock_(config.clock != nullptr ? config.clock : &steady_) {}

Result<void> DatasetPlayer::start() {
  const auto& frames = dataset_.frames();
  if (config_.first >= frames.size()) {
    return inputError(dataset_.path() + ": first frame " + std::to_string(config_.first) +
                      " is past the end (" + std::to_string(frames.size()) + " frames)");
  }
  index_ = config_.first;
  end_ =
      config_.count == 0 ? frames.size() : std::min(frames.size(), config_.first + config_.count);
  t0_data_ns_ = frames[index_].t_ns;
  t0_clock_ns_ = clock_->nowNs();
  late_skip_ns_ = 0;
  if (config_.realtime && config_.late_skip_periods > 0.0 && end_ - index_ >= 2) {
    const double period = static_cast<double>(frames[end_ - 1].t_ns - frames[index_].t_ns) /
                          static_cast<double>(end_ - index_ - 1);
    late_skip_ns_ = static_cast<std::int64_t>(period * config_.late_skip_periods);
  }
  late_skipped_ = 0;
  played_ = 0;
  return ok();
}

Result<SourceStatus> DatasetPlayer::next(FrameSlot& slot) {
  if (index_ >= end_) {
    return SourceStatus::EndOfStream;
  }
  const io::DatasetFrame& f = dataset_.frames()[index_];
  if (config_.realtime) {
    const std::int64_t due = t0_clock_ns_ + (f.t_ns - t0_data_ns_);
    const std::int64_t now = clock_->nowNs();
    if (late_skip_ns_ > 0 && now - due > late_skip_ns_) {
      ++index_;
      ++late_skipped_;
      return SourceStatus::NoFrame;  // a camera would have overwritten this frame by now
    }
    if (now < due) {
      clock_->sleepUntilNs(due);
    }
  }
  if (Result<void> r = dataset_.loadImage(index_, slot.raw.view()); !r) {
    return tl::unexpected(r.error());
  }
  FrameMeta& m = slot.meta;
  m.sequence = index_;
  m.t_sensor_ns = f.t_ns;
  m.t_trigger_ns = -1;
  m.flags = FlagGainUnknown;
  m.analogue_gain = 1.0F;
  if (f.exposure_known) {
    m.exposure_us = static_cast<float>(f.exposure_us);
  } else {
    m.exposure_us = 0.0F;
    m.flags |= FlagExposureUnknown;
  }
  ++index_;
  ++played_;
  return SourceStatus::Frame;
}

}  // namespace lumaslam::pipeline
