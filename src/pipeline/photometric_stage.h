#pragma once
// Photometric rectification of each frame (DESIGN.md §4, the "baked" path):
//   I'(x) = g[M(x)] * invV(x)
// with g the 256-entry inverse response (identity: g[M] = M) and invV the per-pixel inverse
// vignette (optional). The result is written straight into pyramid level 0 (see frame.h).
//
// Why tables are copied in at configure time: they are fixed for the run (OSPC re-bakes them
// through the same configure() call when a later issue adds online calibration, between frames
// on this stage's thread), and owning them keeps process() free of allocation and locks.
// Exposure normalisation (/e) is not applied here: direct tracking models exposure in its
// affine brightness terms, so the metadata carries it instead.
//
// Thread-safety: thread-bound (configure and process on the photometric thread).

#include <array>
#include <optional>

#include "core/error.h"
#include "core/image.h"
#include "pipeline/stage.h"

namespace lumaslam::pipeline {

struct PhotometricConfig {
  int width = 0;
  int height = 0;
  // g(M) for M = 0..255 (pcalib.txt); identity when absent.
  std::optional<std::array<float, 256>> inverse_response;
  // 1 / V(x), width x height; no vignette correction when absent.
  std::optional<ImageF32> inverse_vignette;
};

class PhotometricStage final : public Stage {
 public:
  PhotometricStage() = default;

  // Validates sizes and takes the tables. May allocate.
  Result<void> configure(PhotometricConfig config);

  [[nodiscard]] const char* name() const override { return "photometric"; }
  [[nodiscard]] const char* threadName() const override { return "photometric"; }
  StageResult process(FrameSlot& slot) override;

  [[nodiscard]] const std::array<float, 256>& lut() const { return lut_; }

 private:
  int width_ = 0;
  int height_ = 0;
  std::array<float, 256> lut_{};
  bool has_vignette_ = false;
  ImageF32 inverse_vignette_;
};

// Builds the coarser pyramid levels from level 0 (the front half of tracking: the direct
// tracker's coarse-to-fine search reads them).
//
// Thread-safety: thread-bound.
class PyramidStage final : public Stage {
 public:
  [[nodiscard]] const char* name() const override { return "pyramid"; }
  [[nodiscard]] const char* threadName() const override { return "tracking"; }
  StageResult process(FrameSlot& slot) override;
};

}  // namespace lumaslam::pipeline
