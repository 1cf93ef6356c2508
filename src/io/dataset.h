#pragma once
// A recorded sequence on disk, independent of its format (TUM monoVO or EuRoC ASL).
//
// openDataset() detects the format, reads and validates every text file up front (timestamps,
// exposures, camera, photometric calibration) and checks that every image named exists, so a
// bad dataset fails before the first frame with a message naming file, line and problem.
// Images are decoded lazily by loadImage(), into a buffer the caller owns (the frame pool).
//
// Thread-safety: thread-bound. One thread (the player) calls loadImage().

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/camera_spec.h"
#include "core/error.h"
#include "core/image.h"

namespace lumaslam::io {

struct DatasetFrame {
  std::int64_t t_ns = 0;        // timestamp of the exposure (source's clock), nanoseconds
  double exposure_us = 0.0;     // exposure time, microseconds; valid only if exposure_known
  bool exposure_known = false;  // times.txt had a third column / the format carries exposure
  std::string name;             // image file name (inside images/, images.zip or data/)
};

// Photometric calibration files that came with a dataset (DSO's mode 0 inputs).
struct PhotometricFiles {
  std::optional<std::array<float, 256>> inverse_response;  // pcalib.txt: g(M) for M = 0..255
  std::optional<ImageF32> vignette;                        // vignette.png scaled to max 1.0
};

enum class DatasetFormat { TumMonoVo, EurocAsl };

class Dataset {
 public:
  Dataset() = default;
  Dataset(const Dataset&) = delete;
  Dataset& operator=(const Dataset&) = delete;
  Dataset(Dataset&&) = delete;
  Dataset& operator=(Dataset&&) = delete;
  virtual ~Dataset() = default;

  [[nodiscard]] virtual DatasetFormat format() const = 0;
  [[nodiscard]] virtual const std::string& path() const = 0;
  [[nodiscard]] virtual const std::vector<DatasetFrame>& frames() const = 0;
  [[nodiscard]] virtual const CameraSpec& camera() const = 0;
  [[nodiscard]] virtual const PhotometricFiles& photometric() const = 0;
  // Image size of every frame (from the camera file, checked against the first image).
  [[nodiscard]] int width() const { return camera().width; }
  [[nodiscard]] int height() const { return camera().height; }

  // Decodes frame i as 8-bit grey into dst, which must be width() x height(). Fails with an
  // Input error naming the file when it is missing, corrupt or of the wrong size.
  virtual Result<void> loadImage(std::size_t i, ImageView<std::uint8_t> dst) = 0;
};

// path: a TUM monoVO folder (times.txt + camera.txt + images/ or images.zip), or an EuRoC ASL
// folder (the mav0 folder, its parent, or mav0/cam0).
Result<std::unique_ptr<Dataset>> openDataset(const std::string& path);

}  // namespace lumaslam::io
