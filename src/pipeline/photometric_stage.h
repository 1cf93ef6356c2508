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
// The history: a later stage (the odometry) that keeps keyframes corrected with older tables
// re-corrects them from their raw images when a frame arrives with new ones, so it needs the
// tables of that frame's version. With keep_history, process() copies the tables it switches to
// into one of kTableHistory entries before it corrects the first frame with them (the ring to
// the next stage carries that write with the frame); the consumer looks them up by version
// (tablesFor) and says when it is done with a version (releaseTablesUpTo). An entry is reused
// only for versions the consumer has released: when it lags by kTableHistory versions, the stage
// keeps correcting with the tables it has and switches a frame later (never blocks).
//
// Thread-safety: configure() and process() on the photometric thread (or before start);
// corrections().back()/publish() from one writer thread; tablesFor() from later stages (the
// tracking and the mapping), releaseTablesUpTo() from the last of them (the mapping).
//
// Replay gate (a dataset replayed as fast as possible, tables from the inline calibration): when
// new tables are applied must not depend on thread timing, or the same replay gives another
// trajectory each time. With setReplayGate(), the writer stamps each publication with the frame
// it followed (setPublishedAfter(F), and publishes only once the previous one was taken), and
// process() of frame s first waits until the gate says every frame up to s - delay has been
// through the calibration, then takes tables only if F <= s - delay: tables computed after
// frame F are applied from frame F + delay on, whatever the threads did.

#include <array>
#include <atomic>
#include <cstdint>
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
  // Raw levels at or above this are the sensor's clip: not exposure-scaled (correction.h); 256:
  // none. Carried by every table buffer, so the odometry's re-corrections do the same.
  int saturated_from = 256;
  // Keep the tables of the last kTableHistory versions for a later stage (see above).
  bool keep_history = false;
};

// Whether the calibration has seen every frame up to a sequence (the replay gate).
class ReplayGate {
 public:
  ReplayGate() = default;
  ReplayGate(const ReplayGate&) = delete;
  ReplayGate& operator=(const ReplayGate&) = delete;
  ReplayGate(ReplayGate&&) = delete;
  ReplayGate& operator=(ReplayGate&&) = delete;
  virtual ~ReplayGate() = default;
  // Thread-safe: every frame with sequence <= s has been offered to and processed by the
  // calibration (or not offered), and its tables, if any, published.
  [[nodiscard]] virtual bool replayedUpTo(std::uint64_t s) const = 0;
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
  // Writer side, before publish(): the frame the tables follow (the replay gate).
  void setPublishedAfter(std::uint64_t frame) {
    published_after_.store(frame, std::memory_order_relaxed);
  }
  // Replays only (never with a camera: it waits). delay >= 2 and at most the capacity of the
  // ring to the next stage. Before the threads start.
  void setReplayGate(const ReplayGate* gate, std::uint64_t delay) {
    gate_ = gate;
    gate_delay_ = delay;
  }
  // Tables the last frame was rectified with (photometric thread, or after join()).
  [[nodiscard]] const photometric::CorrectionTables& current() const { return tables_.front(); }
  // Number of times process() switched to newer tables (photometric thread, or after join()).
  [[nodiscard]] std::uint64_t swaps() const { return swaps_; }
  // Swaps put off by a frame because the consumer still held every history entry.
  [[nodiscard]] std::uint64_t deferredSwaps() const { return deferred_swaps_; }

  static constexpr std::size_t kTableHistory = 4;
  // Consumer side (keep_history): the tables of `version`, or nullptr when they are not kept
  // (keep_history off, or a version the consumer released). Valid until releaseTablesUpTo().
  [[nodiscard]] const photometric::CorrectionTables* tablesFor(std::uint64_t version) const;
  // The consumer will not ask for `version` or older again.
  void releaseTablesUpTo(std::uint64_t version) {
    released_.store(version, std::memory_order_release);
  }

 private:
  void keep(const photometric::CorrectionTables& t);  // into the history (photometric thread)

  int width_ = 0;
  int height_ = 0;
  bool normalize_exposure_ = false;
  float exposure_ref_us_ = 0.0F;
  float exposure_last_us_ = 0.0F;
  std::uint64_t swaps_ = 0;
  std::uint64_t deferred_swaps_ = 0;
  TripleBuffer<photometric::CorrectionTables> tables_;
  bool keep_history_ = false;
  std::array<photometric::CorrectionTables, kTableHistory> history_;
  // Each entry's version (0: empty or being rewritten); read by the consumer, which reads an
  // entry's tables only when their version is one it has not released (never a reused entry).
  std::array<std::atomic<std::uint64_t>, kTableHistory> history_version_{};
  std::size_t history_next_ = 0;
  std::atomic<std::uint64_t> released_{0};
  const ReplayGate* gate_ = nullptr;
  std::uint64_t gate_delay_ = 0;
  std::atomic<std::uint64_t> published_after_{0};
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
