#pragma once
// `lumaslam run`: plays a source through the pipeline and writes the outputs of DESIGN.md §8
// that exist so far (stats.json).

#include <cstdint>
#include <optional>
#include <string>

#include "app/subcommand.h"
#include "core/error.h"

namespace lumaslam::app {

struct RunOptions {
  std::string source;       // dataset:PATH | v4l2:/dev/videoN | libcamera:ID
  std::string config_path;  // empty: built-in defaults
  std::string camera_path;  // a live source's camera.txt; empty: the config's `camera:` key
  std::string out_dir = "out";
  std::optional<std::string> photometric;  // overrides photometric.mode
  bool realtime = false;                   // overrides player.realtime when set
  bool quiet = false;
  std::optional<std::int64_t> max_frames;  // overrides player.max_frames
};

// Returns the process exit code (0 ok, 2 usage/config, 3 input, 4 device); errors are logged
// as one line naming what and where.
int runCommand(const RunOptions& options);

// Registers `run` and its options on `app`.
Subcommand addRunCommand(CLI::App& app);

}  // namespace lumaslam::app
