#include "app/source_spec.h"

#include <fmt/format.h>

namespace lumaslam::app {

Result<SourceSpec> parseSourceSpec(const std::string& text) {
  const auto colon = text.find(':');
  const std::string kind = colon == std::string::npos ? std::string() : text.substr(0, colon);
  const std::string rest = colon == std::string::npos ? std::string() : text.substr(colon + 1);
  SourceSpec spec;
  if (kind == "dataset") {
    spec.kind = SourceSpec::Kind::Dataset;
  } else if (kind == "v4l2") {
    spec.kind = SourceSpec::Kind::V4l2;
  } else if (kind == "libcamera") {
    spec.kind = SourceSpec::Kind::Libcamera;
  } else if (kind == "sim") {
    spec.kind = SourceSpec::Kind::Sim;
  } else {
    return usageError(
        fmt::format("--source '{}': expected dataset:PATH, v4l2:/dev/videoN, "
                    "libcamera:ID or sim:PRESET[:SEED[:FRAMES]]",
                    text));
  }
  if (rest.empty()) {
    return usageError(fmt::format("--source '{}': nothing after '{}:'", text, kind));
  }
  spec.location = rest;
  return spec;
}

}  // namespace lumaslam::app
