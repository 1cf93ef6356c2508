#include "app/sim_command.h"

#include <memory>
#include <string>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "pipeline/shutdown.h"
#include "sim/simulator.h"

namespace lumaslam::app {
namespace {

struct SimArgs {
  std::string preset = "const";
  std::uint64_t seed = 1;
  int frames = 0;  // 0: the preset's
  int width = 640;
  int height = 480;
  std::string out;
  std::string exposure;  // "", fixed, auto, schedule
  std::string response = "auto";
  std::string data_dir;
  double fixed_exposure_ms = 0.0;
  double schedule_octaves = 0.0;  // 0: the preset's
  double max_exposure_ms = 0.0;   // 0: the preset's
  bool no_noise = false;
  bool blur = false;
  bool no_blur = false;
  double rolling_shutter_us = -1.0;
  std::string contact_sheet;
  bool force = false;
  bool quiet = false;
};

int runSim(const SimArgs& a) {
  auto config = sim::presetConfig(a.preset, a.seed);
  if (!config) {
    spdlog::error("{}", config.error().message);
    return exitCode(config.error());
  }
  sim::SimConfig& c = *config;
  if (a.frames > 0) {
    c.frames = a.frames;
  }
  c.width = a.width;
  c.height = a.height;
  c.response = a.response;
  c.data_dir = a.data_dir;
  if (a.exposure == "fixed") {
    c.exposure.mode = sim::ExposureConfig::Mode::Fixed;
  } else if (a.exposure == "auto") {
    c.exposure.mode = sim::ExposureConfig::Mode::Auto;
  } else if (a.exposure == "schedule") {
    c.exposure.mode = sim::ExposureConfig::Mode::Schedule;
  }
  if (a.fixed_exposure_ms > 0.0) {
    c.exposure.mode = sim::ExposureConfig::Mode::Fixed;
    c.exposure.fixed_ms = a.fixed_exposure_ms;
  }
  if (a.schedule_octaves > 0.0) {
    c.exposure.schedule_octaves = a.schedule_octaves;
  }
  if (a.max_exposure_ms > 0.0) {
    c.exposure.max_ms = a.max_exposure_ms;
  }
  if (a.no_noise) {
    c.sensor.noise = false;
  }
  if (a.blur) {
    c.render.motion_blur = true;
  }
  if (a.no_blur) {
    c.render.motion_blur = false;
  }
  if (a.rolling_shutter_us >= 0.0) {
    c.render.line_time_s = a.rolling_shutter_us * 1e-6;
  }
  sim::finalizeConfig(c);

  if (auto r = pipeline::shutdown::install(); !r) {
    spdlog::warn("{}", r.error().message);
  }
  sim::WriteOptions opts;
  opts.contact_sheet = a.contact_sheet;
  opts.force = a.force;
  opts.progress = !a.quiet;
  opts.stop = [] { return pipeline::shutdown::requested(); };
  auto summary = sim::writeSequence(c, a.out, opts);
  pipeline::shutdown::uninstall();
  if (!summary) {
    spdlog::error("{}", summary.error().message);
    return pipeline::shutdown::requested() ? 130 : exitCode(summary.error());
  }
  spdlog::info(
      "sim: {} seed {}: {} frames {}x{} into {} (response {}); render {:.1f} fps, with PNG "
      "{:.1f} fps, {:.1f} s in all",
      c.preset, c.seed, summary->frames, c.width, c.height, a.out, summary->response_source,
      summary->frames / std::max(summary->render_s, 1e-9),
      summary->frames / std::max(summary->render_s + summary->encode_s, 1e-9), summary->total_s);
  return 0;
}

}  // namespace

Subcommand addSimCommand(CLI::App& app) {
  auto a = std::make_shared<SimArgs>();
  CLI::App* cmd = app.add_subcommand(
      "sim", "Write a synthetic TUM monoVO sequence with exact ground truth into --out");
  std::string presets;
  for (const auto& n : sim::presetNames()) {
    presets += (presets.empty() ? "" : ", ") + n;
  }
  cmd->add_option("--preset", a->preset, "scenario: " + presets)
      ->check(CLI::IsMember(sim::presetNames()))
      ->capture_default_str();
  cmd->add_option("--seed", a->seed, "random seed (scene, path, response, noise)")
      ->capture_default_str();
  cmd->add_option("--frames", a->frames, "number of frames (default: the preset's)")
      ->check(CLI::Range(1, 1000000));
  cmd->add_option("--width", a->width, "image width")
      ->check(CLI::Range(32, 8192))
      ->capture_default_str();
  cmd->add_option("--height", a->height, "image height")
      ->check(CLI::Range(32, 8192))
      ->capture_default_str();
  cmd->add_option("--out", a->out, "output folder (must be empty or absent)")->required();
  cmd->add_option("--exposure", a->exposure,
                  "override the preset's exposure: fixed, auto, schedule")
      ->check(CLI::IsMember({"fixed", "auto", "schedule"}));
  cmd->add_option("--fixed-exposure-ms", a->fixed_exposure_ms, "fixed exposure time (ms)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--schedule-octaves", a->schedule_octaves,
                  "schedule: the sweep's range, log2 of max / min exposure around frame 0's "
                  "(default: the preset's, 3)")
      ->check(CLI::Range(0.01, 12.0));
  cmd->add_option("--max-exposure-ms", a->max_exposure_ms,
                  "longest exposure the camera may take (ms; default: the preset's)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--response", a->response,
                  "camera response: auto (EMoR draw if the data folder has emor/, else builtin), "
                  "builtin, emor, or a 256-value inverse-response file (pcalib.txt, gamma.txt)")
      ->capture_default_str();
  cmd->add_option("--data-dir", a->data_dir,
                  "folder holding emor/emor.txt (default: $LUMASLAM_DATA_DIR or the checkout's "
                  "../shared/data)");
  cmd->add_flag("--no-noise", a->no_noise, "noise-free sensor (quantisation only)");
  cmd->add_flag("--blur", a->blur, "motion blur on");
  cmd->add_flag("--no-blur", a->no_blur, "motion blur off");
  cmd->add_option("--rolling-shutter-us", a->rolling_shutter_us,
                  "rolling shutter line time in microseconds (0: global shutter)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--contact-sheet", a->contact_sheet, "also write 4 frames as one PNG");
  cmd->add_flag("--force", a->force, "replace a non-empty --out folder");
  cmd->add_flag("-q,--quiet", a->quiet, "no progress line");
  return {cmd, [a] { return runSim(*a); }};
}

}  // namespace lumaslam::app
