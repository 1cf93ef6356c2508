#pragma once
// Parses the --source argument of DESIGN.md §8: dataset:PATH, v4l2:/dev/videoN, libcamera:ID,
// and sim:PRESET[:SEED[:FRAMES]] (the simulator as a live, drivable camera: app/sim_source.h).
//
// Thread-safety: reentrant.

#include <string>

#include "core/error.h"

namespace lumaslam::app {

struct SourceSpec {
  enum class Kind { Dataset, V4l2, Libcamera, Sim } kind = Kind::Dataset;
  std::string location;  // dataset path, device node, camera id or sim preset[:seed[:frames]]
};

Result<SourceSpec> parseSourceSpec(const std::string& text);

}  // namespace lumaslam::app
