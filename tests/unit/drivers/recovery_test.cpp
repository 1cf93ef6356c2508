// drivers/common/recovery: the camera state machine and its failure budget on a fake clock.
#include "common/recovery.h"

#include <gtest/gtest.h>

namespace lumaslam::drivers {
namespace {

constexpr std::int64_t kMs = 1'000'000;

RecoveryConfig config(std::uint32_t max_attempts) {
  RecoveryConfig c;
  c.backoff_initial_ns = 100 * kMs;
  c.backoff_max_ns = 1000 * kMs;
  c.max_attempts = max_attempts;
  return c;
}

TEST(Recovery, AFaultStartsOneEpisodeWithDoublingCappedBackoff) {
  Recovery r(config(0));
  r.configured();
  r.streaming();
  std::int64_t t = 0;
  EXPECT_TRUE(r.fault(t));
  EXPECT_EQ(r.state(), DeviceState::Recovering);
  EXPECT_FALSE(r.attemptDue(t + 99 * kMs));
  EXPECT_TRUE(r.attemptDue(t + 100 * kMs));
  // A second fault while recovering is the same episode.
  EXPECT_FALSE(r.fault(t + 10 * kMs));
  EXPECT_EQ(r.counters().episodes, 1U);
  t = r.nextAttemptNs();
  const std::int64_t expected_gaps[] = {200, 400, 800, 1000, 1000};
  for (std::int64_t gap : expected_gaps) {
    r.attemptFailed(t);
    EXPECT_EQ(r.state(), DeviceState::Recovering);
    EXPECT_EQ(r.nextAttemptNs() - t, gap * kMs);
    t = r.nextAttemptNs();
  }
  r.attemptSucceeded();
  EXPECT_EQ(r.state(), DeviceState::Streaming);
  EXPECT_EQ(r.counters().attempts, 6U);
  EXPECT_EQ(r.counters().failed_attempts, 5U);
  EXPECT_EQ(r.counters().recoveries, 1U);
  // The next episode starts from the initial backoff again.
  EXPECT_TRUE(r.fault(t));
  EXPECT_EQ(r.nextAttemptNs() - t, 100 * kMs);
  EXPECT_EQ(r.counters().episodes, 2U);
}

TEST(Recovery, TheBudgetPerEpisodeEndsInFailed) {
  Recovery r(config(3));
  r.streaming();
  ASSERT_TRUE(r.fault(0));
  r.attemptFailed(r.nextAttemptNs());
  r.attemptFailed(r.nextAttemptNs());
  EXPECT_EQ(r.state(), DeviceState::Recovering);
  r.attemptFailed(r.nextAttemptNs());
  EXPECT_EQ(r.state(), DeviceState::Failed);
  EXPECT_FALSE(r.attemptDue(1'000'000 * kMs));
  EXPECT_FALSE(r.fault(0));  // nothing restarts a failed device
  EXPECT_EQ(r.state(), DeviceState::Failed);
}

TEST(Recovery, TheBudgetCountsPerEpisodeNotInTotal) {
  Recovery r(config(2));
  r.streaming();
  for (int episode = 0; episode < 5; ++episode) {
    ASSERT_TRUE(r.fault(0));
    r.attemptFailed(r.nextAttemptNs());
    r.attemptSucceeded();
    EXPECT_EQ(r.state(), DeviceState::Streaming);
  }
  EXPECT_EQ(r.counters().failed_attempts, 5U);
  EXPECT_EQ(r.counters().recoveries, 5U);
}

TEST(Recovery, StatesHaveNames) {
  EXPECT_STREQ(toString(DeviceState::Closed), "closed");
  EXPECT_STREQ(toString(DeviceState::Recovering), "recovering");
  EXPECT_STREQ(toString(DeviceState::Failed), "failed");
}

}  // namespace
}  // namespace lumaslam::drivers
