#include "app/sim_source.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string_view>

#include <fmt/format.h>

#include "io/atomic_file.h"
#include "io/camera_file.h"
#include "io/photometric_files.h"
#include "photometric/vignette.h"
#include "pipeline/frame.h"

namespace lumaslam::app {

Result<SimSourceSpec> parseSimSourceSpec(const std::string& text) {
  SimSourceSpec spec;
  const auto c1 = text.find(':');
  spec.preset = text.substr(0, c1);
  const auto bad = [&] {
    return usageError(fmt::format(
        "--source 'sim:{}': expected sim:PRESET[:SEED[:FRAMES]] (a positive seed and frame count)",
        text));
  };
  const auto number = [](std::string_view s, std::uint64_t& out) {
    if (s.empty() || s.size() > 12 || s.find_first_not_of("0123456789") != std::string_view::npos) {
      return false;
    }
    out = std::stoull(std::string(s));
    return true;
  };
  if (c1 != std::string::npos) {
    const std::string rest = text.substr(c1 + 1);
    const auto c2 = rest.find(':');
    std::uint64_t v = 0;
    if (!number(std::string_view(rest).substr(0, c2), v)) {
      return bad();
    }
    spec.seed = v;
    if (c2 != std::string::npos) {
      if (!number(std::string_view(rest).substr(c2 + 1), v) || v == 0 || v > 1'000'000) {
        return bad();
      }
      spec.frames = static_cast<int>(v);
    }
  }
  return spec;
}

SimSource::SimSource(std::unique_ptr<sim::Simulator> sim, bool external)
    : sim_(std::move(sim)), external_(external) {
  const auto n = static_cast<std::size_t>(sim_->config().frames);
  rendered_.reserve(n);
}

Result<std::unique_ptr<SimSource>> SimSource::create(const SimSourceSpec& spec,
                                                     bool external_exposure) {
  auto cfg = sim::presetConfig(spec.preset, spec.seed);
  if (!cfg) {
    return tl::unexpected(cfg.error());
  }
  if (spec.frames > 0) {
    cfg->frames = spec.frames;
  }
  if (external_exposure) {
    cfg->exposure.mode = sim::ExposureConfig::Mode::External;
  }
  sim::finalizeConfig(*cfg);
  auto s = sim::Simulator::create(*cfg);
  if (!s) {
    return tl::unexpected(s.error());
  }
  return std::unique_ptr<SimSource>(new SimSource(std::move(*s), external_exposure));
}

Result<pipeline::SourceStatus> SimSource::next(pipeline::FrameSlot& slot) {
  if (sim_->nextIndex() >= sim_->config().frames) {
    return pipeline::SourceStatus::EndOfStream;
  }
  if (external_ && requested_us_ > 0.0) {
    sim_->setNextExposureMs(requested_us_ / 1000.0);
  }
  const sim::FrameInfo info = sim_->next(slot.raw);
  slot.meta.sequence = static_cast<std::uint64_t>(info.index);
  slot.meta.t_sensor_ns = static_cast<std::int64_t>(std::llround(info.t_s * 1e9));
  slot.meta.exposure_us = static_cast<float>(info.exposure_ms * 1000.0);
  slot.meta.analogue_gain = static_cast<float>(sim_->config().sensor.gain);
  rendered_.push_back(info);
  return pipeline::SourceStatus::Frame;
}

io::PhotometricFiles SimSource::truePhotometric() const {
  io::PhotometricFiles f;
  f.inverse_response = sim_->response().pcalib();
  const ImageF32& v = sim_->sensor().vignette();
  ImageF32 copy(v.width(), v.height());
  std::copy(v.data(), v.data() + v.pixelCount(), copy.data());
  f.vignette = std::move(copy);
  return f;
}

Result<void> SimSource::writeTruth(const std::string& dir) const {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) {
    return inputError(fmt::format("{}: cannot create ({})", dir, ec.message()));
  }
  return sim::writeTruthFiles(*sim_, rendered_, dir, {{"frames_rendered", rendered_.size()}});
}

}  // namespace lumaslam::app
