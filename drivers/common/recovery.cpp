#include "common/recovery.h"

#include <algorithm>

namespace lumaslam::drivers {

const char* toString(DeviceState s) {
  switch (s) {
    case DeviceState::Closed:
      return "closed";
    case DeviceState::Configured:
      return "configured";
    case DeviceState::Streaming:
      return "streaming";
    case DeviceState::Error:
      return "error";
    case DeviceState::Recovering:
      return "recovering";
    case DeviceState::Failed:
      return "failed";
  }
  return "?";
}

bool Recovery::fault(std::int64_t now_ns) {
  if (state_ == DeviceState::Failed) {
    return false;
  }
  const bool new_episode = state_ != DeviceState::Recovering;
  if (new_episode) {
    state_ = DeviceState::Error;
    ++counters_.episodes;
    episode_attempts_ = 0;
    backoff_ns_ = std::max<std::int64_t>(config_.backoff_initial_ns, 0);
  }
  state_ = DeviceState::Recovering;
  next_attempt_ns_ = now_ns + backoff_ns_;
  return new_episode;
}

void Recovery::attemptFailed(std::int64_t now_ns) {
  ++counters_.attempts;
  ++counters_.failed_attempts;
  ++episode_attempts_;
  if (config_.max_attempts != 0 && episode_attempts_ >= config_.max_attempts) {
    state_ = DeviceState::Failed;
    return;
  }
  backoff_ns_ = std::min(std::max<std::int64_t>(backoff_ns_ * 2, 1), config_.backoff_max_ns);
  next_attempt_ns_ = now_ns + backoff_ns_;
}

void Recovery::attemptSucceeded() {
  ++counters_.attempts;
  ++counters_.recoveries;
  episode_attempts_ = 0;
  backoff_ns_ = config_.backoff_initial_ns;
  state_ = DeviceState::Streaming;
}

}  // namespace lumaslam::drivers
