#pragma once
// systemd service integration (Type=notify): READY=1 once the pipeline runs, STATUS= lines,
// WATCHDOG=1 pings and STOPPING=1 on the way out, through libsystemd's sd_notify. Outside
// systemd (no NOTIFY_SOCKET) every call is a no-op.
//
// The watchdog is pinged only while the process is really working: poll() gets the pipeline's
// per-thread heartbeat counters (Runner::heartbeats) and pings when every one of them has moved
// since the previous ping and a third of WatchdogSec has passed. A thread stuck inside a call
// (a hung driver, a stage that never returns) stops its counter, the pings stop, and systemd
// kills and restarts the service (Restart=on-failure) instead of leaving a zombie camera.
//
// Thread-safety: thread-bound (the main thread's monitoring loop).

#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace lumaslam::app {

class ServiceNotifier {
 public:
  // Reads NOTIFY_SOCKET / WATCHDOG_USEC / WATCHDOG_PID through sd_watchdog_enabled().
  static ServiceNotifier fromEnvironment();

  [[nodiscard]] bool notifying() const { return notify_; }
  // 0 when systemd asked for no watchdog.
  [[nodiscard]] std::int64_t watchdogIntervalNs() const { return watchdog_ns_; }

  void ready(const std::string& status);
  void status(const std::string& status);
  void stopping(const std::string& status);
  // Pings WATCHDOG=1 if every heartbeat advanced since the last ping and interval/3 has passed.
  // Returns true when it pinged. Logs once per stall which thread stopped.
  bool poll(std::span<const std::uint64_t> heartbeats, std::int64_t now_ns);

  [[nodiscard]] std::uint64_t pings() const { return pings_; }

 private:
  void send(const std::string& message) const;

  bool notify_ = false;
  std::int64_t watchdog_ns_ = 0;
  std::int64_t last_ping_ns_ = 0;
  std::vector<std::uint64_t> last_beats_;
  std::uint64_t pings_ = 0;
  bool stall_logged_ = false;
};

}  // namespace lumaslam::app
