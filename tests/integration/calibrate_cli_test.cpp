// `lumaslam calibrate` and `lumaslam run --photometric online` end to end on a simulated
// auto-exposure sequence: the files DSO reads, the figures against the truth, persistence of a
// validated calibration (start from it, re-check it, re-open a wrong one), and bad input.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "cli_harness.h"
#include "io/photometric_files.h"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using ::testing::HasSubstr;

// Regression bounds on this sequence (autoexp, seed 2, 320x240, 300 frames), above what the
// estimator reaches today with a margin for other floating-point rounding (aarch64's FMA):
// measured 2026-12-14 with flat sampling: validated at frame 192, response 3.9 %, vignette
// 1.3 %, exposure 1.0 %, re-check median 0.2 % (before it: 3.7 %, 5.8 %, 14.8 %, 1.3 %, not
// validated). The response is NOT at the 1 % bar of DESIGN.md §9 (docs/CALIBRATION.md, issue 5).
constexpr double kMaxResponseRmsePct = 5.0;
// On the levels the fit observed (calibration.json's response.observed_levels; 15-168 here),
// after the best scale: measured 0.49 % (2026-12-24; whole range 3.8 %). Held to DESIGN.md's 1 %
// bar: ratio pairs fix g only up to a scale and only where samples lie, so this is the part the
// data decide.
constexpr double kMaxObservedResponseRmsePct = 1.0;
// Whole image, with two terms since the samples stop at R = 0.80 (VignetteEstimationOptions::
// full_model_radius): measured 0.27 % (2026-12-24; 1.29 % with the R^6 term), held to the 1 % bar.
constexpr double kMaxVignetteRmsePct = 1.0;
// Within the radius the vignette's samples reached (0.80 here): measured 0.24 % (2026-12-24;
// 0.55 % with the R^6 term), held to the 1 % bar.
constexpr double kMaxObservedVignetteRmsePct = 1.0;
constexpr double kMaxExposureRmsePct = 2.0;
constexpr double kMaxRecheckMedianError = 0.01;

json readJson(const fs::path& p) {
  std::ifstream in(p);
  return json::parse(in);
}

std::vector<std::vector<std::string>> rows(const fs::path& p) {
  std::ifstream in(p);
  std::vector<std::vector<std::string>> out;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') {
      continue;
    }
    std::istringstream f(line);
    std::vector<std::string> r;
    std::string t;
    while (f >> t) {
      r.push_back(t);
    }
    out.push_back(r);
  }
  return out;
}

class CalibrateCli : public lumaslam::testing::CliTest {
 protected:
  // One sequence for every test of the suite (rendering is the slow part: minutes under ASan).
  // ctest runs each test in its own process, so it is kept beside the binary that rendered it,
  // named by that binary's time stamp (a rebuilt simulator renders it again), and rendered into
  // a temporary folder renamed into place (two tests starting at once cannot see half of it).
  static fs::path sequence() {
    const auto stamp = fs::last_write_time(LUMASLAM_BINARY).time_since_epoch().count();
    return fs::path(LUMASLAM_BINARY).parent_path() / "test-cache" /
           ("calib_autoexp2_300_" + std::to_string(stamp));
  }
  void SetUp() override {
    CliTest::SetUp();
    if (!fs::exists(seq_ / "times.txt")) {
      std::error_code ec;
      for (const auto& e : fs::directory_iterator(seq_.parent_path(), ec)) {
        if (e.path().filename().string().rfind("calib_autoexp2_300_", 0) == 0 &&
            e.path().filename().string().find(seq_.filename().string()) != 0) {
          fs::remove_all(e.path(), ec);  // rendered by an older binary
        }
      }
      const fs::path tmp = seq_.string() + ".tmp" + std::to_string(::getpid());
      const auto o = run({"sim", "--preset", "autoexp", "--seed", "2", "--frames", "300", "--width",
                          "320", "--height", "240", "--out", tmp.string(), "-q"});
      ASSERT_EQ(o.exit_code, 0) << o.err;
      fs::rename(tmp, seq_, ec);  // fails when another test got there first: theirs is used
      fs::remove_all(tmp, ec);
    }
    ASSERT_TRUE(fs::exists(seq_ / "times.txt")) << seq_;
  }
  const fs::path seq_ = sequence();
};

// Long accuracy runs: suites named *Accuracy are skipped by the sanitizer and emulator runs
// (CMakePresets.json); the dev build runs them.
class CalibrateCliAccuracy : public CalibrateCli {};

TEST_F(CalibrateCliAccuracy, WritesDsoReadableFilesCloseToTheTruth) {
  const fs::path out = dir_ / "calib";
  const auto o = run({"calibrate", "--source", "dataset:" + seq_.string(), "--out", out.string(),
                      "--truth", seq_.string()});
  ASSERT_EQ(o.exit_code, 0) << o.err;
  EXPECT_THAT(o.out, HasSubstr("vs truth"));

  // pcalib.txt: 256 strictly increasing values (DSO's gamma= file), readable by our reader.
  auto g = lumaslam::io::readPcalib((out / "pcalib.txt").string());
  ASSERT_TRUE(g) << g.error().message;
  for (std::size_t i = 1; i < g->size(); ++i) {
    EXPECT_GT((*g)[i], (*g)[i - 1]) << i;
  }
  // vignette.png: 16-bit at the input resolution (DSO's vignette= file), maximum 1 at the centre.
  const cv::Mat v = cv::imread((out / "vignette.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(v.empty());
  EXPECT_EQ(v.type(), CV_16U);
  EXPECT_EQ(v.cols, 320);
  EXPECT_EQ(v.rows, 240);
  EXPECT_GE(v.at<std::uint16_t>(120, 160), 65000);
  // exposures.txt: one line per frame, id t_s estimated metadata.
  const auto ex = rows(out / "exposures.txt");
  ASSERT_EQ(ex.size(), 300U);
  for (const auto& r : ex) {
    ASSERT_EQ(r.size(), 4U);
    EXPECT_GT(std::stod(r[2]), 0.0);
  }
  const json c = readJson(out / "calibration.json");
  EXPECT_EQ(c["frames"], 300);
  EXPECT_TRUE(c["has_estimate"].get<bool>());
  EXPECT_EQ(c["state"], "validated");
  EXPECT_GT(c["response_pairs"].get<int>(), 10);
  EXPECT_GT(c["vignette_pairs"].get<int>(), 10);
  EXPECT_GT(c["correspondences"]["accepted"].get<int>(), 1000);
  // Every correspondence is either accepted or rejected for one named reason.
  const json& k = c["correspondences"];
  EXPECT_EQ(k["input"].get<long>(),
            k["accepted"].get<long>() + k["border"].get<long>() +
                k["displacement_outliers"].get<long>() + k["direction_outliers"].get<long>() +
                k["black_or_saturated"].get<long>() + k["order_contradictions"].get<long>() +
                k["refine_failures"].get<long>() + k["not_flat"].get<long>() +
                k["out_of_capacity"].get<long>());
  EXPECT_EQ(k["out_of_capacity"], 0);  // the stores are sized for every tracked feature
  EXPECT_TRUE(c["vignette"]["corner"].get<double>() < 1.0);
  const json& e = c["truth_errors"];
  EXPECT_LE(e["response_rmse_pct"].get<double>(), kMaxResponseRmsePct);
  // The observed range: inside the unclipped levels, and no wider than the samples (nothing
  // of this scene lies between ~170 and the clip).
  const json& seen = c["response"]["observed_levels"];
  ASSERT_TRUE(seen.is_array()) << c["response"].dump();
  EXPECT_GE(seen[0].get<int>(), 3);
  EXPECT_LT(seen[0].get<int>(), seen[1].get<int>());
  EXPECT_LT(seen[1].get<int>(), 200);
  EXPECT_THAT(o.out, HasSubstr("response observed on levels"));
  EXPECT_LE(e["response_rmse_observed_pct"].get<double>(), kMaxObservedResponseRmsePct);
  // The vignette's samples reach R ~ 0.8 here, not the corners; within it the fit is closer.
  const double radius = c["vignette"]["observed_radius"].get<double>();
  EXPECT_GT(radius, 0.5);
  EXPECT_LE(radius, 1.0);
  EXPECT_THAT(o.out, HasSubstr("vignette observed out to R ="));
  // Short of the corners R^6 is not fitted (VignetteEstimationOptions::full_model_radius).
  ASSERT_LT(radius, 0.9);
  EXPECT_EQ(c["vignette"]["terms"], 2);
  EXPECT_EQ(c["vignette"]["v3"].get<double>(), 0.0);
  EXPECT_THAT(o.out, HasSubstr("vignette fitted with 2 terms"));
  EXPECT_LE(e["vignette_rmse_observed_pct"].get<double>(), kMaxObservedVignetteRmsePct);
  EXPECT_LE(e["vignette_rmse_pct"].get<double>(), kMaxVignetteRmsePct);
  EXPECT_LE(e["exposure_rmse_pct"].get<double>(), kMaxExposureRmsePct);
  EXPECT_LE(c["recheck"]["median_error"].get<double>(), kMaxRecheckMedianError);
  // The second pass's log lines say they are the re-check's, not the run's.
  EXPECT_EQ(c["recheck"]["state"], "validated");
  EXPECT_THAT(o.err, HasSubstr("calibration: validated at frame"));
  EXPECT_THAT(o.err, HasSubstr("calibration re-check: validated at frame"));
  const std::string svg = slurp(out / "report.svg");
  for (const char* id : {"id=\"response\"", "id=\"response_truth\"", "id=\"vignette\"",
                         "id=\"vignette_truth\"", "id=\"exposure\"", "id=\"vignette_image\""}) {
    EXPECT_THAT(svg, HasSubstr(id));
  }
  EXPECT_THAT(svg, HasSubstr("class=\"unobserved\""));  // the extrapolated top is shaded

  // The same files through `lumaslam eval --calib`: the figures agree (the files round-trip).
  const fs::path ej = dir_ / "eval.json";
  const auto ev = run({"eval", "--gt", seq_.string(), "--est", (seq_ / "groundtruth.txt").string(),
                       "--calib", out.string(), "--json", ej.string()});
  ASSERT_EQ(ev.exit_code, 0) << ev.err;
  const json j = readJson(ej);
  EXPECT_NEAR(j["photometric"]["response_rmse_pct"].get<double>(),
              e["response_rmse_pct"].get<double>(), 0.05);
  EXPECT_NEAR(j["photometric"]["response_rmse_observed_pct"].get<double>(),
              e["response_rmse_observed_pct"].get<double>(), 0.05);
  EXPECT_EQ(j["photometric"]["response_observed_levels"], seen);
  EXPECT_NEAR(j["photometric"]["vignette_rmse_observed_pct"].get<double>(),
              e["vignette_rmse_observed_pct"].get<double>(), 0.05);
  EXPECT_DOUBLE_EQ(j["photometric"]["vignette_observed_radius"].get<double>(), radius);
  EXPECT_NEAR(j["photometric"]["vignette_rmse_pct"].get<double>(),
              e["vignette_rmse_pct"].get<double>(), 0.05);
}

TEST_F(CalibrateCliAccuracy, IsDeterministic) {
  const fs::path a = dir_ / "a";
  const fs::path b = dir_ / "b";
  for (const auto& out : {a, b}) {
    const auto o = run({"calibrate", "--source", "dataset:" + seq_.string(), "--out", out.string(),
                        "--max-frames", "180", "-q"});
    ASSERT_EQ(o.exit_code, 0) << o.err;
  }
  EXPECT_EQ(slurp(a / "pcalib.txt"), slurp(b / "pcalib.txt"));
  EXPECT_EQ(slurp(a / "exposures.txt"), slurp(b / "exposures.txt"));
}

// A saved calibration holding the truth is started from, re-checked and confirmed; a wrong one
// (linear response, no vignette) fails its re-check, is re-opened and is not kept as validated.
// Two full online runs (3.5 minutes under ASan): left out of the ASan run by name
// (CMakePresets.json) to keep CI within its budget; the same code runs under ASan in the
// RunCli/SlamCli online tests.
TEST_F(CalibrateCli, RunStartsFromASavedCalibrationAndReopensAWrongOne) {
  const json truth = readJson(seq_ / "truth.json");
  const auto save = [&](const fs::path& out, bool correct) {
    const fs::path p = out / "photometric";
    fs::create_directories(p);
    json c = {{"format", "lumaslam-calibration-1"},
              {"width", 320},
              {"height", 240},
              {"validated", true},
              {"response", {{"model", "emor"}}}};
    if (correct) {
      fs::copy_file(seq_ / "pcalib.txt", p / "pcalib.txt");
      c["vignette"] = {{"v1", truth["vignette"]["v1"]},
                       {"v2", truth["vignette"]["v2"]},
                       {"v3", truth["vignette"]["v3"]}};
    } else {
      std::ofstream lin(p / "pcalib.txt");
      for (int m = 0; m < 256; ++m) {
        lin << m << (m == 255 ? "\n" : " ");
      }
      c["vignette"] = {{"v1", 0.0}, {"v2", 0.0}, {"v3", 0.0}};
    }
    std::ofstream(p / "calibration.json") << c.dump(2);
  };

  const fs::path good = dir_ / "good";
  save(good, true);
  auto o = run({"run", "--source", "dataset:" + seq_.string(), "--photometric", "online", "--out",
                good.string(), "-q"});
  ASSERT_EQ(o.exit_code, 0) << o.err;
  json s = readJson(good / "stats.json");
  EXPECT_TRUE(s["calibration"]["started_from_saved"].get<bool>());
  EXPECT_EQ(s["calibration"]["state"], "validated");
  EXPECT_EQ(s["calibration"]["validation"]["reopened"], 0);
  EXPECT_FALSE(s["calibration_validated_frame"].is_null());
  const auto& alloc = s["heap_allocations_after_warmup"];
  if (alloc["counting_available"].get<bool>()) {  // not in sanitizer builds
    EXPECT_EQ(alloc["per_frame_path"], 0) << alloc.dump();
    // The calibration thread allocates only in the frames that estimate, validate or re-open
    // (fits, baking, saving): not in those that pair and store samples, nor in those that only
    // re-check once validated (this run has many: it validates early on the saved calibration).
    const json& ca = s["calibration"]["thread"]["heap_allocations"];
    ASSERT_TRUE(ca.is_object()) << s["calibration"]["thread"].dump();
    EXPECT_EQ(ca["in_other_frames_estimating"], 0) << ca.dump();
    EXPECT_EQ(ca["in_other_frames_validated"], 0) << ca.dump();
    EXPECT_GT(s["calibration"]["frames"].get<long>(),
              s["calibration_validated_frame"].get<long>() + 50);
  }
  EXPECT_GT(s["photometric"]["tables_swapped"].get<int>(), 0);  // the saved tables were used

  const fs::path bad = dir_ / "bad";
  save(bad, false);
  o = run({"run", "--source", "dataset:" + seq_.string(), "--photometric", "online", "--out",
           bad.string(), "-q"});
  ASSERT_EQ(o.exit_code, 0) << o.err;
  EXPECT_THAT(o.err, HasSubstr("re-opened"));
  s = readJson(bad / "stats.json");
  EXPECT_GE(s["calibration"]["validation"]["reopened"].get<int>(), 1);
  // The wrong calibration is not left behind as validated for the next start.
  const json kept = readJson(bad / "photometric" / "calibration.json");
  EXPECT_EQ(kept["validated"].get<bool>(), s["calibration"]["state"] == "validated");
  EXPECT_NE(slurp(bad / "photometric" / "pcalib.txt").substr(0, 20),
            std::string("0 1 2 3 4 5 6 7 8 9"));
}

TEST_F(CalibrateCli, BadInputIsAOneLineErrorWithItsExitCode) {
  auto o = run({"calibrate", "--source", "dataset:" + (dir_ / "nope").string(), "--out",
                (dir_ / "o").string()});
  EXPECT_EQ(o.exit_code, 3);
  EXPECT_THAT(o.err, HasSubstr((dir_ / "nope").string()));
  o = run({"calibrate", "--source", "v4l2:/dev/video9", "--out", (dir_ / "o").string()});
  EXPECT_EQ(o.exit_code, 4);
  EXPECT_THAT(o.err, HasSubstr("--photometric online"));
  // Fixed exposure: no pair with an exposure change, so no response can be estimated.
  const fs::path fixed = dir_ / "fixed";
  o = run({"sim", "--preset", "const", "--frames", "40", "--width", "320", "--height", "240",
           "--exposure", "fixed", "--out", fixed.string(), "-q"});
  ASSERT_EQ(o.exit_code, 0) << o.err;
  o = run({"calibrate", "--source", "dataset:" + fixed.string(), "--out", (dir_ / "o").string()});
  EXPECT_EQ(o.exit_code, 3);
  EXPECT_THAT(o.err, HasSubstr("no calibration could be estimated"));
  EXPECT_FALSE(fs::exists(dir_ / "o" / "pcalib.txt"));
  // A broken config is a usage error naming the key.
  std::ofstream(dir_ / "bad.yaml") << "photometric:\n  vignette_gap: 40\n";
  o = run({"calibrate", "--source", "dataset:" + fixed.string(), "--out", (dir_ / "o").string(),
           "--config", (dir_ / "bad.yaml").string()});
  EXPECT_EQ(o.exit_code, 2);
  EXPECT_THAT(o.err, HasSubstr("photometric.vignette_gap"));
}

// Left out of the ASan run like the test above (3.5 minutes there); the ratio estimation runs
// under ASan in the estimator unit tests.
// Without exposure metadata the ratios are estimated from the images: files are written, the
// output says the validation error cannot be measured (not a -100 % sentinel), calibration.json
// records that no metadata was used, and nothing claims to be validated.
TEST_F(CalibrateCli, WithoutExposureMetadataItEstimatesRatiosAndDoesNotValidate) {
  const fs::path out = dir_ / "nometa";
  const auto o = run({"calibrate", "--source", "dataset:" + seq_.string(), "--out", out.string(),
                      "--max-frames", "150", "--ignore-exposure"});
  ASSERT_EQ(o.exit_code, 0) << o.err;
  EXPECT_THAT(o.out, HasSubstr("exposure ratios estimated (no metadata)"));
  EXPECT_THAT(o.out, HasSubstr("not measurable (no exposure metadata"));
  EXPECT_THAT(o.out, ::testing::Not(HasSubstr("-100.000")));
  const json j = readJson(out / "calibration.json");
  EXPECT_FALSE(j.at("exposure_metadata_used").get<bool>());
  EXPECT_TRUE(j.at("exposure_estimated").get<bool>());
  EXPECT_NE(j.at("state").get<std::string>(), "validated");
  EXPECT_TRUE(fs::exists(out / "pcalib.txt"));
  EXPECT_TRUE(fs::exists(out / "exposures.txt"));
}

}  // namespace
