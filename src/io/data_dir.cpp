#include "io/data_dir.h"

#include <cstdlib>

namespace lumaslam::io {

std::string sharedDataDir(const std::string& configured) {
  if (!configured.empty()) {
    return configured;
  }
  // Read once at start-up, before any thread exists.
  // NOLINTNEXTLINE(concurrency-mt-unsafe)
  if (const char* env = std::getenv("LUMASLAM_DATA_DIR"); env != nullptr && *env != '\0') {
    return env;
  }
  return LUMASLAM_DEFAULT_DATA_DIR;
}

}  // namespace lumaslam::io
