#pragma once
// `lumaslam sim`: writes a synthetic TUM monoVO sequence with exact truth (src/sim).

#include <CLI/CLI.hpp>

#include "app/subcommand.h"

namespace lumaslam::app {

// Registers `sim` and its options on `app`.
Subcommand addSimCommand(CLI::App& app);

}  // namespace lumaslam::app
