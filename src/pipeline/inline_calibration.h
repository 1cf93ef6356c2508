#pragma once
// The inline photometric calibration as a pipeline thread (DESIGN.md §2, §4; the paper's
// "fourth thread"):
//
//   tracking thread ──feed (SPSC, drop-oldest)──► calibration thread ──TripleBuffer──► photometric
//   (FrontEndStage: tracks,          (OnlineCalibrator: pairs,        stage (rectifies every
//    copies raw frame + tracks)       estimates, validates, bakes)     frame with the newest
//    tables)
//
// The tracking thread never waits for the calibrator: it fills a preallocated record and hands
// it over; when the calibrator lags, the oldest waiting record is dropped (counted) and, if the
// calibrator holds every record, the frame is simply not offered (counted). The calibrator bakes
// new tables into the photometric stage's back buffer and publishes them; the stage picks them
// up between frames (no torn frames).
//
// What the frames get until validation is config: the best estimate so far (default) or the
// uncorrected image. After validation the frozen tables stay; a re-opened calibration (persistent
// validation failure) goes back to publishing estimates.
//
// Synchronous mode (deterministic tests, `lumaslam calibrate`, runSync): commitFrame() runs the
// calibrator on the calling thread; nothing else changes. Lossless mode (replays as fast as
// possible): threaded, but beginFrame() waits for a free record instead of skipping the frame.
//
// Thread-safety: beginFrame/commitFrame on one producer thread; start/stop/stats on the owner
// thread; the calibration thread owns the OnlineCalibrator while running. snapshot() is
// thread-safe (atomics). calibrator() may be read by the owner only when stopped.

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "core/error.h"
#include "photometric/online_calibrator.h"
#include "pipeline/photometric_stage.h"
#include "pipeline/spsc_ring.h"
#include "pipeline/thread_table.h"

namespace lumaslam::pipeline {

struct InlineCalibrationConfig {
  photometric::CalibratorConfig calibrator;
  std::uint32_t records = 4;  // feed records (each a raw frame copy + tracks)
  bool synchronous = false;
  // Lossless replay (a dataset played as fast as possible, where the source waits for space
  // too): the tracking thread waits for a free record instead of skipping the frame, so every
  // frame is calibrated and the result does not depend on thread timing. Never for cameras.
  bool lossless = false;
  bool publish_estimates = true;  // false: frames stay uncorrected until validated
  // An estimate is published only when it moves the corrected images by at least this much
  // (photometric::correctionChange) from the tables last published: every publication makes the
  // odometry re-correct its window and forget the keyframes' brightness. 0: every estimate.
  double republish_change = 0.0;
  // What the log lines start with: `lumaslam calibrate` names its second pass (the final model
  // re-checked over the whole sequence) so that its validations are not read as the run's.
  std::string log_name = "calibration";
  ThreadSpec thread{"calibration", -1, SchedPolicy::Other, 0, std::size_t{1024} * 1024};
};

// Live figures, readable from any thread.
struct CalibrationSnapshot {
  photometric::CalibrationState state = photometric::CalibrationState::Estimating;
  std::uint64_t frames_offered = 0;     // frames the tracking thread handed over
  std::uint64_t frames_processed = 0;   // frames the calibrator consumed
  std::uint64_t dropped_oldest = 0;     // records dropped because the calibrator lagged
  std::uint64_t skipped_no_record = 0;  // frames not offered: every record was busy
  std::uint64_t tables_published = 0;
  std::uint64_t estimates_held = 0;  // estimates not published: too close to the last tables
  std::int64_t validated_at_frame = -1;
  std::uint64_t reopened = 0;
  // Heap allocations on the calibration thread (alloc::threadCount(); 0 when not counted): in
  // the frames that ran an estimation, validated or re-opened (fits; baking, publishing and
  // saving), and in the other frames before and after validation. The thread is off the frame
  // path; the other frames are required to allocate nothing (CalibrateCli.RunStartsFromASaved
  // Calibration...), the estimating ones are reported (~2-4k allocations each: the fits'
  // matrices, baking, strings; docs/ARCHITECTURE.md).
  std::uint64_t frames_with_estimate = 0;
  std::uint64_t allocations_in_estimates = 0;
  std::uint64_t allocations_other_frames_estimating = 0;
  std::uint64_t allocations_other_frames_validated = 0;
};

// Where the front end hands over each frame with its tracks (InlineCalibration; in tests, a
// recorder). beginFrame/commitFrame/frameHandled as InlineCalibration's below.
class CalibrationFeed {
 public:
  CalibrationFeed() = default;
  CalibrationFeed(const CalibrationFeed&) = delete;
  CalibrationFeed& operator=(const CalibrationFeed&) = delete;
  CalibrationFeed(CalibrationFeed&&) = delete;
  CalibrationFeed& operator=(CalibrationFeed&&) = delete;
  virtual ~CalibrationFeed() = default;
  virtual photometric::CalibrationFrame* beginFrame() = 0;
  virtual void commitFrame() = 0;
  virtual void frameHandled(std::uint64_t sequence) = 0;
};

class InlineCalibration final : public ReplayGate, public CalibrationFeed {
 public:
  InlineCalibration() = default;
  InlineCalibration(const InlineCalibration&) = delete;
  InlineCalibration& operator=(const InlineCalibration&) = delete;
  InlineCalibration(InlineCalibration&&) = delete;
  InlineCalibration& operator=(InlineCalibration&&) = delete;
  ~InlineCalibration() override;

  // Allocates the records and the calibrator; `stage` receives the tables (must outlive this).
  Result<void> configure(const InlineCalibrationConfig& config,
                         std::optional<photometric::InvEmorModel> basis, PhotometricStage& stage);
  // Start from a saved calibration (published at once, then re-checked). Before start().
  void load(const photometric::CalibrationModel& model);
  // Called on the calibration thread when the calibration freezes (persist it). May block.
  void onValidated(std::function<void(const photometric::OnlineCalibrator&)> f) {
    on_validated_ = std::move(f);
  }

  Result<void> start();  // no-op in synchronous mode
  void stop();           // processes what is queued, then joins

  // Producer side (tracking thread): a record to fill, or nullptr (frame not offered).
  photometric::CalibrationFrame* beginFrame() override;
  void commitFrame() override;
  // Producer side: frame `sequence` has been through the front end (offered or not; every
  // frame, for the replay gate).
  void frameHandled(std::uint64_t sequence) override {
    handled_.store(sequence + 1, std::memory_order_release);
  }
  // The replay gate (PhotometricStage::setReplayGate): every frame up to s handled by the front
  // end and every frame offered up to it consumed. Lossless threaded mode only: there publish()
  // also waits until the stage has taken the previous tables.
  [[nodiscard]] bool replayedUpTo(std::uint64_t s) const override;

  [[nodiscard]] CalibrationSnapshot snapshot() const;
  // Thread-safe (one relaxed load): whether the calibration still wants the exposure sweep of
  // lumaslam's exposure control, i.e. it is not validated (RunnerConfig::sweep_wanted).
  [[nodiscard]] bool wantsExposureSweep() const {
    return state_.load(std::memory_order_relaxed) !=
           static_cast<int>(photometric::CalibrationState::Validated);
  }
  // Liveness for the watchdog: bumps on every loop iteration of the calibration thread.
  [[nodiscard]] std::uint64_t heartbeat() const {
    return heartbeat_.load(std::memory_order_relaxed);
  }
  [[nodiscard]] bool running() const { return thread_.joinable(); }
  // The calibrator (owner thread, after stop() or in synchronous mode).
  [[nodiscard]] const photometric::OnlineCalibrator& calibrator() const { return calibrator_; }
  [[nodiscard]] const ThreadOutcome& threadOutcome() const { return outcome_; }

 private:
  void loop();
  void consume(photometric::CalibrationFrame& frame);
  void publish(std::uint32_t flags);
  // The vignette the tables correct with: the model's, or none when it is not estimated.
  [[nodiscard]] photometric::VignetteModel correctedVignette(
      const photometric::CalibrationModel& m) const;

  InlineCalibrationConfig config_;
  photometric::OnlineCalibrator calibrator_;
  PhotometricStage* stage_ = nullptr;
  std::function<void(const photometric::OnlineCalibrator&)> on_validated_;

  std::unique_ptr<photometric::CalibrationFrame[]> records_;
  std::unique_ptr<SpscRing> filled_;
  std::unique_ptr<SpscRing> free_;
  SlotIndex producer_record_ = kInvalidSlot;
  std::uint64_t version_ = 1;  // the stage's initial tables are version 1

  ThreadHandle thread_;
  ThreadOutcome outcome_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> heartbeat_{0};
  std::atomic<std::uint64_t> offered_{0};
  std::atomic<std::uint64_t> processed_{0};
  std::atomic<std::uint64_t> dropped_oldest_{0};
  std::atomic<std::uint64_t> skipped_{0};
  std::atomic<std::uint64_t> published_{0};
  std::atomic<std::uint64_t> held_{0};
  // What the last publication corrected with (calibration thread), for republish_change.
  std::array<float, 256> published_g_{};
  photometric::VignetteModel published_v_;
  std::atomic<std::uint64_t> handled_{0};  // sequence + 1 of the last frame the front end handled
  std::atomic<std::uint64_t> consumed_up_to_{0};  // sequence + 1 of the last frame consumed
  std::uint64_t consuming_ = 0;                   // calibration thread: the frame in consume()
  std::atomic<int> state_{0};
  std::atomic<std::int64_t> validated_at_{-1};
  std::atomic<std::uint64_t> reopened_{0};
  std::atomic<std::uint64_t> estimate_frames_{0};
  std::atomic<std::uint64_t> estimate_allocs_{0};
  std::atomic<std::uint64_t> estimating_allocs_{0};
  std::atomic<std::uint64_t> validated_allocs_{0};
};

}  // namespace lumaslam::pipeline
