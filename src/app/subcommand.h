#pragma once
// One entry per `lumaslam` subcommand. Each command module registers its options on the CLI11
// app and returns the function that runs it once parsing succeeded; main() knows nothing else.

#include <functional>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "core/error.h"

namespace lumaslam::app {

struct Subcommand {
  CLI::App* cli = nullptr;   // owned by the parent CLI::App
  std::function<int()> run;  // returns the process exit code (DESIGN.md §8)
};

// Logs the error as its one line and returns the exit code it maps to (DESIGN.md §8).
inline int fail(const Error& e) {
  spdlog::error("{}", e.message);
  return exitCode(e);
}

}  // namespace lumaslam::app
