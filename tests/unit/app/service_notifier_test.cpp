// ServiceNotifier against a real notification socket: what systemd would receive.
#include "app/service_notifier.h"

#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "../../common/fake_systemd.h"

namespace lumaslam::app {
namespace {

using lumaslam::testing::FakeSystemd;

constexpr std::int64_t kMs = 1'000'000;

TEST(ServiceNotifier, SendsReadyStatusAndStopping) {
  FakeSystemd systemd(nullptr);
  ServiceNotifier n = ServiceNotifier::fromEnvironment();
  ASSERT_TRUE(n.notifying());
  EXPECT_EQ(n.watchdogIntervalNs(), 0);
  n.ready("running: test");
  EXPECT_EQ(systemd.receive(), "READY=1\nSTATUS=running: test");
  n.status("12 frames");
  EXPECT_EQ(systemd.receive(), "STATUS=12 frames");
  n.stopping("draining");
  EXPECT_EQ(systemd.receive(), "STOPPING=1\nSTATUS=draining");
  // No watchdog requested: poll never pings.
  const std::vector<std::uint64_t> beats = {1, 2};
  EXPECT_FALSE(n.poll(beats, 10 * kMs));
}

TEST(ServiceNotifier, PingsOnlyWhileEveryThreadBeats) {
  FakeSystemd systemd("300000");  // WatchdogSec = 0.3 s: ping at most every 100 ms
  ServiceNotifier n = ServiceNotifier::fromEnvironment();
  ASSERT_EQ(n.watchdogIntervalNs(), 300 * kMs);
  std::vector<std::uint64_t> beats = {10, 20, 30};
  EXPECT_TRUE(n.poll(beats, 1000 * kMs));  // first call: reference point, ping
  EXPECT_EQ(systemd.receive(), "WATCHDOG=1");
  beats = {11, 21, 31};
  EXPECT_FALSE(n.poll(beats, 1050 * kMs));  // too soon (< interval / 3)
  EXPECT_TRUE(n.poll(beats, 1101 * kMs));
  EXPECT_EQ(systemd.receive(), "WATCHDOG=1");
  beats = {12, 22, 31};  // thread 2 stuck
  EXPECT_FALSE(n.poll(beats, 1300 * kMs));
  EXPECT_FALSE(n.poll(beats, 1600 * kMs));
  EXPECT_EQ(systemd.receive(), "") << "no ping while a thread is stuck";
  beats = {13, 23, 32};  // moving again
  EXPECT_TRUE(n.poll(beats, 1700 * kMs));
  EXPECT_EQ(systemd.receive(), "WATCHDOG=1");
  EXPECT_EQ(n.pings(), 3U);
}

TEST(ServiceNotifier, OutsideSystemdEverythingIsANoOp) {
  ::unsetenv("NOTIFY_SOCKET");  // NOLINT(concurrency-mt-unsafe): single-threaded test
  ServiceNotifier n = ServiceNotifier::fromEnvironment();
  EXPECT_FALSE(n.notifying());
  n.ready("x");
  const std::vector<std::uint64_t> beats = {1};
  EXPECT_FALSE(n.poll(beats, 0));
  EXPECT_EQ(n.pings(), 0U);
}

}  // namespace
}  // namespace lumaslam::app
