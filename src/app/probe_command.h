#pragma once
// `lumaslam probe --source v4l2:/dev/videoN`: what a camera offers (capabilities, inputs,
// formats with sizes and rates, controls) and the metadata of a few frames captured with the
// config's v4l2 settings (docs/CAMERAS.md: how to check a new camera).
//
// Thread-safety: main thread only.

#include "app/subcommand.h"

namespace lumaslam::app {

Subcommand addProbeCommand(CLI::App& app);

}  // namespace lumaslam::app
