// `lumaslam run` as systemd runs it (Type=notify): READY, STATUS and WATCHDOG messages on the
// notification socket while it works, STOPPING on SIGTERM, and complete, valid outputs after
// the drain.
#include <chrono>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <thread>

#include <gmock/gmock.h>

#include "../common/fake_systemd.h"
#include "cli_harness.h"

namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ServiceCli = lumaslam::testing::CliTest;

TEST_F(ServiceCli, NotifiesReadyWatchdogAndStoppingAndDrainsOnSigterm) {
  const fs::path seq = dir_ / "seq";
  ASSERT_EQ(run({"sim", "--preset", "const", "--frames", "150", "--width", "160", "--height", "120",
                 "--out", seq.string(), "-q"})
                .exit_code,
            0);
  // The run config names the source, as a service's /etc/lumaslam/NAME.yaml does.
  const fs::path config = dir_ / "cam0.yaml";
  std::ofstream(config) << "source: dataset:" << seq.string() << "\nplayer: { realtime: true }\n";

  lumaslam::testing::FakeSystemd systemd("600000", 0);  // WatchdogSec=0.6 s
  const fs::path out = dir_ / "out";
  const pid_t pid = spawn({"run", "--config", config.string(), "--out", out.string(), "-q"});
  std::vector<std::string> messages;
  for (int i = 0; i < 150 && messages.empty(); ++i) {  // READY within 30 s, even on a loaded box
    if (std::string m = systemd.receive(); !m.empty()) {
      messages.push_back(m);
    }
  }
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(1500);
  while (std::chrono::steady_clock::now() < until) {
    if (std::string m = systemd.receive(); !m.empty()) {
      messages.push_back(m);
    }
  }
  ASSERT_EQ(::kill(pid, SIGTERM), 0);
  for (std::string m; !(m = systemd.receive()).empty();) {
    messages.push_back(m);
  }
  const auto o = wait(pid);
  EXPECT_EQ(o.exit_code, 0) << o.err;

  ASSERT_FALSE(messages.empty());
  EXPECT_THAT(messages.front(), HasSubstr("READY=1"));
  std::size_t pings = 0;
  bool stopping = false;
  for (const auto& m : messages) {
    pings += m == "WATCHDOG=1" ? 1 : 0;
    stopping = stopping || m.find("STOPPING=1") != std::string::npos;
  }
  // 1.5 s after READY at one ping per 0.2 s (a third of WatchdogSec) while every thread beats.
  EXPECT_GE(pings, 5U);
  EXPECT_TRUE(stopping);

  std::ifstream in(out / "stats.json");
  const auto stats = nlohmann::json::parse(in);  // complete and valid after the signal
  EXPECT_EQ(stats["stopped_by_signal"], SIGTERM);
  EXPECT_TRUE(stats["service"]["notify"].get<bool>());
  EXPECT_NEAR(stats["service"]["watchdog_interval_s"].get<double>(), 0.6, 1e-9);
  EXPECT_GE(stats["service"]["watchdog_pings"].get<int>(), 5);
  EXPECT_LT(stats["frames"]["in"].get<int>(), 150) << "SIGTERM should have ended it early";
}

TEST_F(ServiceCli, WithoutSourceOrConfigItIsAUsageError) {
  const auto o = run({"run", "--out", (dir_ / "out").string()});
  EXPECT_EQ(o.exit_code, 2);
  EXPECT_THAT(o.err, HasSubstr("source"));
}

}  // namespace
