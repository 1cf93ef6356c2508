#pragma once
// `lumaslam eval`: trajectory (and, with --calib, photometric calibration) errors of an estimate
// against the ground truth. The table goes to stdout, logs to stderr; --json and --plot files
// are written atomically. Metrics and JSON keys: docs/EVAL.md.

#include <optional>
#include <string>

#include "app/subcommand.h"

namespace lumaslam::app {

struct EvalCommandOptions {
  std::string gt_path;    // file, TUM monoVO / sim folder, or EuRoC folder
  std::string gt_times;   // KITTI times file for the GT
  std::string est_path;   // TUM / KITTI / EuRoC file
  std::string est_times;  // KITTI times file for the estimate
  std::string json_path;  // empty: no JSON
  std::string plot_path;  // empty: no plot
  std::string align = "se3";
  std::optional<double> max_dt_s;  // empty: 1 ms for a monoVO folder, else 20 ms
  double rpe_delta = 1.0;
  std::string rpe_unit = "s";
  double segment_s = 10.0;
  std::string calib_dir;  // empty: no photometric metrics
};

// Returns the process exit code (0 ok, 2 usage, 3 input); errors are logged as one line.
int evalCommand(const EvalCommandOptions& options);

// Registers `eval` and its options on `app`.
Subcommand addEvalCommand(CLI::App& app);

}  // namespace lumaslam::app
