#include "pipeline/shutdown.h"

#include <atomic>
#include <cerrno>
#include <cstring>
#include <signal.h>
#include <string>

namespace lumaslam::pipeline::shutdown {

namespace {

// Lock-free atomics are async-signal-safe (a mutex-backed one would not be).
std::atomic<bool> g_requested{false};
std::atomic<int> g_signal{0};
std::atomic<bool> g_installed{false};
static_assert(std::atomic<bool>::is_always_lock_free && std::atomic<int>::is_always_lock_free,
              "signal flags must be lock-free to be async-signal-safe");

struct sigaction g_old_int {};
struct sigaction g_old_term {};

extern "C" void onSignal(int sig) {
  if (g_requested.exchange(true, std::memory_order_acq_rel)) {
    // Second signal: the drain is taking too long for the operator. Let the next one kill us.
    signal(sig, SIG_DFL);
  }
  g_signal.store(sig, std::memory_order_release);
}

}  // namespace

Result<void> install() {
  if (g_installed.load(std::memory_order_acquire)) {
    return ok();
  }
  struct sigaction sa {};
  sa.sa_handler = &onSignal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;  // no SA_RESTART: a blocking device read returns EINTR and sees the flag
  if (sigaction(SIGINT, &sa, &g_old_int) != 0 || sigaction(SIGTERM, &sa, &g_old_term) != 0) {
    const int err = errno;
    return makeError(ErrorKind::Internal, std::string("sigaction failed: ") +
                                              std::strerror(err));  // NOLINT(concurrency-mt-unsafe)
  }
  g_installed.store(true, std::memory_order_release);
  return ok();
}

void uninstall() {
  if (!g_installed.exchange(false, std::memory_order_acq_rel)) {
    return;
  }
  sigaction(SIGINT, &g_old_int, nullptr);
  sigaction(SIGTERM, &g_old_term, nullptr);
}

bool requested() {
  return g_requested.load(std::memory_order_acquire);
}
int signalNumber() {
  return g_signal.load(std::memory_order_acquire);
}
void request() {
  g_requested.store(true, std::memory_order_release);
}
void reset() {
  g_requested.store(false, std::memory_order_release);
  g_signal.store(0, std::memory_order_release);
}

}  // namespace lumaslam::pipeline::shutdown
