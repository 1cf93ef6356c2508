#pragma once
// Photometric rectification of each frame (DESIGN.md §4, the "baked" path):
//   I'(x) = g[M(x)] * invV(x) * e_ref / e
// with the tables of photometric/correction.h (g normalised so that I' is in grey levels of a
// linear camera, 0..255 at the centre) and, when exposure normalisation is on, e_ref the first
// frame's exposure and e this frame's (frames with an unknown exposure get the last known one).
// The result is written straight into pyramid level 0 (see frame.h).
//
// Why a triple buffer: the tables change while frames flow — the inline calibration (OSPC)
// publishes its best estimate and, once validated, the frozen tables — and the stage must never
// rectify one frame with half of the old tables and half of the new. The calibration thread
// writes corrections().back() and publish()es; process() takes the newest published tables once
// per frame, before the first pixel, and stamps their version into the frame's metadata.
//
// Thread-safety: configure() and process() on the photometric thread (or before start);
// corrections().back()/publish() from one writer thread.

#include <array>
#include <optional>

#include "core/error.h"
#include "core/image.h"
#include "photometric/correction.h"
#include "pipeline/stage.h"
#include "pipeline/triple_buffer.h"

namespace lumaslam::pipeline {

struct PhotometricConfig {
  int width = 0;
  int height = 0;
  // Initial tables: g(M) for M = 0..255 in any units (pcalib.txt); identity when absent.
  std::optional<std::array<float, 256>> inverse_response;
  // 1 / V(x), width x height; no vignette correction when absent.
  std::optional<ImageF32> inverse_vignette;
  // Multiply by e_ref / e (the /e of the rectification equation).
  bool normalize_exposure = false;
};

class PhotometricStage final : public Stage {
 public:
  PhotometricStage() = default;

  // Validates sizes, reserves the three table sets and publishes the initial tables. Allocates;
  // call before the threads start.
  Result<void> configure(PhotometricConfig config);

  [[nodiscard]] const char* name() const override { return "photometric"; }
  [[nodiscard]] const char* threadName() const override { return "photometric"; }
  StageResult process(FrameSlot& slot) override;

  // Writer side for the calibration thread (tables reserved at the frame size).
  TripleBuffer<photometric::CorrectionTables>& corrections() { return tables_; }
  // Tables the last frame was rectified with (photometric thread, or after join()).
  [[nodiscard]] const photometric::CorrectionTables& current() const { return tables_.front(); }
  // Number of times process() switched to newer tables (photometric thread, or after join()).
  [[nodiscard]] std::uint64_t swaps() const { return swaps_; }

 private:
  int width_ = 0;
  int height_ = 0;
  bool normalize_exposure_ = false;
  float exposure_ref_us_ = 0.0F;
  float exposure_last_us_ = 0.0F;
  std::uint64_t swaps_ = 0;
  TripleBuffer<photometric::CorrectionTables> tables_;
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
