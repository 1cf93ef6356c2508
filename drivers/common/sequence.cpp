#include "common/sequence.h"

#include <algorithm>
#include <cmath>

namespace lumaslam::drivers {

SequenceTracker::Step SequenceTracker::next(std::uint32_t driver_sequence, std::int64_t t_ns) {
  Step s;
  if (!have_last_) {
    out_ = driver_sequence;
    have_last_ = true;
  } else if (resync_) {
    const double period_ns = fps_ > 0.0 ? 1e9 / fps_ : static_cast<double>(interval_ns_);
    if (period_ns > 0.0 && t_ns > last_t_ns_) {
      const double periods = static_cast<double>(t_ns - last_t_ns_) / period_ns;
      s.lost = static_cast<std::uint64_t>(std::max(0.0, std::round(periods) - 1.0));
    }
    s.gap = true;
    out_ += 1 + s.lost;
  } else {
    const std::uint32_t delta = driver_sequence - last_driver_;  // modulo 2^32: wraps are fine
    if (delta > 1U) {
      s.gap = true;
      s.lost = delta - 1U;
    } else if (delta == 1U && t_ns > last_t_ns_) {
      interval_ns_ = t_ns - last_t_ns_;
    }
    out_ += std::max<std::uint32_t>(delta, 1U);
  }
  resync_ = false;
  last_driver_ = driver_sequence;
  last_t_ns_ = t_ns;
  s.sequence = out_;
  return s;
}

}  // namespace lumaslam::drivers
