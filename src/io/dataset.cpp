#include "io/dataset.h"

#include <filesystem>

#include "io/euroc.h"
#include "io/tum_monovo.h"

namespace lumaslam::io {

namespace fs = std::filesystem;

Result<std::unique_ptr<Dataset>> openDataset(const std::string& path) {
  std::error_code ec;
  if (!fs::is_directory(path, ec)) {
    return inputError(path + ": " +
                      (fs::exists(path, ec) ? "not a directory" : "no such directory"));
  }
  std::string dir = path;
  while (dir.size() > 1 && dir.back() == '/') {
    dir.pop_back();
  }
  const auto has = [&](const char* rel) { return fs::exists(dir + "/" + rel, ec); };
  if (has("times.txt") || has("camera.txt")) {
    return openTumMonoVo(dir);
  }
  // EuRoC: the sequence folder (holding mav0), mav0 itself, or the camera folder.
  for (const char* cam : {"mav0/cam0", "cam0", "."}) {
    const std::string cam_dir = std::string(cam) == "." ? dir : dir + "/" + cam;
    if (fs::is_regular_file(cam_dir + "/data.csv", ec)) {
      return openEurocCamera(cam_dir);
    }
  }
  return inputError(path +
                    ": not a dataset: expected times.txt + camera.txt (TUM monoVO) or "
                    "mav0/cam0/data.csv (EuRoC ASL)");
}

}  // namespace lumaslam::io
