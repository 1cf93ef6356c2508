#pragma once
// Internal: what every on-disk Dataset implementation shares — the parsed sequence and the
// argument check of loadImage(). Not part of the module's interface (dataset.h is).
//
// Thread-safety: thread-bound (see Dataset).

#include <string>
#include <vector>

#include "io/dataset.h"

namespace lumaslam::io::detail {

class DatasetBase : public Dataset {
 public:
  [[nodiscard]] const std::string& path() const override { return path_; }
  [[nodiscard]] const std::vector<DatasetFrame>& frames() const override { return frames_; }
  [[nodiscard]] const CameraSpec& camera() const override { return camera_; }
  [[nodiscard]] const PhotometricFiles& photometric() const override { return photometric_; }

 protected:
  // A caller bug (index out of range, buffer of the wrong size) is an Internal error.
  [[nodiscard]] Result<void> checkLoadArguments(std::size_t i, ImageView<std::uint8_t> dst) const {
    if (i >= frames_.size()) {
      return makeError(ErrorKind::Internal, path_ + ": frame " + std::to_string(i) +
                                                " out of range (" + std::to_string(frames_.size()) +
                                                " frames)");
    }
    if (dst.width() != width() || dst.height() != height() || dst.data() == nullptr) {
      return makeError(ErrorKind::Internal, path_ + ": loadImage() needs a " +
                                                std::to_string(width()) + "x" +
                                                std::to_string(height()) + " buffer");
    }
    return ok();
  }

  std::string path_;
  CameraSpec camera_;
  PhotometricFiles photometric_;
  std::vector<DatasetFrame> frames_;
};

}  // namespace lumaslam::io::detail
