// `lumaslam eval` end to end, as a user runs it: the reference figures through the binary and
// its JSON, the plot file, exit codes and one-line messages.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "cli_harness.h"
#include "core/image.h"
#include "io/photometric_files.h"
#include "io/trajectory.h"

namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

const std::string kTraj = std::string(LUMASLAM_SHARED_DATA_DIR) + "/trajectories";

void expectFourDigits(double value, double reference, const char* what) {
  const double unit = std::pow(10.0, std::floor(std::log10(std::abs(reference))) - 3);
  EXPECT_LT(std::abs(value - reference), 0.5 * unit)
      << what << ": " << value << " vs reference " << reference;
}

std::size_t lineCount(const std::string& s) {
  std::size_t n = 0;
  for (const char c : s) {
    n += c == '\n' ? 1 : 0;
  }
  return n;
}

class EvalCli : public lumaslam::testing::CliTest {
 protected:
  // `lumaslam eval ARGS...`
  lumaslam::testing::Outcome run(std::vector<std::string> args) {
    args.insert(args.begin(), "eval");
    return CliTest::run(args);
  }

  nlohmann::json readJson(const fs::path& p) {
    std::ifstream in(p);
    EXPECT_TRUE(in.good()) << "no " << p;
    return nlohmann::json::parse(in);  // throws (the test fails) on invalid JSON
  }
};

TEST_F(EvalCli, Freiburg1XyzReferenceFiguresThroughJson) {
  const std::string gt = kTraj + "/freiburg1_xyz-groundtruth.txt";
  const std::string est = kTraj + "/freiburg1_xyz-rgbdslam.txt";
  if (!fs::exists(gt) || !fs::exists(est)) {
    GTEST_SKIP() << "shared data missing: " << kTraj;
  }
  const fs::path json = dir_ / "eval.json";
  const fs::path svg = dir_ / "plot.svg";
  const lumaslam::testing::Outcome o =
      run({"--gt", gt, "--est", est, "--json", json.string(), "--plot", svg.string()});
  ASSERT_EQ(o.exit_code, 0) << o.err;
  const auto j = readJson(json);
  EXPECT_EQ(j["pairs"], 786);
  EXPECT_EQ(j["alignment"], "se3");
  EXPECT_EQ(j["gt"]["format"], "tum");
  EXPECT_DOUBLE_EQ(j["max_dt_s"].get<double>(), 0.02);
  expectFourDigits(j["ate"]["rmse"].get<double>(), 0.013473, "ATE rmse");
  expectFourDigits(j["ate"]["mean"].get<double>(), 0.012029, "ATE mean");
  expectFourDigits(j["ate"]["max"].get<double>(), 0.034727, "ATE max");
  EXPECT_EQ(j["rpe"]["unit"], "s");
  EXPECT_DOUBLE_EQ(j["rpe"]["delta"].get<double>(), 1.0);
  expectFourDigits(j["rpe"]["trans_rmse"].get<double>(), 0.021217, "RPE trans rmse");
  expectFourDigits(j["rpe"]["rot_rmse_deg"].get<double>(), 0.934480, "RPE rot rmse");
  EXPECT_TRUE(j["photometric"].is_null());
  EXPECT_TRUE(j["unavailable"].contains("photometric"));
  EXPECT_GT(j["tracked_fraction"].get<double>(), 0.0);
  // The human table is on stdout; logs (what was detected) on stderr.
  EXPECT_THAT(o.out, HasSubstr("ATE [m]"));
  EXPECT_THAT(o.out, HasSubstr("786"));
  EXPECT_THAT(o.err, HasSubstr("TUM trajectory"));
  const std::string plot = slurp(svg);
  EXPECT_EQ(plot.rfind("<svg", 0), 0U);
  EXPECT_THAT(plot, HasSubstr("<polyline id=\"gt\""));
  EXPECT_THAT(plot, HasSubstr("<polyline id=\"est\""));
  EXPECT_THAT(plot, HasSubstr("</svg>"));
}

TEST_F(EvalCli, KittiPosesWithTimesFiles) {
  const std::string gt = kTraj + "/KITTI_00_gt.txt";
  const std::string est = kTraj + "/KITTI_00_ORB.txt";
  const std::string times = kTraj + "/KITTI_00_gt_times.txt";
  if (!fs::exists(gt) || !fs::exists(est) || !fs::exists(times)) {
    GTEST_SKIP() << "shared data missing: " << kTraj;
  }
  const fs::path json = dir_ / "kitti.json";
  const lumaslam::testing::Outcome o = run({"--gt", gt, "--gt-times", times, "--est", est,
                                            "--est-times", times, "--json", json.string()});
  ASSERT_EQ(o.exit_code, 0) << o.err;
  const auto j = readJson(json);
  EXPECT_EQ(j["pairs"], 4541);
  EXPECT_EQ(j["gt"]["format"], "kitti");
  expectFourDigits(j["ate"]["rmse"].get<double>(), 1.30345, "APE rmse");
  expectFourDigits(j["ate"]["mean"].get<double>(), 1.15700, "APE mean");
  expectFourDigits(j["ate"]["max"].get<double>(), 3.58795, "APE max");
}

TEST_F(EvalCli, MissingFileIsInputErrorNamingIt) {
  const std::string missing = (dir_ / "no_such_trajectory.txt").string();
  std::ofstream(dir_ / "gt.txt") << "1.0 0 0 0 0 0 0 1\n2.0 1 0 0 0 0 0 1\n";
  const lumaslam::testing::Outcome o = run({"--gt", (dir_ / "gt.txt").string(), "--est", missing});
  EXPECT_EQ(o.exit_code, 3);
  EXPECT_THAT(o.err, HasSubstr(missing));
  EXPECT_EQ(lineCount(o.err), 1U) << o.err;  // one line: the error
  EXPECT_TRUE(o.out.empty());
}

TEST_F(EvalCli, MalformedFileIsInputErrorWithLine) {
  std::ofstream(dir_ / "gt.txt") << "1.0 0 0 0 0 0 0 1\n2.0 1 0 0 0 0 0 1\n";
  std::ofstream(dir_ / "est.txt") << "1.0 0 0 0 0 0 0 1\n2.0 1 0 0 0 0 1\n";  // 7 columns
  const lumaslam::testing::Outcome o =
      run({"--gt", (dir_ / "gt.txt").string(), "--est", (dir_ / "est.txt").string()});
  EXPECT_EQ(o.exit_code, 3);
  EXPECT_THAT(o.err, HasSubstr((dir_ / "est.txt").string() + ":2"));
}

TEST_F(EvalCli, BadOptionsAreUsageErrors) {
  std::ofstream(dir_ / "t.txt") << "1.0 0 0 0 0 0 0 1\n";
  const std::string t = (dir_ / "t.txt").string();
  EXPECT_EQ(run({"--gt", t, "--est", t, "--align", "affine"}).exit_code, 2);
  EXPECT_EQ(run({"--gt", t, "--est", t, "--bogus"}).exit_code, 2);
  EXPECT_EQ(run({"--gt", t}).exit_code, 2);  // --est is required
  EXPECT_EQ(run({"--gt", t, "--est", t, "--max-dt", "-1"}).exit_code, 2);
  EXPECT_EQ(run({"--gt", t, "--est", t, "--rpe-unit", "parsecs"}).exit_code, 2);
  const lumaslam::testing::Outcome calib = run({"--gt", t, "--est", t, "--calib", dir_.string()});
  EXPECT_EQ(calib.exit_code, 2);  // photometric truth needs a sequence folder
  EXPECT_THAT(calib.err, HasSubstr("--calib"));
  EXPECT_EQ(run({"--help"}).exit_code, 0);
}

// A small sim-like folder: groundtruth.txt, times.txt with exposures, pcalib.txt, vignette.png.
void writeSequence(const fs::path& d, int n) {
  fs::create_directories(d);
  lumaslam::io::Trajectory gt;
  std::ofstream times(d / "times.txt");
  for (int i = 0; i < n; ++i) {
    const double s = 0.04 * i;
    lumaslam::io::StampedPose p;
    p.t_ns = 40'000'000LL * i;
    p.t = Eigen::Vector3d(std::sin(0.3 * s), std::cos(0.2 * s), 0.1 * s);
    p.q = Eigen::Quaterniond(Eigen::AngleAxisd(0.05 * s, Eigen::Vector3d::UnitZ()));
    gt.push_back(p);
    times << i << ' ' << s << ' ' << 10.0 + (i % 5) << '\n';
  }
  ASSERT_TRUE(lumaslam::io::writeTumTrajectory((d / "groundtruth.txt").string(), gt));
  lumaslam::io::InverseResponse g{};
  for (std::size_t k = 0; k < g.size(); ++k) {
    g[k] = static_cast<float>(k * (k + 10));
  }
  ASSERT_TRUE(lumaslam::io::writePcalib((d / "pcalib.txt").string(), g));
  lumaslam::ImageF32 v(16, 12);
  for (int y = 0; y < 12; ++y) {
    for (int x = 0; x < 16; ++x) {
      v(x, y) = 1.0F - 0.02F * static_cast<float>(std::abs(x - 8) + std::abs(y - 6));
    }
  }
  ASSERT_TRUE(lumaslam::io::writeVignette((d / "vignette.png").string(), v.view()));
}

TEST_F(EvalCli, SequenceFolderWithCalibration) {
  const fs::path seq = dir_ / "seq";
  writeSequence(seq, 400);  // 16 s
  const fs::path calib = dir_ / "calib";
  fs::create_directories(calib);
  // The truth's own files, the response at another scale, exposures at another scale.
  lumaslam::io::InverseResponse g{};
  for (std::size_t k = 0; k < g.size(); ++k) {
    g[k] = 3.0F * static_cast<float>(k * (k + 10));
  }
  ASSERT_TRUE(lumaslam::io::writePcalib((calib / "pcalib.txt").string(), g));
  fs::copy_file(seq / "vignette.png", calib / "vignette.png");
  {
    std::ofstream e(calib / "exposures.txt");
    for (int i = 0; i < 400; i += 2) {
      e << 0.04 * i << ' ' << 0.5 * (10.0 + (i % 5)) << '\n';
    }
  }
  const fs::path json = dir_ / "seq.json";
  const std::string gt_file = (seq / "groundtruth.txt").string();
  const lumaslam::testing::Outcome o = run(
      {"--gt", seq.string(), "--est", gt_file, "--json", json.string(), "--calib", calib.string()});
  ASSERT_EQ(o.exit_code, 0) << o.err;
  const auto j = readJson(json);
  EXPECT_EQ(j["gt"]["source"], "tum_monovo_folder");
  EXPECT_DOUBLE_EQ(j["max_dt_s"].get<double>(), 0.001);  // monoVO default
  EXPECT_EQ(j["pairs"], 400);
  EXPECT_DOUBLE_EQ(j["tracked_fraction"].get<double>(), 1.0);
  EXPECT_LT(j["ate"]["rmse"].get<double>(), 1e-9);
  ASSERT_FALSE(j["monovo"].is_null()) << j["unavailable"].dump();
  EXPECT_LT(j["monovo"]["e_align"].get<double>(), 1e-9);
  const auto& ph = j["photometric"];
  EXPECT_LT(ph["response_rmse_pct"].get<double>(), 1e-3);
  EXPECT_LT(ph["vignette_rmse_pct"].get<double>(), 1e-9);
  EXPECT_LT(ph["exposure_ratio_rmse_pct"].get<double>(), 1e-9);
  EXPECT_EQ(ph["exposure_pairs"], 200);
  EXPECT_NEAR(ph["exposure_scale"].get<double>(), 2.0, 1e-9);

  // A vignette of another size is an input error naming both files.
  lumaslam::ImageF32 small(8, 6);
  small.fill(1.0F);
  ASSERT_TRUE(lumaslam::io::writeVignette((calib / "vignette.png").string(), small.view()));
  const lumaslam::testing::Outcome bad =
      run({"--gt", seq.string(), "--est", gt_file, "--calib", calib.string()});
  EXPECT_EQ(bad.exit_code, 3);
  EXPECT_THAT(bad.err, HasSubstr("vignette.png"));
}

}  // namespace
