#include "gpio/edge_matcher.h"

#include <algorithm>
#include <cstdlib>

namespace lumaslam::drivers::gpio {

EdgeMatcher::EdgeMatcher(MatchConfig config)
    : config_(config), ring_(std::max<std::uint32_t>(config.capacity, 1)) {}

void EdgeMatcher::popFront(std::uint32_t n) {
  head_ = static_cast<std::uint32_t>((head_ + n) % ring_.size());
  size_ -= n;
}

void EdgeMatcher::addEdge(std::int64_t t_ns, std::int64_t width_ns) {
  ++counters_.edges;
  if (size_ == ring_.size()) {
    popFront(1);
    ++counters_.overflow;
    ++counters_.unmatched_edges;
  }
  ring_[(head_ + size_) % ring_.size()] = {t_ns, next_index_++, width_ns};
  ++size_;
}

std::int64_t EdgeMatcher::matchFrame(std::uint64_t sequence, std::int64_t t_frame_ns,
                                     std::int64_t* width_ns) {
  ++counters_.frames;
  const std::int64_t expected = t_frame_ns - config_.offset_ns;
  const std::int64_t lo = expected - config_.window_ns;
  const std::int64_t hi = expected + config_.window_ns;
  // Too old for this frame, hence for every later one.
  std::uint32_t stale = 0;
  while (stale < size_ && at(stale).t_ns < lo) {
    ++stale;
  }
  popFront(stale);
  counters_.unmatched_edges += stale;

  // The nearest edge in the window (edges are in time order: stop past hi).
  std::uint32_t best = size_;
  std::int64_t best_abs = 0;
  for (std::uint32_t i = 0; i < size_ && at(i).t_ns <= hi; ++i) {
    const std::int64_t d = std::llabs(at(i).t_ns - expected);
    if (best == size_ || d < best_abs) {
      best = i;
      best_abs = d;
    }
  }
  if (best == size_) {
    ++counters_.unmatched_frames;
    return -1;
  }
  const Pending edge = at(best);
  // Earlier edges in the window lose to the nearer one; later ones may be the next frame's.
  counters_.unmatched_edges += best;
  popFront(best + 1);

  const std::int64_t delta =
      static_cast<std::int64_t>(edge.index) - static_cast<std::int64_t>(sequence);
  if (have_delta_ && delta != delta_) {
    ++counters_.sequence_slips;
  }
  have_delta_ = true;
  delta_ = delta;

  ++counters_.matched;
  counters_.max_abs_residual_ns = std::max(counters_.max_abs_residual_ns, best_abs);
  residual_sum_ns_ += static_cast<double>(edge.t_ns - expected);
  counters_.mean_residual_ns = residual_sum_ns_ / static_cast<double>(counters_.matched);
  if (width_ns != nullptr) {
    *width_ns = edge.width_ns;
  }
  return edge.t_ns;
}

void EdgeMatcher::finish() {
  counters_.unmatched_edges += size_;
  popFront(size_);
}

}  // namespace lumaslam::drivers::gpio
