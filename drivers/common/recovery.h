#pragma once
// The device state machine of a camera driver and its failure budget (issue 7):
//
//   Closed -> Configured (opened, format negotiated, buffers mapped) -> Streaming
//   Streaming --(EIO, device vanished, too many timeouts)--> Error -> Recovering
//   Recovering --(reopen ok)--> Streaming;  --(attempt fails)--> Recovering (backoff doubles)
//   Recovering --(max_attempts reached, when set)--> Failed (the source ends the stream)
//
// Pure bookkeeping on a caller-supplied clock, so the policy is unit-tested without a device;
// the V4L2 source drives it. One failure *episode* runs from the first fault to the next frame;
// it is logged once (the caller asks `startsEpisode`), however many attempts it takes.
//
// Thread-safety: thread-bound (the source thread).

#include <cstdint>

namespace lumaslam::drivers {

enum class DeviceState { Closed, Configured, Streaming, Error, Recovering, Failed };

[[nodiscard]] const char* toString(DeviceState s);

struct RecoveryConfig {
  std::int64_t backoff_initial_ns = 100'000'000;  // first reopen attempt 100 ms after a fault
  std::int64_t backoff_max_ns = 5'000'000'000;    // doubling, capped at 5 s
  std::uint32_t max_attempts = 0;  // attempts per episode before Failed; 0 = no limit
};

struct RecoveryCounters {
  std::uint64_t episodes = 0;         // faults that stopped streaming
  std::uint64_t attempts = 0;         // reopen attempts, all episodes
  std::uint64_t recoveries = 0;       // episodes that ended streaming again
  std::uint64_t failed_attempts = 0;  // attempts that did not
};

class Recovery {
 public:
  explicit Recovery(RecoveryConfig config) : config_(config) {}

  [[nodiscard]] DeviceState state() const { return state_; }
  [[nodiscard]] const RecoveryCounters& counters() const { return counters_; }
  // When the next reopen attempt is due (Recovering only).
  [[nodiscard]] std::int64_t nextAttemptNs() const { return next_attempt_ns_; }

  void configured() { state_ = DeviceState::Configured; }
  void streaming() { state_ = DeviceState::Streaming; }
  void closed() { state_ = DeviceState::Closed; }

  // A fault while configured or streaming: Error, then Recovering with the first attempt due
  // after the initial backoff. Returns true when this starts a new episode (log it); a fault
  // while already recovering only reschedules.
  bool fault(std::int64_t now_ns);
  // Recovering and the backoff has passed.
  [[nodiscard]] bool attemptDue(std::int64_t now_ns) const {
    return state_ == DeviceState::Recovering && now_ns >= next_attempt_ns_;
  }
  // The result of an attempt. A failed one doubles the backoff (capped) or, past max_attempts,
  // moves to Failed; a successful one returns to Streaming and resets the backoff.
  void attemptFailed(std::int64_t now_ns);
  void attemptSucceeded();

 private:
  RecoveryConfig config_;
  DeviceState state_ = DeviceState::Closed;
  RecoveryCounters counters_;
  std::int64_t backoff_ns_ = 0;
  std::int64_t next_attempt_ns_ = 0;
  std::uint32_t episode_attempts_ = 0;
};

}  // namespace lumaslam::drivers
