#include "app/run_input.h"

#include <filesystem>
#include <system_error>
#include <utility>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "io/camera_file.h"
#include "io/photometric_files.h"

namespace lumaslam::app {

using nlohmann::json;

pipeline::FrameSource& RunInput::source() const {
  if (trigger) {
    return *trigger;
  }
  if (v4l2) {
    return *v4l2;
  }
  if (libcamera) {
    return *libcamera;
  }
  if (sim) {
    return *sim;
  }
  return *player;
}

json RunInput::describe(const std::string& spec_text) const {
  const char* format = v4l2                                                ? "v4l2"
                       : libcamera                                         ? "libcamera"
                       : sim                                               ? "sim"
                       : dataset->format() == io::DatasetFormat::TumMonoVo ? "tum_monovo"
                                                                           : "euroc";
  json j = {
      {"spec", spec_text}, {"format", format},
      {"path", path},      {"width", width},
      {"height", height},  {"frames_available", live ? json(nullptr) : json(frames_available)}};
  if (v4l2) {
    const drivers::v4l2::V4l2Negotiated& n = v4l2->negotiated();
    j["v4l2"] = {
        {"driver", n.driver},
        {"card", n.card},
        {"bus", n.bus},
        {"pixel_format", drivers::v4l2::toString(n.format)},
        {"bytes_per_line", n.bytes_per_line},
        {"fps", n.fps > 0.0 ? json(n.fps) : json(nullptr)},
        {"buffers", n.buffers},
        {"exposure_control", n.exposure_control.empty() ? json(nullptr) : json(n.exposure_control)},
        {"gain_control", n.gain_control.empty() ? json(nullptr) : json(n.gain_control)},
        {"controls", v4l2->mediaDevice().empty() ? "read" : "request"},
        {"media_device", v4l2->mediaDevice().empty() ? json(nullptr) : json(v4l2->mediaDevice())}};
  } else if (libcamera) {
    const drivers::libcam::LibcameraNegotiated& n = libcamera->negotiated();
    j["libcamera"] = {{"id", n.id},
                      {"model", n.model.empty() ? json(nullptr) : json(n.model)},
                      {"pixel_format", n.pixel_format},
                      {"stride", n.stride},
                      {"buffers", n.buffers},
                      {"exposure_control", n.exposure_control},
                      {"gain_control", n.gain_control},
                      {"version", n.libcamera_version}};
  }
  if (live) {
    j["trigger"] = describeTrigger();
  }
  return j;
}

json RunInput::describeTrigger() const {
  if (!trigger) {
    return nullptr;
  }
  const drivers::gpio::TriggerConfig& c = trigger->config();
  json j = {{"mode", drivers::gpio::toString(c.mode)},
            {"line", trigger->stats().line},
            {"active_low", c.line.active_low},
            {"offset_us", static_cast<double>(c.match.offset_ns) / 1e3},
            {"window_us", static_cast<double>(c.match.window_ns) / 1e3}};
  if (c.mode == drivers::gpio::TriggerMode::Trigger) {
    j["rate_hz"] = c.rate_hz;
    j["pulse_us"] = static_cast<double>(c.pulse_ns) / 1e3;
    json plan = json::array();
    for (const std::int64_t w : c.pulse_plan_ns) {
      plan.push_back(static_cast<double>(w) / 1e3);
    }
    j["pulse_plan_us"] = std::move(plan);
    j["exposure_from_pulse"] = c.exposure_from_pulse;
  } else {
    j["edge"] = c.edge == drivers::gpio::EdgeKind::Rising ? "rising" : "falling";
  }
  return j;
}

json RunInput::triggerStats() const {
  if (!trigger) {
    return nullptr;
  }
  const drivers::gpio::TriggerStats s = trigger->stats();
  const drivers::gpio::MatchCounters& m = s.match;
  return {{"mode", drivers::gpio::toString(s.mode)},
          {"pulses", s.pulses},
          {"late_pulses", s.late_pulses},
          {"max_pulse_overrun_ms", static_cast<double>(s.max_pulse_overrun_ns) * 1e-6},
          {"edges_read", s.edges_read},
          {"line_errors", s.line_errors},
          {"ring_drops", s.ring_drops},
          {"exposure_from_pulse", s.exposure_from_pulse},
          {"gpio_thread_allocations",
           s.gpio_thread_allocations >= 0 ? json(s.gpio_thread_allocations) : json(nullptr)},
          {"frames", m.frames},
          {"matched", m.matched},
          {"unmatched_frames", m.unmatched_frames},
          {"unmatched_edges", m.unmatched_edges},
          {"sequence_slips", m.sequence_slips},
          {"overflow", m.overflow},
          {"residual_max_us", static_cast<double>(m.max_abs_residual_ns) / 1e3},
          {"residual_mean_us", m.mean_residual_ns / 1e3},
          {"thread",
           {{"policy", pipeline::toString(s.thread.policy)},
            {"priority", s.thread.priority},
            {"cpu", s.thread.cpu},
            {"fell_back", s.thread.fell_back},
            {"reason", s.thread.reason}}}};
}

namespace {

json recoveryJson(const drivers::RecoveryCounters& r) {
  return {{"episodes", r.episodes},
          {"attempts", r.attempts},
          {"failed_attempts", r.failed_attempts},
          {"recoveries", r.recoveries}};
}

}  // namespace

json RunInput::driverStats() const {
  if (libcamera) {
    const drivers::libcam::LibcameraStats s = libcamera->stats();
    return {{"state", drivers::toString(s.state)},
            {"frames", s.frames},
            {"gaps", s.gaps},
            {"frames_lost", s.frames_lost},
            {"timeouts", s.timeouts},
            {"buffer_errors", s.buffer_errors},
            {"cancelled", s.cancelled},
            {"requeue_errors", s.requeue_errors},
            {"dropped_behind", s.dropped_behind},
            {"exposure_unknown", s.exposure_unknown},
            {"gain_unknown", s.gain_unknown},
            {"timestamps_substituted", s.timestamps_substituted},
            {"disconnects", s.disconnects},
            {"libcamera_thread_allocations", s.libcamera_thread_allocations},
            {"recovery", recoveryJson(s.recovery)}};
  }
  if (!v4l2) {
    return nullptr;
  }
  const drivers::v4l2::V4l2Stats s = v4l2->stats();
  return {{"state", drivers::toString(s.state)},
          {"frames", s.frames},
          {"gaps", s.gaps},
          {"frames_lost", s.frames_lost},
          {"buffer_errors", s.buffer_errors},
          {"short_buffers", s.short_buffers},
          {"timeouts", s.timeouts},
          {"io_errors", s.io_errors},
          {"device_lost", s.device_lost},
          {"timestamps_substituted", s.timestamps_substituted},
          {"exposure_unknown", s.exposure_unknown},
          {"request_errors", s.request_errors},
          {"monotonic_timestamps", v4l2->negotiated().monotonic_timestamps},
          {"recovery", recoveryJson(s.recovery)}};
}

drivers::v4l2::V4l2Config v4l2Config(const AppConfig& cfg, const std::string& device, int width,
                                     int height) {
  const AppConfig::V4l2& v = cfg.v4l2;
  drivers::v4l2::V4l2Config c;
  c.device = device;
  c.width = width;
  c.height = height;
  c.pixel_format = v.pixel_format;
  c.fps = v.fps;
  c.input = v.input;
  c.buffers = v.buffers;
  c.exposure_mode = v.exposure;
  c.exposure_us = v.exposure_us;
  c.exposure_unit_us = v.exposure_unit_us;
  c.gain = v.gain;
  c.gain_scale = v.gain_scale;
  c.controls = v.controls;
  c.media_device = v.media_device;
  c.timeout_ms = v.timeout_ms;
  c.timeouts_before_reopen = v.timeouts_before_reopen;
  c.recovery.backoff_initial_ns = static_cast<std::int64_t>(v.reopen_backoff_ms) * 1'000'000;
  c.recovery.backoff_max_ns = static_cast<std::int64_t>(v.reopen_backoff_max_ms) * 1'000'000;
  c.max_reopen_attempts = static_cast<std::uint32_t>(v.max_reopen_attempts);
  return c;
}

drivers::libcam::LibcameraConfig libcameraConfig(const AppConfig& cfg, const std::string& camera,
                                                 int width, int height) {
  const AppConfig::Libcamera& l = cfg.libcamera;
  drivers::libcam::LibcameraConfig c;
  c.camera = camera;
  c.width = width;
  c.height = height;
  c.pixel_format = l.pixel_format;
  c.buffers = l.buffers;
  c.fps = l.fps;
  c.exposure = l.exposure;
  c.exposure_us = l.exposure_us;
  c.gain = l.gain;
  c.timeout_ms = l.timeout_ms;
  c.recovery.backoff_initial_ns = static_cast<std::int64_t>(l.reacquire_backoff_ms) * 1'000'000;
  c.recovery.backoff_max_ns = static_cast<std::int64_t>(l.reacquire_backoff_max_ms) * 1'000'000;
  c.recovery.max_attempts = static_cast<std::uint32_t>(l.max_reacquire_attempts);
  return c;
}

drivers::gpio::TriggerConfig triggerConfig(const AppConfig& cfg, double fps) {
  const AppConfig::Trigger& t = cfg.trigger;
  drivers::gpio::TriggerConfig c;
  c.mode = t.mode == "trigger" ? drivers::gpio::TriggerMode::Trigger
                               : drivers::gpio::TriggerMode::Strobe;
  c.line = {t.chip, t.line, t.active_low};
  c.rate_hz = t.rate_hz > 0.0 ? t.rate_hz : fps;
  c.pulse_ns = static_cast<std::int64_t>(t.pulse_us) * 1000;
  for (const std::int64_t w : t.pulse_plan_us) {
    c.pulse_plan_ns.push_back(w * 1000);
  }
  c.exposure_from_pulse = t.exposure_from_pulse;
  c.edge = t.edge == "falling" ? drivers::gpio::EdgeKind::Falling : drivers::gpio::EdgeKind::Rising;
  c.match.offset_ns = static_cast<std::int64_t>(t.offset_us) * 1000;
  c.match.window_ns = static_cast<std::int64_t>(t.window_us) * 1000;
  c.match.capacity = static_cast<std::uint32_t>(t.pending_edges);
  c.thread = threadSpec("trigger", cfg.threads.trigger);
  return c;
}

namespace {

Result<RunInput> openSimInput(const SourceSpec& spec, const AppConfig& cfg) {
  auto sim_spec = parseSimSourceSpec(spec.location);
  if (!sim_spec) {
    return tl::unexpected(sim_spec.error());
  }
  auto src = SimSource::create(*sim_spec, cfg.exposure_control.lumaslam);
  if (!src) {
    return tl::unexpected(src.error());
  }
  RunInput in;
  in.sim = std::move(*src);
  in.path = "sim:" + spec.location;
  in.width = in.sim->width();
  in.height = in.sim->height();
  in.camera = in.sim->simulator().cameraSpec();
  in.frames_available = static_cast<std::size_t>(in.sim->frames());
  in.live_photometric = in.sim->truePhotometric();
  return in;
}

Result<RunInput> openDatasetInput(const SourceSpec& spec, bool realtime) {
  auto dataset = io::openDataset(spec.location);
  if (!dataset) {
    return tl::unexpected(dataset.error());
  }
  RunInput in;
  in.dataset = std::move(*dataset);
  in.path = in.dataset->path();
  in.width = in.dataset->width();
  in.height = in.dataset->height();
  in.camera = in.dataset->camera();
  in.frames_available = in.dataset->frames().size();
  pipeline::PlayerConfig pc;
  pc.realtime = realtime;
  in.player = std::make_unique<pipeline::DatasetPlayer>(*in.dataset, pc);
  return in;
}

Result<RunInput> openLiveInput(const SourceSpec& spec, const AppConfig& cfg,
                               const std::string& camera_override) {
  const bool is_v4l2 = spec.kind == SourceSpec::Kind::V4l2;
  const char* scheme = is_v4l2 ? "v4l2" : "libcamera";
  const std::string camera_path = !camera_override.empty() ? camera_override : cfg.camera;
  if (camera_path.empty()) {
    return usageError(fmt::format(
        "{}:{}: a camera needs its intrinsics: give --camera camera.txt (DSO format) or a "
        "'camera:' key in the --config file",
        scheme, spec.location));
  }
  auto cam = io::readCameraFile(camera_path);
  if (!cam) {
    return tl::unexpected(cam.error());
  }
  RunInput in;
  in.live = true;
  in.path = spec.location;
  in.camera = *cam;
  in.width = is_v4l2 && cfg.v4l2.width > 0 ? cfg.v4l2.width : cam->width;
  in.height = is_v4l2 && cfg.v4l2.height > 0 ? cfg.v4l2.height : cam->height;
  if (in.width != cam->width || in.height != cam->height) {
    return usageError(fmt::format("{}: the camera file is {}x{}, v4l2.width/height ask for {}x{}",
                                  camera_path, cam->width, cam->height, in.width, in.height));
  }
  // The calibration folder's photometric files, as a TUM monoVO folder would have them.
  const std::filesystem::path dir = std::filesystem::path(camera_path).parent_path();
  std::error_code ec;
  if (const auto p = (dir / "pcalib.txt").string(); std::filesystem::exists(p, ec)) {
    auto g = io::readPcalib(p);
    if (!g) {
      return tl::unexpected(g.error());
    }
    in.live_photometric.inverse_response = *g;
  }
  if (const auto p = (dir / "vignette.png").string(); std::filesystem::exists(p, ec)) {
    auto v = io::readVignette(p, in.width, in.height);
    if (!v) {
      return tl::unexpected(v.error());
    }
    in.live_photometric.vignette = std::move(*v);
  }
  pipeline::FrameSource* camera = nullptr;
  if (is_v4l2) {
    auto src = drivers::v4l2::V4l2Source::open(v4l2Config(cfg, spec.location, in.width, in.height));
    if (!src) {
      return tl::unexpected(src.error());
    }
    in.v4l2 = std::move(*src);
    camera = in.v4l2.get();
  } else {
    auto src = drivers::libcam::LibcameraSource::open(
        libcameraConfig(cfg, spec.location, in.width, in.height));
    if (!src) {
      return tl::unexpected(src.error());
    }
    in.libcamera = std::move(*src);
    camera = in.libcamera.get();
  }
  if (cfg.trigger.mode != "off") {
    const double fps = is_v4l2 ? cfg.v4l2.fps : cfg.libcamera.fps;
    if (cfg.trigger.mode == "trigger" && cfg.trigger.rate_hz <= 0.0 && fps <= 0.0) {
      return usageError(fmt::format(
          "trigger.rate_hz: give the pulse rate ({}.fps is 0, the driver's own)", scheme));
    }
    auto trig = drivers::gpio::TriggeredSource::open(*camera, triggerConfig(cfg, fps));
    if (!trig) {
      return tl::unexpected(trig.error());
    }
    in.trigger = std::move(*trig);
  }
  return in;
}

}  // namespace

Result<ExposureControlSetup> exposureControlSetup(const AppConfig& cfg, const RunInput& in) {
  if (!in.source().controlsExposure()) {
    return usageError(fmt::format(
        "exposure_control.mode: lumaslam, but {} cannot take an exposure per frame (it needs "
        "v4l2 with controls: request and an exposure control of known unit, libcamera with "
        "exposure: manual, a trigger.mode: trigger with exposure_from_pulse and no "
        "pulse_plan_us, or sim:PRESET; a recording cannot)",
        in.path));
  }
  const AppConfig::ExposureControl& e = cfg.exposure_control;
  ExposureControlSetup out;
  out.config.target_mean = e.target_mean;
  out.config.smoothing = e.smoothing;
  out.config.min_us = e.min_us;
  out.config.max_us = e.max_us;
  out.config.sweep_octaves = e.sweep_octaves;
  out.config.sweep_period_s = e.sweep_period_s;
  out.config.sweep_steps = e.sweep_steps;
  out.config.latency_frames = in.source().exposureLatencyFrames();
  if (in.trigger) {
    out.config.fps = in.trigger->config().rate_hz;
    out.initial_us = static_cast<double>(in.trigger->config().pulse_ns) / 1000.0;
  } else if (in.libcamera) {
    out.config.fps = cfg.libcamera.fps;
    out.initial_us = cfg.libcamera.exposure_us;
  } else if (in.sim) {
    out.config.fps = in.sim->simulator().config().fps;
    out.initial_us = in.sim->simulator().initialExposureMs() * 1000.0;
  } else {
    out.config.fps = cfg.v4l2.fps;
    out.initial_us = cfg.v4l2.exposure_us;
  }
  if (!(out.config.fps > 0.0)) {
    out.config.fps = 30.0;
  }
  return out;
}

Result<RunInput> openRunInput(const SourceSpec& spec, const AppConfig& cfg,
                              const std::string& camera_path, bool realtime) {
  switch (spec.kind) {
    case SourceSpec::Kind::Dataset:
      if (cfg.trigger.mode != "off") {
        spdlog::warn("{}: trigger.mode {} is for a live camera; ignored for a recorded dataset",
                     spec.location, cfg.trigger.mode);
      }
      return openDatasetInput(spec, realtime);
    case SourceSpec::Kind::V4l2:
    case SourceSpec::Kind::Libcamera:
      return openLiveInput(spec, cfg, camera_path);
    case SourceSpec::Kind::Sim:
      return openSimInput(spec, cfg);
  }
  return usageError(fmt::format("{}: unknown source kind", spec.location));
}

}  // namespace lumaslam::app
