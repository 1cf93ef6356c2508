#include "pipeline/photometric_stage.h"

#include <string>
#include <utility>

#include "pipeline/frame.h"

namespace lumaslam::pipeline {

Result<void> PhotometricStage::configure(PhotometricConfig config) {
  if (config.width <= 0 || config.height <= 0) {
    return usageError("photometric stage: image size not set");
  }
  if (config.inverse_vignette.has_value() && (config.inverse_vignette->width() != config.width ||
                                              config.inverse_vignette->height() != config.height)) {
    return usageError("photometric stage: inverse vignette is " +
                      std::to_string(config.inverse_vignette->width()) + "x" +
                      std::to_string(config.inverse_vignette->height()) + ", frames are " +
                      std::to_string(config.width) + "x" + std::to_string(config.height));
  }
  width_ = config.width;
  height_ = config.height;
  if (config.inverse_response.has_value()) {
    lut_ = *config.inverse_response;
  } else {
    for (int m = 0; m < 256; ++m) {
      lut_[static_cast<std::size_t>(m)] = static_cast<float>(m);
    }
  }
  has_vignette_ = config.inverse_vignette.has_value();
  if (has_vignette_) {
    inverse_vignette_ = std::move(*config.inverse_vignette);
  }
  return ok();
}

StageResult PhotometricStage::process(FrameSlot& slot) {
  if (slot.raw.width() != width_ || slot.raw.height() != height_ || slot.pyramid.levels() == 0) {
    return StageResult::Error;
  }
  ImageView<float> out = slot.image();
  const ImageView<const std::uint8_t> in = slot.raw.view();
  const float* lut = lut_.data();
  for (int y = 0; y < height_; ++y) {
    const std::uint8_t* src = in.row(y);
    float* dst = out.row(y);
    if (has_vignette_) {
      const float* iv = inverse_vignette_.data() + static_cast<std::ptrdiff_t>(y) * width_;
      for (int x = 0; x < width_; ++x) {
        dst[x] = lut[src[x]] * iv[x];
      }
    } else {
      for (int x = 0; x < width_; ++x) {
        dst[x] = lut[src[x]];
      }
    }
  }
  return StageResult::Forward;
}

StageResult PyramidStage::process(FrameSlot& slot) {
  if (slot.pyramid.levels() == 0) {
    return StageResult::Error;
  }
  slot.pyramid.buildFromLevel0();
  return StageResult::Forward;
}

}  // namespace lumaslam::pipeline
