#pragma once
// Test doubles for the pipeline: a synthetic FrameSource and an in-memory io::Dataset.
// Neither allocates per frame, so they can sit on the path the allocation test measures.
//
// Thread-safety: thread-bound (the source thread), like the real sources.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "core/error.h"
#include "io/dataset.h"
#include "pipeline/frame.h"
#include "pipeline/frame_source.h"

namespace lumaslam::pipeline::testing {

// Writes the sequence number into the first 8 raw bytes so that a stage can check that the
// pixels it sees belong to the metadata it sees (catches a slot reused while still in flight).
inline void stampSequence(FrameSlot& slot, std::uint64_t seq) {
  std::memcpy(slot.raw.data(), &seq, sizeof(seq));
}
inline std::uint64_t stampedSequence(const FrameSlot& slot) {
  std::uint64_t seq = 0;
  std::memcpy(&seq, slot.raw.data(), sizeof(seq));
  return seq;
}

class CountingSource final : public FrameSource {
 public:
  // frames == 0: endless (until stopped).
  CountingSource(int width, int height, std::uint64_t frames, bool fill_pixels = false)
      : width_(width), height_(height), frames_(frames), fill_pixels_(fill_pixels) {}

  [[nodiscard]] const char* name() const override { return "counting"; }
  [[nodiscard]] int width() const override { return width_; }
  [[nodiscard]] int height() const override { return height_; }
  Result<void> start() override {
    started_ = true;
    return ok();
  }
  Result<SourceStatus> next(FrameSlot& slot) override {
    if (fail_at_ != 0 && produced_ == fail_at_) {
      return inputError("counting source: injected failure");
    }
    if (frames_ != 0 && produced_ >= frames_) {
      return SourceStatus::EndOfStream;
    }
    if (fill_pixels_) {
      std::uint8_t* p = slot.raw.data();
      const auto base = static_cast<std::uint8_t>(produced_);
      for (std::size_t i = 0; i < slot.raw.pixelCount(); ++i) {
        p[i] = static_cast<std::uint8_t>(base + i);
      }
    }
    if (pace_ns_ > 0 && ((produced_ >> 12U) & 3U) == 0) {
      // Yield now and then: on a loaded machine this lets the stage threads run, so the paced
      // block really delivers; spin out the rest of the period.
      const auto until = std::chrono::steady_clock::now() + std::chrono::nanoseconds(pace_ns_);
      if ((produced_ & 15U) == 0) {
        std::this_thread::yield();
      }
      while (std::chrono::steady_clock::now() < until) {
      }
    }
    stampSequence(slot, produced_);
    slot.meta.sequence = produced_;
    slot.meta.t_sensor_ns = static_cast<std::int64_t>(produced_) * 33'000'000;
    slot.meta.exposure_us = 1000.0F;
    ++produced_;
    return SourceStatus::Frame;
  }
  void stop() override { stopped_.store(true); }

  void failAt(std::uint64_t n) { fail_at_ = n; }
  // Paces one block of 4096 frames in four (yield, then busy-wait `ns` per frame): paced blocks let
  // the stages keep up (frames are delivered), unpaced bursts overrun the rings (frames are
  // dropped).
  void paceAlternateBlocks(std::int64_t ns) { pace_ns_ = ns; }
  [[nodiscard]] std::uint64_t produced() const { return produced_; }
  [[nodiscard]] bool started() const { return started_; }
  [[nodiscard]] bool stopped() const { return stopped_.load(); }

 private:
  int width_;
  int height_;
  std::uint64_t frames_;
  bool fill_pixels_;
  std::uint64_t produced_ = 0;
  std::uint64_t fail_at_ = 0;
  std::int64_t pace_ns_ = 0;
  bool started_ = false;
  std::atomic<bool> stopped_{false};
};

// An io::Dataset held in memory: frames 33 ms apart (t starting at 1 s), exposure known on even
// frames only, images a deterministic pattern.
// A camera that takes an exposure per frame (for lumaslam's exposure control): each frame is a
// uniform picture of mean 255 (radiance * e[µs] * 1e-4)^gamma, clipped, taken with the
// exposure last requested before the previous frame was delivered (latency 1); its metadata
// carries that exposure. Records what was asked; allocates nothing per frame.
class ModelCameraSource final : public FrameSource {
 public:
  ModelCameraSource(int width, int height, std::uint64_t frames, double gamma, double radiance,
                    double initial_us)
      : width_(width),
        height_(height),
        frames_(frames),
        gamma_(gamma),
        radiance_(radiance),
        exposure_us_(initial_us),
        exposures_(frames, 0.0) {}

  [[nodiscard]] const char* name() const override { return "model-camera"; }
  [[nodiscard]] int width() const override { return width_; }
  [[nodiscard]] int height() const override { return height_; }
  Result<void> start() override { return ok(); }
  Result<SourceStatus> next(FrameSlot& slot) override {
    if (produced_ >= frames_) {
      return SourceStatus::EndOfStream;
    }
    if (requested_us_ > 0.0) {
      exposure_us_ = requested_us_;
    }
    const double v = std::min(255.0, 255.0 * std::pow(radiance_ * exposure_us_ * 1e-4, gamma_));
    const auto level = static_cast<std::uint8_t>(std::lround(v));
    std::memset(slot.raw.data(), level, slot.raw.pixelCount());
    slot.meta.sequence = produced_;
    slot.meta.t_sensor_ns = static_cast<std::int64_t>(produced_) * 33'333'333;
    slot.meta.exposure_us = static_cast<float>(exposure_us_);
    exposures_[produced_] = exposure_us_;
    ++produced_;
    return SourceStatus::Frame;
  }
  void stop() override {}
  [[nodiscard]] bool controlsExposure() const override { return true; }
  void requestExposure(double exposure_us) override {
    requested_us_ = exposure_us;
    ++requests_;
  }

  [[nodiscard]] double meanOf(double exposure_us) const {
    return std::min(255.0, 255.0 * std::pow(radiance_ * exposure_us * 1e-4, gamma_));
  }
  [[nodiscard]] const std::vector<double>& exposures() const { return exposures_; }
  [[nodiscard]] std::uint64_t requests() const { return requests_; }

 private:
  int width_;
  int height_;
  std::uint64_t frames_;
  double gamma_;
  double radiance_;
  double exposure_us_;
  double requested_us_ = 0.0;
  std::uint64_t produced_ = 0;
  std::uint64_t requests_ = 0;
  std::vector<double> exposures_;  // the exposure of each frame delivered
};

class FakeDataset final : public io::Dataset {
 public:
  FakeDataset(int width, int height, std::size_t frames, std::int64_t period_ns = 33'000'000) {
    camera_.width = width;
    camera_.height = height;
    camera_.params = {100.0, 100.0, width / 2.0, height / 2.0};
    for (std::size_t i = 0; i < frames; ++i) {
      io::DatasetFrame f;
      f.t_ns = 1'000'000'000 + static_cast<std::int64_t>(i) * period_ns;
      f.exposure_known = (i % 2) == 0;
      f.exposure_us = f.exposure_known ? 500.0 + static_cast<double>(i) : 0.0;
      f.name = std::to_string(i) + ".png";
      frames_.push_back(f);
    }
  }

  [[nodiscard]] io::DatasetFormat format() const override { return io::DatasetFormat::TumMonoVo; }
  [[nodiscard]] const std::string& path() const override { return path_; }
  [[nodiscard]] const std::vector<io::DatasetFrame>& frames() const override { return frames_; }
  [[nodiscard]] const CameraSpec& camera() const override { return camera_; }
  [[nodiscard]] const io::PhotometricFiles& photometric() const override { return photometric_; }
  Result<void> loadImage(std::size_t i, ImageView<std::uint8_t> dst) override {
    if (i >= frames_.size() || dst.width() != camera_.width || dst.height() != camera_.height) {
      return inputError("fake dataset: bad loadImage call");
    }
    ++loads_;
    for (int y = 0; y < dst.height(); ++y) {
      std::uint8_t* row = dst.row(y);
      for (int x = 0; x < dst.width(); ++x) {
        row[x] = static_cast<std::uint8_t>(x + y + static_cast<int>(i));
      }
    }
    return ok();
  }
  [[nodiscard]] std::size_t loads() const { return loads_; }

 private:
  std::string path_ = "/fake/dataset";
  CameraSpec camera_;
  std::vector<io::DatasetFrame> frames_;
  io::PhotometricFiles photometric_;
  std::size_t loads_ = 0;
};

}  // namespace lumaslam::pipeline::testing
