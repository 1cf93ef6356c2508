#pragma once
// Matches GPIO edges (trigger pulses we drove, or strobe edges the camera made) to frames, by
// time and by sequence (issue 7, docs/CAMERAS.md "Trigger wiring").
//
// Time: a frame with time stamp t_f expects its edge at t_f - offset (offset = how long after
// the edge the driver stamps the frame: about 0 for a start-of-exposure stamp, exposure +
// readout for an end-of-frame stamp); the edge nearest to that within +-window is the frame's.
// Sequence: each edge gets an index in arrival order; once matched, index - frame sequence is a
// constant while no edge and no frame goes missing unseen. A change of that constant is a slip
// (an edge lost, or a frame the driver lost without a sequence gap), counted. Frames the driver
// reports lost (sequence gaps) leave their edges unmatched without a slip.
//
// Edges that can no longer match (older than the window of the newest frame: frames arrive in
// time order) count as unmatched edges; frames with no edge in the window as unmatched frames.
// Pending edges are held in a ring of fixed capacity; when it overflows the oldest is dropped
// and counted (overflow, and unmatched).
//
// Pure bookkeeping, no clock and no thread; the strobe/trigger source feeds it edges and frames
// in time order. Allocates only in the constructor.
//
// Thread-safety: thread-bound.

#include <cstdint>
#include <vector>

namespace lumaslam::drivers::gpio {

struct MatchConfig {
  std::int64_t offset_ns = 0;
  std::int64_t window_ns = 5'000'000;
  std::uint32_t capacity = 64;  // pending edges
};

struct MatchCounters {
  std::uint64_t edges = 0;
  std::uint64_t frames = 0;
  std::uint64_t matched = 0;
  std::uint64_t unmatched_frames = 0;
  std::uint64_t unmatched_edges = 0;
  std::uint64_t sequence_slips = 0;
  std::uint64_t overflow = 0;
  std::int64_t max_abs_residual_ns = 0;  // |edge - expected| of the matches
  double mean_residual_ns = 0.0;
};

class EdgeMatcher {
 public:
  explicit EdgeMatcher(MatchConfig config);

  // An edge at t_ns (not earlier than the previous edge); width_ns: the pulse width we drove
  // (trigger mode), handed back with the match.
  void addEdge(std::int64_t t_ns, std::int64_t width_ns = 0);
  // A frame: returns its edge's time, or -1 when it has none; *width_ns (if given) gets the
  // matched edge's width.
  std::int64_t matchFrame(std::uint64_t sequence, std::int64_t t_frame_ns,
                          std::int64_t* width_ns = nullptr);
  // End of stream: the pending edges are unmatched.
  void finish();

  [[nodiscard]] const MatchCounters& counters() const { return counters_; }
  [[nodiscard]] std::uint32_t pending() const { return size_; }
  [[nodiscard]] const MatchConfig& config() const { return config_; }

 private:
  struct Pending {
    std::int64_t t_ns;
    std::uint64_t index;
    std::int64_t width_ns;
  };
  [[nodiscard]] const Pending& at(std::uint32_t i) const {
    return ring_[(head_ + i) % ring_.size()];
  }
  void popFront(std::uint32_t n);

  MatchConfig config_;
  std::vector<Pending> ring_;
  std::uint32_t head_ = 0;
  std::uint32_t size_ = 0;
  std::uint64_t next_index_ = 0;
  bool have_delta_ = false;
  std::int64_t delta_ = 0;  // edge index - frame sequence of the last match
  double residual_sum_ns_ = 0.0;
  MatchCounters counters_;
};

}  // namespace lumaslam::drivers::gpio
