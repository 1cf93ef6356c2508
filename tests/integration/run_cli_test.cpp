// `lumaslam run` end to end, as a user runs it: exit codes, messages and stats.json.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <signal.h>
#include <string>
#include <thread>
#include <unistd.h>
#include <utility>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "../common/fake_systemd.h"
#include "cli_harness.h"

namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

const std::string kEuroc = std::string(LUMASLAM_SHARED_DATA_DIR) + "/euroc_v101_static";

using lumaslam::testing::Outcome;

class RunCli : public lumaslam::testing::CliTest {
 protected:
  nlohmann::json stats(const fs::path& out) {
    std::ifstream in(out / "stats.json");
    EXPECT_TRUE(in.good()) << "no stats.json in " << out;
    return nlohmann::json::parse(in);  // throws (test fails) on a torn or invalid file
  }

  // A small TUM monoVO folder with `n` frames of a moving gradient.
  fs::path makeTum(int n, bool with_exposure = true) {
    fs::path d = dir_ / "tum";
    fs::create_directories(d / "images");
    std::ofstream times(d / "times.txt");
    for (int i = 0; i < n; ++i) {
      cv::Mat img(48, 64, CV_8UC1);
      for (int y = 0; y < img.rows; ++y) {
        for (int x = 0; x < img.cols; ++x) {
          img.at<unsigned char>(y, x) = static_cast<unsigned char>((x * 3 + y * 2 + i * 5) % 256);
        }
      }
      char name[32];
      std::snprintf(name, sizeof name, "%05d.png", i);
      cv::imwrite((d / "images" / name).string(), img);
      times << i << ' ' << 0.05 * i;
      if (with_exposure) {
        times << ' ' << 10.0;
      }
      times << '\n';
    }
    std::ofstream(d / "camera.txt") << "Pinhole 50 50 32 24 0\n64 48\nnone\n64 48\n";
    return d;
  }
};

TEST_F(RunCli, HelpListsRunAndExitsZero) {
  const Outcome o = run({"--help"});
  EXPECT_EQ(o.exit_code, 0);
  const Outcome r = run({"run", "--help"});
  EXPECT_EQ(r.exit_code, 0);
}

TEST_F(RunCli, NoSubcommandIsUsageError) {
  EXPECT_EQ(run({}).exit_code, 2);
}

TEST_F(RunCli, UnknownOptionIsUsageError) {
  EXPECT_EQ(run({"run", "--source", "dataset:/x", "--bogus"}).exit_code, 2);
}

TEST_F(RunCli, PlaysRealEurocClipAndWritesStats) {
  if (!fs::exists(kEuroc + "/mav0/cam0/data.csv")) {
    GTEST_SKIP() << "shared data missing: " << kEuroc;
  }
  const fs::path out = dir_ / "out";
  const Outcome o = run({"run", "--source", "dataset:" + kEuroc, "--out", out.string(), "-q"});
  ASSERT_EQ(o.exit_code, 0) << o.err;
  const auto j = stats(out);
  EXPECT_EQ(j["source"]["frames_available"], 95);
  EXPECT_EQ(j["source"]["width"], 752);
  EXPECT_EQ(j["frames"]["in"], 95);
  // Fast replay waits for space instead of dropping: every frame reaches the last stage.
  EXPECT_EQ(j["frames"]["completed"], 95);
  EXPECT_EQ(j["frames"]["dropped"], 0);
  EXPECT_EQ(j["photometric_mode"], "off");
  EXPECT_GT(j["latency_ms"]["photometric"]["p50"].get<double>(), 0.0);
  EXPECT_GE(j["latency_ms"]["photometric"]["p99"].get<double>(),
            j["latency_ms"]["photometric"]["p50"].get<double>());
  EXPECT_GT(j["peak_rss_kib"].get<long>(), 0);
  const auto& alloc = j["heap_allocations_after_warmup"];
  if (alloc["counting_available"].get<bool>()) {
    EXPECT_EQ(alloc["per_frame_path"], 0) << alloc.dump();
  }
  // A camera at rest (this clip barely moves): the SLAM waits for parallax and invents no map.
  EXPECT_TRUE(j["slam"]["enabled"].get<bool>());
  EXPECT_EQ(j["slam"]["state"], "initializing");
  EXPECT_EQ(j["slam"]["initializing_frames"], 95);
  EXPECT_EQ(j["tracked"], 0);
  EXPECT_EQ(j["keyframes"], 0);
  EXPECT_EQ(j["map_points"], 0);
  EXPECT_TRUE(fs::exists(out / "trajectory.txt"));
  EXPECT_TRUE(fs::exists(out / "map.ply"));
  EXPECT_FALSE(fs::exists(out / "stats.json.tmp"));
}

TEST_F(RunCli, MaxFramesStopsEarly) {
  const fs::path tum = makeTum(20);
  const fs::path out = dir_ / "out";
  const Outcome o = run({"run", "--source", "dataset:" + tum.string(), "--out", out.string(),
                         "--max-frames", "7", "-q"});
  ASSERT_EQ(o.exit_code, 0) << o.err;
  EXPECT_EQ(stats(out)["frames"]["in"], 7);
}

TEST_F(RunCli, MissingDatasetIsInputErrorNamingPath) {
  const Outcome o =
      run({"run", "--source", "dataset:/no/such/folder", "--out", (dir_ / "out").string()});
  EXPECT_EQ(o.exit_code, 3);
  EXPECT_THAT(o.err, HasSubstr("/no/such/folder"));
}

TEST_F(RunCli, BadSourceKindIsUsageError) {
  const Outcome o = run({"run", "--source", "ftp:/x"});
  EXPECT_EQ(o.exit_code, 2);
  EXPECT_THAT(o.err, HasSubstr("expected dataset:PATH"));
}

// A camera source on a machine without the camera: every failure is one line naming the device
// or file, with the exit code of DESIGN.md §8. (Capture itself is tested against the kernel's
// vivid driver in tests/hil.)
TEST_F(RunCli, CameraSourceWithoutItsIntrinsicsIsUsageError) {
  const Outcome o = run({"run", "--source", "v4l2:/dev/video9", "--out", (dir_ / "o").string()});
  EXPECT_EQ(o.exit_code, 2);
  EXPECT_THAT(o.err, HasSubstr("v4l2:/dev/video9: a camera needs its intrinsics: give --camera"));
}

TEST_F(RunCli, MissingOrWrongCameraDeviceIsDeviceErrorNamingIt) {
  const fs::path cam = dir_ / "camera.txt";
  std::ofstream(cam) << "Pinhole 500 500 319.5 239.5 0\n640 480\nnone\n640 480\n";
  Outcome o = run({"run", "--source", "v4l2:/dev/video9", "--camera", cam.string(), "--out",
                   (dir_ / "o").string()});
  EXPECT_EQ(o.exit_code, 4);
  EXPECT_THAT(o.err, HasSubstr("/dev/video9: cannot open"));
  o = run({"run", "--source", "v4l2:/dev/null", "--camera", cam.string(), "--out",
           (dir_ / "o").string()});
  EXPECT_EQ(o.exit_code, 4);
  EXPECT_THAT(o.err, HasSubstr("/dev/null: not a V4L2 device"));
  o = run({"run", "--source", "v4l2:/dev/video9", "--camera", (dir_ / "nope.txt").string()});
  EXPECT_EQ(o.exit_code, 3);
  EXPECT_THAT(o.err, HasSubstr("nope.txt"));
  o = run({"run", "--source", "libcamera:0"});
  EXPECT_EQ(o.exit_code, 2);
  EXPECT_THAT(o.err, HasSubstr("libcamera:0: a camera needs its intrinsics"));
  // This machine has no camera libcamera could use (the HIL VM has vimc).
  o = run(
      {"run", "--source", "libcamera:0", "--camera", cam.string(), "--out", (dir_ / "o").string()});
  EXPECT_EQ(o.exit_code, 4);
  EXPECT_THAT(o.err, HasSubstr("libcamera:0: no such camera (libcamera sees"));
  o = run({"probe", "--source", "v4l2:/dev/null"});
  EXPECT_EQ(o.exit_code, 4);
  EXPECT_THAT(o.err, HasSubstr("/dev/null: not a V4L2 device"));
}

TEST_F(RunCli, BrokenConfigIsUsageErrorNamingKeyAndLine) {
  const fs::path cfg = dir_ / "bad.yaml";
  std::ofstream(cfg) << "pipeline:\n  pool_slots: lots\n";
  const Outcome o = run({"run", "--source", "dataset:" + makeTum(3).string(), "--config",
                         cfg.string(), "--out", (dir_ / "out").string()});
  EXPECT_EQ(o.exit_code, 2);
  EXPECT_THAT(o.err, HasSubstr("bad.yaml:2"));
  EXPECT_THAT(o.err, HasSubstr("pipeline.pool_slots"));
}

// Three frames are too few to estimate anything: the run succeeds, reports the calibration as
// still estimating, and writes no calibration files (nothing estimated is not a calibration).
// Frames too small for the ORB front end are a usage error that says so.
// lumaslam's exposure control needs a source that takes an exposure per frame; a recording
// cannot, and the run says so before it starts.
TEST_F(RunCli, ExposureControlOnARecordingIsUsageErrorSayingWhatItNeeds) {
  const fs::path cfg = dir_ / "ec.yaml";
  std::ofstream(cfg) << "exposure_control: {mode: lumaslam}\n";
  const Outcome o = run({"run", "--source", "dataset:" + makeTum(3).string(), "--config",
                         cfg.string(), "--out", (dir_ / "o").string(), "-q"});
  EXPECT_EQ(o.exit_code, 2);
  EXPECT_THAT(o.err, HasSubstr("cannot take an exposure per frame"));
  EXPECT_THAT(o.err, HasSubstr("controls: request"));
}

TEST_F(RunCli, BadSimSourceIsUsageError) {
  Outcome o = run({"run", "--source", "sim:autoexp:x", "--out", (dir_ / "o").string(), "-q"});
  EXPECT_EQ(o.exit_code, 2);
  EXPECT_THAT(o.err, HasSubstr("sim:PRESET[:SEED[:FRAMES]]"));
  o = run({"run", "--source", "sim:nosuch", "--out", (dir_ / "o").string(), "-q"});
  EXPECT_EQ(o.exit_code, 2);
  EXPECT_THAT(o.err, HasSubstr("nosuch"));
}

// Long (two 210-frame renders at 640x480 with the calibration): named *Accuracy so that the
// sanitizer runs skip it (CMakePresets.json), where it took 310 s and starved the watchdog test.
class RunCliAccuracy : public RunCli {};

// The simulator as a live camera under lumaslam's exposure control: while the inline
// calibration estimates, every frame is rendered with the exposure the control asked for, the
// sweep spans its 3 octaves, and the truth of the rendered frames is written beside the outputs.
// With the camera's own exposure (the default) the same preset stays within its auto-exposure's
// narrow band.
TEST_F(RunCliAccuracy, SimSourceUnderExposureControlSweepsWhileCalibrating) {
  const auto span_octaves = [](const fs::path& times) {
    std::ifstream in(times);
    double lo = 1e9;
    double hi = 0.0;
    int n = 0;
    std::string id;
    double t = 0.0;
    double e = 0.0;
    while (in >> id >> t >> e) {
      lo = std::min(lo, e);
      hi = std::max(hi, e);
      ++n;
    }
    return std::pair{n, std::log2(hi / lo)};
  };
  const fs::path cfg = dir_ / "ec.yaml";
  std::ofstream(cfg) << "exposure_control: {mode: lumaslam}\nslam: {enabled: false}\n";
  const fs::path out = dir_ / "ctl";
  Outcome o = run({"run", "--source", "sim:autoexp:1:210", "--photometric", "online", "--config",
                   cfg.string(), "--out", out.string(), "-q"});
  ASSERT_EQ(o.exit_code, 0) << o.err;
  auto j = stats(out);
  EXPECT_EQ(j["exposure_control"]["mode"], "lumaslam");
  EXPECT_EQ(j["exposure_control"]["frames"], 210);
  EXPECT_EQ(j["exposure_control"]["skipped"], 0);
  // 7 of the 8 one-second steps; a validation stops it at the next zero crossing only (frame 240)
  EXPECT_GE(j["exposure_control"]["sweep_frames"].get<int>(), 200);
  EXPECT_EQ(j["source"]["format"], "sim");
  const auto [n, span] = span_octaves(out / "sim" / "times.txt");
  EXPECT_EQ(n, 210);
  EXPECT_GT(span, 2.5) << "the sweep's 3 octaves (less what the scene's brightness moved)";
  EXPECT_TRUE(fs::exists(out / "sim" / "groundtruth.txt"));
  EXPECT_TRUE(fs::exists(out / "sim" / "pcalib.txt"));

  const fs::path cfg2 = dir_ / "cam.yaml";
  std::ofstream(cfg2) << "slam: {enabled: false}\n";
  const fs::path out2 = dir_ / "cam";
  o = run({"run", "--source", "sim:autoexp:1:210", "--photometric", "online", "--config",
           cfg2.string(), "--out", out2.string(), "-q"});
  ASSERT_EQ(o.exit_code, 0) << o.err;
  j = stats(out2);
  EXPECT_EQ(j["exposure_control"]["mode"], "camera");
  const auto [n2, span2] = span_octaves(out2 / "sim" / "times.txt");
  EXPECT_EQ(n2, 210);
  EXPECT_LT(span2, 1.5);
  std::printf("exposure span over 210 frames: lumaslam's control %.2f octaves, the camera's %.2f\n",
              span, span2);
}

TEST_F(RunCli, OnlinePhotometricOnTooShortASequenceWritesNoCalibration) {
  Outcome o = run({"run", "--source", "dataset:" + makeTum(3).string(), "--photometric", "online",
                   "--out", (dir_ / "tiny").string(), "-q"});
  EXPECT_EQ(o.exit_code, 2);
  EXPECT_THAT(o.err, HasSubstr("64x48 too small"));
  const fs::path seq = dir_ / "seq";
  o = run({"sim", "--preset", "autoexp", "--frames", "3", "--width", "320", "--height", "240",
           "--out", seq.string(), "-q"});
  ASSERT_EQ(o.exit_code, 0) << o.err;
  const fs::path out = dir_ / "out";
  o = run({"run", "--source", "dataset:" + seq.string(), "--photometric", "online", "--out",
           out.string(), "-q"});
  ASSERT_EQ(o.exit_code, 0) << o.err;
  const auto j = stats(out);
  EXPECT_EQ(j["photometric_mode"], "online");
  EXPECT_EQ(j["calibration"]["state"], "estimating");
  EXPECT_FALSE(j["calibration"]["has_estimate"].get<bool>());
  EXPECT_TRUE(j["calibration_validated_frame"].is_null());
  EXPECT_EQ(j["calibration"]["frames"], 3);
  EXPECT_FALSE(fs::exists(out / "photometric" / "pcalib.txt"));
}

// features.track: always runs the ORB tracker without the calibration (and reports it); the
// default tracks only for what needs it (--photometric online, the SLAM).
TEST_F(RunCli, FeatureTrackingAlwaysRunsWithoutCalibration) {
  const fs::path seq = dir_ / "seq";
  Outcome o = run({"sim", "--preset", "const", "--frames", "6", "--width", "320", "--height", "240",
                   "--out", seq.string(), "-q"});
  ASSERT_EQ(o.exit_code, 0) << o.err;
  const fs::path cfg = dir_ / "track.yaml";
  std::ofstream(cfg) << "features:\n  track: always\nslam:\n  enabled: false\n";
  const fs::path tracked = dir_ / "tracked";
  o = run({"run", "--source", "dataset:" + seq.string(), "--photometric", "off", "--config",
           cfg.string(), "--out", tracked.string(), "-q"});
  ASSERT_EQ(o.exit_code, 0) << o.err;
  auto j = stats(tracked);
  EXPECT_TRUE(j["features"]["tracking"].get<bool>());
  EXPECT_GT(j["features"]["tracked_features"].get<long>(), 6 * 50);
  EXPECT_EQ(j["features"]["tracking_errors"], 0);
  EXPECT_TRUE(j["calibration"].is_null());
  const fs::path plain = dir_ / "plain";
  const fs::path no_slam = dir_ / "no_slam.yaml";
  std::ofstream(no_slam) << "slam:\n  enabled: false\n";
  o = run({"run", "--source", "dataset:" + seq.string(), "--photometric", "off", "--config",
           no_slam.string(), "--out", plain.string(), "-q"});
  ASSERT_EQ(o.exit_code, 0) << o.err;
  j = stats(plain);
  EXPECT_FALSE(j["features"]["tracking"].get<bool>());
  EXPECT_EQ(j["features"]["tracked_features"], 0);
  std::ofstream(cfg) << "features:\n  track: sometimes\n";
  o = run({"run", "--source", "dataset:" + seq.string(), "--config", cfg.string(), "--out",
           (dir_ / "bad").string(), "-q"});
  EXPECT_EQ(o.exit_code, 2);
  EXPECT_THAT(o.err, HasSubstr("features.track"));
}

TEST_F(RunCli, CorruptImageMidRunStopsWithInputErrorAndValidStats) {
  const fs::path tum = makeTum(12);
  std::ofstream(tum / "images" / "00006.png", std::ios::trunc) << "not a png";
  const fs::path out = dir_ / "out";
  const Outcome o =
      run({"run", "--source", "dataset:" + tum.string(), "--out", out.string(), "-q"});
  EXPECT_EQ(o.exit_code, 3) << o.err;
  EXPECT_THAT(o.err, HasSubstr("00006.png"));
  const auto j = stats(out);  // written and valid despite the failure
  EXPECT_EQ(j["frames"]["in"], 6);
  EXPECT_THAT(j["source_error"].get<std::string>(), HasSubstr("00006.png"));
}

TEST_F(RunCli, PhotometricFileModeUsesDatasetCalibration) {
  const fs::path tum = makeTum(5);
  {
    std::ofstream pcalib(tum / "pcalib.txt");
    for (int i = 0; i < 256; ++i) {
      pcalib << (i * i) / 255.0 << ' ';
    }
  }
  const fs::path out = dir_ / "out";
  const Outcome o = run({"run", "--source", "dataset:" + tum.string(), "--out", out.string(),
                         "--photometric", "file", "-q"});
  ASSERT_EQ(o.exit_code, 0) << o.err;
  EXPECT_EQ(stats(out)["photometric_mode"], "file");
}

TEST_F(RunCli, SigtermDrainsAndWritesStats) {
  if (!fs::exists(kEuroc + "/mav0/cam0/data.csv")) {
    GTEST_SKIP() << "shared data missing: " << kEuroc;
  }
  const fs::path out = dir_ / "out";
  // Real-time pacing: 95 frames at 20 Hz take ~4.75 s, so SIGTERM 1 s after READY (the binary
  // says READY=1 on the notification socket once its pipeline runs; start-up on a loaded CI
  // machine can take longer than that) lands mid-run.
  lumaslam::testing::FakeSystemd systemd(nullptr);
  const pid_t pid =
      spawn({"run", "--source", "dataset:" + kEuroc, "--out", out.string(), "--realtime", "-q"});
  std::string ready;
  for (int i = 0; i < 150 && ready.empty(); ++i) {  // up to 30 s
    ready = systemd.receive();
  }
  EXPECT_THAT(ready, HasSubstr("READY=1"));
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));
  ASSERT_EQ(::kill(pid, SIGTERM), 0);
  const Outcome o = wait(pid);
  EXPECT_EQ(o.exit_code, 0) << o.err;
  const auto j = stats(out);
  EXPECT_EQ(j["stopped_by_signal"], SIGTERM);
  const auto in = j["frames"]["in"].get<int>();
  EXPECT_GT(in, 0);
  EXPECT_LT(in, 95);
  // Drained: every frame that came in either completed or was counted as dropped/consumed.
  EXPECT_EQ(in, j["frames"]["completed"].get<int>() + j["frames"]["consumed"].get<int>() +
                    j["frames"]["dropped"].get<int>());
}

}  // namespace
