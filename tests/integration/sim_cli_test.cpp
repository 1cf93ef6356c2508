// `lumaslam sim` end to end: a sequence the rest of the system reads, exit codes, messages,
// and an interrupted run that leaves nothing half-written.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gmock/gmock.h>

#include "cli_harness.h"
#include "io/dataset.h"

namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using SimCli = lumaslam::testing::CliTest;

TEST_F(SimCli, WritesASequenceThatRunPlays) {
  const fs::path seq = dir_ / "seq";
  const fs::path sheet = dir_ / "sheet.png";
  const auto o =
      run({"sim", "--preset", "autoexp", "--seed", "3", "--frames", "45", "--width", "320",
           "--height", "240", "--out", seq.string(), "--contact-sheet", sheet.string(), "-q"});
  ASSERT_EQ(o.exit_code, 0) << o.err;
  EXPECT_THAT(o.err, HasSubstr("fps"));
  for (const char* f : {"times.txt", "camera.txt", "pcalib.txt", "vignette.png", "groundtruth.txt",
                        "truth.json", "images/00044.png"}) {
    EXPECT_TRUE(fs::exists(seq / f)) << f;
  }
  EXPECT_GT(fs::file_size(sheet), 1000U);
  auto ds = lumaslam::io::openDataset(seq.string());
  ASSERT_TRUE(ds) << ds.error().message;
  EXPECT_EQ((*ds)->frames().size(), 45U);
  EXPECT_EQ((*ds)->width(), 320);

  const fs::path out = dir_ / "run";
  const auto r = run({"run", "--source", "dataset:" + seq.string(), "--out", out.string(), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::ifstream in(out / "stats.json");
  const auto stats = nlohmann::json::parse(in);
  EXPECT_EQ(stats["frames"]["in"], 45);

  // eval of the truth against itself, with the truth as the calibration: every error is 0,
  // and a 3 cm shift of every pose is an ATE of 3 cm without alignment.
  const fs::path json = dir_ / "eval.json";
  const fs::path calib = dir_ / "calib";  // what `run` will write into out/photometric/
  fs::create_directories(calib);
  fs::copy_file(seq / "pcalib.txt", calib / "pcalib.txt");
  fs::copy_file(seq / "vignette.png", calib / "vignette.png");
  fs::copy_file(seq / "times.txt", calib / "exposures.txt");
  const auto e = run({"eval", "--gt", seq.string(), "--est", (seq / "groundtruth.txt").string(),
                      "--calib", calib.string(), "--json", json.string()});
  ASSERT_EQ(e.exit_code, 0) << e.err;
  std::ifstream ej(json);
  const auto ev = nlohmann::json::parse(ej);
  EXPECT_EQ(ev["pairs"], 45);
  EXPECT_NEAR(ev["ate"]["rmse"].get<double>(), 0.0, 1e-6);
  EXPECT_NEAR(ev["photometric"]["response_rmse_pct"].get<double>(), 0.0, 1e-6);
  EXPECT_NEAR(ev["photometric"]["vignette_rmse_pct"].get<double>(), 0.0, 1e-6);
  EXPECT_NEAR(ev["photometric"]["exposure_ratio_rmse_pct"].get<double>(), 0.0, 1e-6);
  {
    std::ifstream gt(seq / "groundtruth.txt");
    std::ofstream shifted(dir_ / "shifted.txt");
    std::string line;
    while (std::getline(gt, line)) {
      if (line.empty() || line[0] == '#') {
        continue;
      }
      std::istringstream fields(line);
      std::string t;
      double x = 0;
      fields >> t >> x;
      std::string rest;
      std::getline(fields, rest);
      shifted.precision(17);
      shifted << t << ' ' << x + 0.03 << rest << '\n';
    }
  }
  const auto sh = run({"eval", "--gt", seq.string(), "--est", (dir_ / "shifted.txt").string(),
                       "--align", "none", "--json", json.string()});
  ASSERT_EQ(sh.exit_code, 0) << sh.err;
  std::ifstream sj(json);
  const auto sv = nlohmann::json::parse(sj);
  EXPECT_NEAR(sv["ate"]["rmse"].get<double>(), 0.03, 1e-6);
}

TEST_F(SimCli, BadPresetAndOccupiedFolderAreUsageErrors) {
  const auto bad = run({"sim", "--preset", "nope", "--out", (dir_ / "x").string()});
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_THAT(bad.err, HasSubstr("nope"));
  fs::create_directories(dir_ / "taken");
  std::ofstream(dir_ / "taken" / "mine.txt") << "keep";
  const auto taken = run({"sim", "--frames", "2", "--width", "64", "--height", "48", "--out",
                          (dir_ / "taken").string()});
  EXPECT_EQ(taken.exit_code, 2);
  EXPECT_THAT(taken.err, HasSubstr("--force"));
  EXPECT_TRUE(fs::exists(dir_ / "taken" / "mine.txt"));
  const auto missing_response = run({"sim", "--frames", "2", "--response",
                                     (dir_ / "none.txt").string(), "--out", (dir_ / "y").string()});
  EXPECT_EQ(missing_response.exit_code, 3);
  EXPECT_THAT(missing_response.err, HasSubstr("none.txt"));
}

// The exposure sweep of docs/CALIBRATION.md ("What an exposure sweep gives"): `schedule` spans
// --schedule-octaves around frame 0's exposure over its 4 s period, and --max-exposure-ms clamps
// it, as times.txt records.
TEST_F(SimCli, ExposureScheduleSpansItsOctavesUpToTheLongestExposure) {
  const auto exposures = [&](const std::string& name, const std::string& max_ms) {
    const fs::path seq = dir_ / name;
    const auto o = run({"sim", "--preset", "autoexp", "--frames", "130", "--width", "64",
                        "--height", "48", "--exposure", "schedule", "--schedule-octaves", "2",
                        "--max-exposure-ms", max_ms, "--out", seq.string(), "-q"});
    EXPECT_EQ(o.exit_code, 0) << o.err;
    std::vector<double> e;
    std::ifstream in(seq / "times.txt");
    std::string id;
    double t = 0.0;
    double ms = 0.0;
    while (in >> id >> t >> ms) {
      e.push_back(ms);
    }
    EXPECT_EQ(e.size(), 130U);
    return e;
  };
  const std::vector<double> free = exposures("free", "1000");
  ASSERT_FALSE(free.empty());
  const auto [lo, hi] = std::minmax_element(free.begin(), free.end());
  EXPECT_NEAR(std::log2(*hi / *lo), 2.0, 0.02);
  const double cap = 0.5 * (free.front() + *hi);  // between frame 0's exposure and the peak
  const std::vector<double> clamped = exposures("clamped", std::to_string(cap));
  ASSERT_FALSE(clamped.empty());
  EXPECT_NEAR(*std::max_element(clamped.begin(), clamped.end()), cap, 1e-3);
  EXPECT_NEAR(*std::min_element(clamped.begin(), clamped.end()), *lo, 1e-3 * *lo);
  const auto bad = run({"sim", "--schedule-octaves", "0", "--out", (dir_ / "z").string()});
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_THAT(bad.err, HasSubstr("--schedule-octaves"));
}

TEST_F(SimCli, SigintLeavesNoPartialSequence) {
  const fs::path seq = dir_ / "long";
  const pid_t pid = spawn({"sim", "--preset", "loop", "--width", "160", "--height", "120", "--out",
                           seq.string(), "-q"});
  // Interrupt once it is writing frames (the staging folder has images): on a loaded machine
  // start-up can take a while.
  bool writing = false;
  for (int i = 0; i < 600 && !writing; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    for (const auto& e : fs::directory_iterator(dir_)) {
      writing = writing || (e.path().filename().string().find(".long.partial") == 0 &&
                            fs::exists(e.path() / "images" / "00005.png"));
    }
  }
  ASSERT_TRUE(writing);
  ::kill(pid, SIGINT);
  const auto o = wait(pid);
  EXPECT_NE(o.exit_code, 0);
  EXPECT_THAT(o.err, HasSubstr("interrupted"));
  EXPECT_FALSE(fs::exists(seq));
  for (const auto& e : fs::directory_iterator(dir_)) {
    EXPECT_THAT(e.path().filename().string(), ::testing::Not(HasSubstr("partial")));
  }
}

}  // namespace
