#pragma once
// One entry per `lumaslam` subcommand. Each command module registers its options on the CLI11
// app and returns the function that runs it once parsing succeeded; main() knows nothing else.

#include <functional>

#include <CLI/CLI.hpp>

namespace lumaslam::app {

struct Subcommand {
  CLI::App* cli = nullptr;   // owned by the parent CLI::App
  std::function<int()> run;  // returns the process exit code (DESIGN.md §8)
};

}  // namespace lumaslam::app
