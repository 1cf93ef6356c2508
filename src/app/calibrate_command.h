#pragma once
// `lumaslam calibrate --source SRC --out DIR`: the inline photometric calibration alone, run
// synchronously over a recorded sequence (deterministic), writing the calibration folder of
// app/calibration_files.h plus report.svg; with --truth DIR the errors against a sequence's true
// pcalib.txt / vignette.png / exposures are printed and stored in calibration.json.

#include <CLI/CLI.hpp>

#include "app/subcommand.h"

namespace lumaslam::app {

Subcommand addCalibrateCommand(CLI::App& app);

}  // namespace lumaslam::app
