#include "app/service_notifier.h"

#include <cstdlib>
#include <systemd/sd-daemon.h>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

namespace lumaslam::app {

ServiceNotifier ServiceNotifier::fromEnvironment() {
  ServiceNotifier n;
  // Read once at start-up, before any thread exists.
  const char* socket = std::getenv("NOTIFY_SOCKET");  // NOLINT(concurrency-mt-unsafe)
  n.notify_ = socket != nullptr && *socket != '\0';
  std::uint64_t usec = 0;
  if (n.notify_ && sd_watchdog_enabled(0, &usec) > 0 && usec > 0) {
    n.watchdog_ns_ = static_cast<std::int64_t>(usec) * 1000;
  }
  return n;
}

void ServiceNotifier::send(const std::string& message) const {
  if (!notify_) {
    return;
  }
  if (const int r = sd_notify(0, message.c_str()); r < 0) {
    spdlog::warn("sd_notify failed ({}): {}", r, message);
  }
}

void ServiceNotifier::ready(const std::string& status) {
  send(fmt::format("READY=1\nSTATUS={}", status));
}

void ServiceNotifier::status(const std::string& status) {
  send("STATUS=" + status);
}

void ServiceNotifier::stopping(const std::string& status) {
  send(fmt::format("STOPPING=1\nSTATUS={}", status));
}

bool ServiceNotifier::poll(std::span<const std::uint64_t> heartbeats, std::int64_t now_ns) {
  if (!notify_ || watchdog_ns_ == 0) {
    return false;
  }
  if (last_beats_.size() != heartbeats.size()) {
    // First call: the reference point; ping at once (the threads were just started).
    last_beats_.assign(heartbeats.begin(), heartbeats.end());
    last_ping_ns_ = now_ns;
    send("WATCHDOG=1");
    ++pings_;
    return true;
  }
  if (now_ns - last_ping_ns_ < watchdog_ns_ / 3) {
    return false;
  }
  for (std::size_t i = 0; i < heartbeats.size(); ++i) {
    if (heartbeats[i] == last_beats_[i]) {
      if (!stall_logged_) {
        spdlog::error(
            "pipeline thread {} ({}) made no progress for {:.1f} s: not pinging the "
            "watchdog",
            i, i == 0 ? "source" : fmt::format("stage {}", i - 1),
            static_cast<double>(now_ns - last_ping_ns_) * 1e-9);
        stall_logged_ = true;
      }
      return false;
    }
  }
  stall_logged_ = false;
  last_beats_.assign(heartbeats.begin(), heartbeats.end());
  last_ping_ns_ = now_ns;
  send("WATCHDOG=1");
  ++pings_;
  return true;
}

}  // namespace lumaslam::app
