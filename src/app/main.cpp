// lumaslam: one binary, one subcommand per job (DESIGN.md §8).
#include <cstdio>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <spdlog/cfg/env.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "app/calibrate_command.h"
#include "app/eval_command.h"
#include "app/probe_command.h"
#include "app/run_command.h"
#include "app/sim_command.h"
#include "app/subcommand.h"

#ifndef LUMASLAM_VERSION
#define LUMASLAM_VERSION "unknown"
#endif

int main(int argc, char** argv) {
  // Logs go to stderr so that stdout stays free for machine-readable output.
  auto logger = spdlog::stderr_color_mt("lumaslam");
  logger->set_pattern("lumaslam: %^%l%$: %v");
  spdlog::set_default_logger(logger);
  spdlog::cfg::load_env_levels();  // SPDLOG_LEVEL=debug: per-frame diagnostics

  CLI::App app{"lumaslam: photometrically calibrated hybrid monocular visual SLAM"};
  app.set_version_flag("--version", std::string(LUMASLAM_VERSION));
  app.require_subcommand(1);

  const std::vector<lumaslam::app::Subcommand> commands = {
      lumaslam::app::addRunCommand(app),   lumaslam::app::addCalibrateCommand(app),
      lumaslam::app::addSimCommand(app),   lumaslam::app::addEvalCommand(app),
      lumaslam::app::addProbeCommand(app),
  };

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;  // --help/--version exit 0; every usage error exits 2
  }

  for (const auto& command : commands) {
    if (command.cli->parsed()) {
      return command.run();
    }
  }
  return 2;
}
