#pragma once
// TUM monoVO dataset folder (the layout DSO reads):
//   times.txt    "id t_s [exposure_ms]" per frame; '#' comments and blank lines are skipped.
//                All lines have the same column count (2: exposure unknown, 3: known).
//                Timestamps strictly increase; exposures are positive; ids are unique.
//   camera.txt   DSO's format (see camera_file.h); its line 2 is the image size.
//   images/ or images.zip   one image per frame (png, jpg, ...; colour is converted to grey).
//   pcalib.txt, vignette.png   optional photometric calibration (photometric_files.h).
//
// Which image belongs to frame i: the image count must equal the frame count. If every id in
// times.txt names an image (the file's stem equals the id, or both are numbers of equal value,
// e.g. id "7" and "00007.png"), frame i gets the image named by its id, as in DSO. Otherwise the
// images are taken in sorted name order (DSO's own fallback), with a warning in the log.
// images/ wins when both images/ and images.zip exist.
//
// Thread-safety: see Dataset (thread-bound).

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/error.h"
#include "io/dataset.h"

namespace lumaslam::io {

struct TimesEntry {
  std::string id;
  std::int64_t t_ns = 0;
  std::optional<double> exposure_ms;
  int line = 0;  // line in times.txt, for messages
};

// `name` is used in error messages.
Result<std::vector<TimesEntry>> parseTimesFile(std::string_view text, const std::string& name);
Result<std::vector<TimesEntry>> readTimesFile(const std::string& path);
// Writes "id t_s [exposure_ms]" (3 columns if every entry has an exposure, else 2).
Result<void> writeTimesFile(const std::string& path, const std::vector<TimesEntry>& entries);

Result<std::unique_ptr<Dataset>> openTumMonoVo(const std::string& path);

}  // namespace lumaslam::io
