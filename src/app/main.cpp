// lumaslam: one binary, one subcommand per job (DESIGN.md §8).
#include <cstdio>
#include <string>

#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "app/run_command.h"

#ifndef LUMASLAM_VERSION
#define LUMASLAM_VERSION "unknown"
#endif

int main(int argc, char** argv) {
  // Logs go to stderr so that stdout stays free for machine-readable output.
  auto logger = spdlog::stderr_color_mt("lumaslam");
  logger->set_pattern("lumaslam: %^%l%$: %v");
  spdlog::set_default_logger(logger);

  CLI::App app{"lumaslam: photometrically calibrated hybrid monocular visual SLAM"};
  app.set_version_flag("--version", std::string(LUMASLAM_VERSION));
  app.require_subcommand(1);

  lumaslam::app::RunOptions run_opts;
  std::string photometric;
  std::int64_t max_frames = -1;
  CLI::App* run =
      app.add_subcommand("run", "Play a source through the pipeline and write outputs into --out");
  run->add_option("--source", run_opts.source,
                  "dataset:PATH (TUM monoVO folder or EuRoC mav0), v4l2:/dev/videoN, libcamera:ID")
      ->required();
  run->add_option("--config", run_opts.config_path,
                  "YAML file overriding keys of config/default.yaml");
  run->add_option("--out", run_opts.out_dir, "output directory (created if missing)")
      ->capture_default_str();
  run->add_option("--photometric", photometric,
                  "photometric mode: auto (file if the dataset has pcalib/vignette, else off), "
                  "file, off, online")
      ->check(CLI::IsMember({"auto", "file", "off", "online"}));
  run->add_flag("--realtime", run_opts.realtime,
                "pace playback at the recorded frame rate and drop frames rather than lag");
  run->add_option("--max-frames", max_frames, "stop after N frames (0: all)")
      ->check(CLI::NonNegativeNumber);
  run->add_flag("-q,--quiet", run_opts.quiet, "no progress line on the terminal");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;  // --help/--version exit 0; every usage error exits 2
  }

  if (run->parsed()) {
    if (!photometric.empty()) {
      run_opts.photometric = photometric;
    }
    if (max_frames >= 0) {
      run_opts.max_frames = max_frames;
    }
    return lumaslam::app::runCommand(run_opts);
  }
  return 2;
}
