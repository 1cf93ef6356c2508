#include "pipeline/inline_calibration.h"

#include <chrono>
#include <thread>
#include <utility>

#include <spdlog/spdlog.h>

#include "photometric/correction.h"
#include "pipeline/alloc_counter.h"

namespace lumaslam::pipeline {

InlineCalibration::~InlineCalibration() {
  stop();
}

Result<void> InlineCalibration::configure(const InlineCalibrationConfig& config,
                                          std::optional<photometric::InvEmorModel> basis,
                                          PhotometricStage& stage) {
  if (config.records < 2) {
    return usageError("calibration: the feed needs at least 2 records");
  }
  if (auto r = calibrator_.configure(config.calibrator, std::move(basis)); !r) {
    return r;
  }
  config_ = config;
  stage_ = &stage;
  records_ = std::make_unique<photometric::CalibrationFrame[]>(config_.records);
  for (std::uint32_t i = 0; i < config_.records; ++i) {
    records_[i].reserve(config_.calibrator.width, config_.calibrator.height,
                        config_.calibrator.max_tracks);
  }
  filled_ = std::make_unique<SpscRing>(config_.records);
  free_ = std::make_unique<SpscRing>(config_.records);
  producer_record_ = 0;
  for (std::size_t m = 0; m < published_g_.size(); ++m) {
    published_g_[m] = static_cast<float>(m);  // the stage starts uncorrected
  }
  published_v_ = {};
  for (std::uint32_t i = 1; i < config_.records; ++i) {
    free_->tryPush(i);
  }
  return ok();
}

void InlineCalibration::load(const photometric::CalibrationModel& model) {
  calibrator_.load(model);
  state_.store(static_cast<int>(calibrator_.state()), std::memory_order_relaxed);
  publish(photometric::CorrectionFromFile);
}

photometric::VignetteModel InlineCalibration::correctedVignette(
    const photometric::CalibrationModel& m) const {
  return config_.calibrator.estimate_vignette ? m.vignette : photometric::VignetteModel{};
}

void InlineCalibration::publish(std::uint32_t flags) {
  photometric::CorrectionTables& t = stage_->corrections().back();
  const photometric::CalibrationModel& m = calibrator_.model();
  auto n =
      photometric::bake(m.response, config_.calibrator.estimate_vignette ? &m.vignette : nullptr,
                        config_.calibrator.width, config_.calibrator.height, t);
  if (!n) {
    spdlog::error("calibration: {}", n.error().message);
    return;
  }
  t.flags = flags;
  t.version = ++version_;
  published_g_ = m.response.inverseTable();
  published_v_ = correctedVignette(m);
  if (config_.lossless && thread_.joinable()) {
    // The replay gate: one publication in flight at a time, stamped with its frame (the stage
    // takes it at that frame + its delay; at the end of a run nobody may take it: stop()).
    while (stage_->corrections().pending() && !stop_.load(std::memory_order_acquire)) {
      std::this_thread::sleep_for(std::chrono::microseconds(100));
    }
  }
  stage_->setPublishedAfter(consuming_);
  stage_->corrections().publish();
  published_.fetch_add(1, std::memory_order_relaxed);
}

Result<void> InlineCalibration::start() {
  if (config_.synchronous || thread_.joinable()) {
    return ok();
  }
  stop_.store(false, std::memory_order_release);
  auto t = startThread(
      config_.thread, [this] { loop(); }, &outcome_);
  if (!t) {
    return tl::unexpected(t.error());
  }
  thread_ = std::move(*t);
  return ok();
}

void InlineCalibration::stop() {
  if (!thread_.joinable()) {
    return;
  }
  stop_.store(true, std::memory_order_release);
  thread_.join();
}

photometric::CalibrationFrame* InlineCalibration::beginFrame() {
  if (producer_record_ == kInvalidSlot && config_.lossless && thread_.joinable()) {
    // Replay only: wait for the calibrator (it returns records as it finishes them).
    while (!free_->tryPop(producer_record_)) {
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
    return &records_[producer_record_];
  }
  if (producer_record_ == kInvalidSlot && !free_->tryPop(producer_record_)) {
    producer_record_ = kInvalidSlot;
    skipped_.fetch_add(1, std::memory_order_relaxed);
    return nullptr;
  }
  return &records_[producer_record_];
}

void InlineCalibration::commitFrame() {
  if (producer_record_ == kInvalidSlot) {
    return;
  }
  offered_.fetch_add(1, std::memory_order_relaxed);
  if (config_.synchronous) {
    consume(records_[producer_record_]);
    return;  // the producer keeps its record
  }
  const SpscRing::PushResult r = filled_->push(producer_record_);
  if (r.dropped) {
    dropped_oldest_.fetch_add(1, std::memory_order_relaxed);
    producer_record_ = r.dropped_value;  // reuse the dropped one
  } else {
    producer_record_ = kInvalidSlot;
  }
}

bool InlineCalibration::replayedUpTo(std::uint64_t s) const {
  if (handled_.load(std::memory_order_acquire) < s + 1) {
    return false;
  }
  // Every frame up to s was offered (or not) before handled_ moved past it: consumed when the
  // calibrator has passed s or has consumed all that was offered.
  return consumed_up_to_.load(std::memory_order_acquire) >= s + 1 ||
         processed_.load(std::memory_order_acquire) == offered_.load(std::memory_order_acquire);
}

void InlineCalibration::consume(photometric::CalibrationFrame& frame) {
  consuming_ = frame.sequence;
  const std::uint64_t allocs_before = alloc::threadCount();
  const bool was_validated = calibrator_.state() == photometric::CalibrationState::Validated;
  const auto attempts = [this] {
    return calibrator_.stats().estimates + calibrator_.stats().estimate_failures;
  };
  const std::uint64_t attempts_before = attempts();
  const photometric::CalibratorUpdate u = calibrator_.process(frame);
  const photometric::CalibrationState s = calibrator_.state();
  state_.store(static_cast<int>(s), std::memory_order_relaxed);
  if (u.validated) {
    validated_at_.store(calibrator_.stats().validated_at_frame, std::memory_order_relaxed);
    spdlog::info("{}: validated at frame {} (median exposure-ratio error {:.2f} %)",
                 config_.log_name, calibrator_.stats().validated_at_frame,
                 100.0 * calibrator_.stats().median_validation_error);
    publish(photometric::CorrectionValidated);
    if (on_validated_) {
      on_validated_(calibrator_);
    }
  } else if (u.reopened) {
    reopened_.fetch_add(1, std::memory_order_relaxed);
    spdlog::warn(
        "{}: re-opened at frame {}: exposure ratios no longer predicted (median error "
        "{:.1f} %); the lens or camera may have changed",
        config_.log_name, frame.sequence, 100.0 * calibrator_.stats().median_validation_error);
  } else if (u.model_changed && s == photometric::CalibrationState::Estimating &&
             config_.publish_estimates) {
    const photometric::CalibrationModel& m = calibrator_.model();
    const double change = photometric::correctionChange(
        published_g_, published_v_, m.response.inverseTable(), correctedVignette(m));
    if (change >= config_.republish_change) {
      publish(photometric::CorrectionEstimate);
    } else {
      held_.fetch_add(1, std::memory_order_relaxed);
    }
  }
  const std::uint64_t allocs = alloc::threadCount() - allocs_before;
  if (u.validated || u.reopened || attempts() != attempts_before) {
    estimate_frames_.fetch_add(1, std::memory_order_relaxed);
    estimate_allocs_.fetch_add(allocs, std::memory_order_relaxed);
  } else if (was_validated) {
    validated_allocs_.fetch_add(allocs, std::memory_order_relaxed);
  } else {
    estimating_allocs_.fetch_add(allocs, std::memory_order_relaxed);
  }
  consumed_up_to_.store(frame.sequence + 1, std::memory_order_release);
  processed_.fetch_add(1, std::memory_order_release);  // after publish(): the replay gate
}

void InlineCalibration::loop() {
  int idle = 0;
  for (;;) {
    heartbeat_.fetch_add(1, std::memory_order_relaxed);
    SlotIndex idx = kInvalidSlot;
    if (filled_->tryPop(idx)) {
      idle = 0;
      consume(records_[idx]);
      free_->tryPush(idx);
      continue;
    }
    if (stop_.load(std::memory_order_acquire)) {
      // The producer has stopped before stop() is called (the runner drained): one more look.
      if (!filled_->tryPop(idx)) {
        return;
      }
      consume(records_[idx]);
      free_->tryPush(idx);
      continue;
    }
    // Idle: spin briefly, then sleep (this thread is throughput work, not latency-critical).
    if (++idle < 64) {
      std::this_thread::yield();
    } else {
      std::this_thread::sleep_for(std::chrono::microseconds(500));
    }
  }
}

CalibrationSnapshot InlineCalibration::snapshot() const {
  CalibrationSnapshot s;
  s.state = static_cast<photometric::CalibrationState>(state_.load(std::memory_order_relaxed));
  s.frames_offered = offered_.load(std::memory_order_relaxed);
  s.frames_processed = processed_.load(std::memory_order_relaxed);
  s.dropped_oldest = dropped_oldest_.load(std::memory_order_relaxed);
  s.skipped_no_record = skipped_.load(std::memory_order_relaxed);
  s.tables_published = published_.load(std::memory_order_relaxed);
  s.estimates_held = held_.load(std::memory_order_relaxed);
  s.validated_at_frame = validated_at_.load(std::memory_order_relaxed);
  s.reopened = reopened_.load(std::memory_order_relaxed);
  s.frames_with_estimate = estimate_frames_.load(std::memory_order_relaxed);
  s.allocations_in_estimates = estimate_allocs_.load(std::memory_order_relaxed);
  s.allocations_other_frames_estimating = estimating_allocs_.load(std::memory_order_relaxed);
  s.allocations_other_frames_validated = validated_allocs_.load(std::memory_order_relaxed);
  return s;
}

}  // namespace lumaslam::pipeline
