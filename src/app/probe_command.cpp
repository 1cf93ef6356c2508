#include "app/probe_command.h"

#include <cstdio>
#include <ctime>
#include <memory>
#include <string>
#include <utility>

#include <fmt/format.h>

#include "app/config.h"
#include "app/run_input.h"
#include "app/source_spec.h"
#include "libcamera/libcamera_source.h"
#include "pipeline/clock.h"
#include "pipeline/frame.h"
#include "v4l2/probe.h"
#include "v4l2/v4l2_source.h"

namespace lumaslam::app {
namespace {

struct ProbeOptions {
  std::string source;
  std::string config_path;
  std::string size;  // WxH; empty: v4l2.width/height, else the device's current size
  int frames = 5;
  double timeout_s = 10.0;
};

using pipeline::monotonicNs;

// Captures up to `frames` frames within the timeout and prints each one's metadata. Returns how
// many came, or the source's error.
Result<int> listFrames(pipeline::FrameSource& src, int w, int h, const ProbeOptions& o) {
  pipeline::FrameSlot slot;
  slot.raw.resize(w, h);
  std::printf("frames: sequence t_sensor_s latency_ms exposure_us gain mean flags\n");
  const std::int64_t end = monotonicNs() + static_cast<std::int64_t>(o.timeout_s * 1e9);
  int got = 0;
  while (got < o.frames && monotonicNs() < end) {
    auto r = src.next(slot);
    if (!r) {
      return tl::unexpected(r.error());
    }
    if (*r == pipeline::SourceStatus::EndOfStream) {
      break;
    }
    if (*r != pipeline::SourceStatus::Frame) {
      continue;
    }
    ++got;
    const pipeline::FrameMeta& m = slot.meta;
    double sum = 0.0;
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        sum += slot.raw(x, y);
      }
    }
    std::printf("  %llu %.6f %.2f %s %s %.1f%s%s%s\n", static_cast<unsigned long long>(m.sequence),
                static_cast<double>(m.t_sensor_ns) * 1e-9,
                static_cast<double>(monotonicNs() - m.t_sensor_ns) * 1e-6,
                m.has(pipeline::FlagExposureUnknown) ? "unknown"
                                                     : fmt::format("{:.0f}", m.exposure_us).c_str(),
                m.has(pipeline::FlagGainUnknown) ? "unknown"
                                                 : fmt::format("{:.3g}", m.analogue_gain).c_str(),
                sum / (static_cast<double>(w) * h),
                m.has(pipeline::FlagDroppedBefore) ? " dropped-before" : "",
                m.has(pipeline::FlagExposureUnknown) ? " exposure-unknown" : "",
                m.has(pipeline::FlagGainUnknown) ? " gain-unknown" : "");
  }
  return got;
}

Result<std::pair<int, int>> parseSize(const std::string& text, int w, int h) {
  if (!text.empty() && (std::sscanf(text.c_str(), "%dx%d", &w, &h) != 2 || w <= 0 || h <= 0)) {
    return usageError(fmt::format("--size {}: expected WxH", text));
  }
  return std::pair<int, int>{w, h};
}

int enoughFrames(const std::string& where, int got, const ProbeOptions& o) {
  if (got < o.frames) {
    return fail(Error{ErrorKind::Device, fmt::format("{}: {} of {} frames within {} s", where, got,
                                                     o.frames, o.timeout_s)});
  }
  return 0;
}

int probeLibcamera(const SourceSpec& spec, const AppConfig& cfg, const ProbeOptions& o) {
  auto cams = drivers::libcam::listCameras();
  if (!cams) {
    return fail(cams.error());
  }
  std::printf("libcamera cameras: %zu\n", cams->size());
  for (const std::string& c : *cams) {
    std::printf("  %s\n", c.c_str());
  }
  if (o.frames <= 0) {
    return 0;
  }
  auto size = parseSize(o.size, 0, 0);  // 0 x 0: the camera's default
  if (!size) {
    return fail(size.error());
  }
  auto src = drivers::libcam::LibcameraSource::open(
      libcameraConfig(cfg, spec.location, size->first, size->second));
  if (!src) {
    return fail(src.error());
  }
  if (auto r = (*src)->start(); !r) {
    return fail(r.error());
  }
  const drivers::libcam::LibcameraNegotiated& n = (*src)->negotiated();
  std::printf("capture: %s %s %dx%d stride %d, %d buffers, exposure %s, gain %s (libcamera %s)\n",
              n.id.c_str(), n.pixel_format.c_str(), n.width, n.height, n.stride, n.buffers,
              n.exposure_control ? "ExposureTime" : "unknown",
              n.gain_control ? "AnalogueGain" : "unknown", n.libcamera_version.c_str());
  auto got = listFrames(**src, n.width, n.height, o);
  if (!got) {
    return fail(got.error());
  }
  const drivers::libcam::LibcameraStats st = (*src)->stats();
  std::printf(
      "summary: %d of %d frames in %.1f s max, %llu gaps (%llu lost), %llu timeouts, "
      "%llu buffer errors%s\n",
      *got, o.frames, o.timeout_s, static_cast<unsigned long long>(st.gaps),
      static_cast<unsigned long long>(st.frames_lost), static_cast<unsigned long long>(st.timeouts),
      static_cast<unsigned long long>(st.buffer_errors),
      st.disconnects != 0U ? ", disconnected" : "");
  (*src)->stop();
  return enoughFrames(n.id, *got, o);
}

int probeCommand(const ProbeOptions& o) {
  auto spec = parseSourceSpec(o.source);
  if (!spec) {
    return fail(spec.error());
  }
  if (spec->kind == SourceSpec::Kind::Dataset || spec->kind == SourceSpec::Kind::Sim) {
    return fail(Error{ErrorKind::Usage,
                      fmt::format("--source {}: probe takes a camera (v4l2:/dev/videoN or "
                                  "libcamera:ID)",
                                  o.source)});
  }
  auto cfg = loadConfig(o.config_path);
  if (!cfg) {
    return fail(cfg.error());
  }
  if (spec->kind == SourceSpec::Kind::Libcamera) {
    return probeLibcamera(*spec, *cfg, o);
  }
  auto text = drivers::v4l2::describeDevice(spec->location);
  if (!text) {
    return fail(text.error());
  }
  std::fputs(text->c_str(), stdout);
  if (o.frames <= 0) {
    return 0;
  }
  auto size = parseSize(o.size, cfg->v4l2.width, cfg->v4l2.height);
  if (!size) {
    return fail(size.error());
  }
  auto [w, h] = *size;
  if (w <= 0 || h <= 0) {
    auto cur = drivers::v4l2::currentSize(spec->location);
    if (!cur) {
      return fail(cur.error());
    }
    w = cur->first;
    h = cur->second;
  }
  auto src = drivers::v4l2::V4l2Source::open(v4l2Config(*cfg, spec->location, w, h));
  if (!src) {
    return fail(src.error());
  }
  if (auto r = (*src)->start(); !r) {
    return fail(r.error());
  }
  const drivers::v4l2::V4l2Negotiated& n = (*src)->negotiated();
  std::printf("capture: %s %dx%d stride %u, %d buffers, %s fps, exposure %s, gain %s\n",
              drivers::v4l2::toString(n.format), n.width, n.height, n.bytes_per_line, n.buffers,
              n.fps > 0 ? fmt::format("{:.2f}", n.fps).c_str() : "unknown",
              n.exposure_control.empty() ? "unknown" : n.exposure_control.c_str(),
              n.gain_control.empty() ? "unknown" : n.gain_control.c_str());
  auto got = listFrames(**src, w, h, o);
  if (!got) {
    return fail(got.error());
  }
  const drivers::v4l2::V4l2Stats st = (*src)->stats();
  std::printf(
      "summary: %d of %d frames in %.1f s max, %llu gaps (%llu lost), %llu timeouts, "
      "%llu buffer errors, state %s\n",
      *got, o.frames, o.timeout_s, static_cast<unsigned long long>(st.gaps),
      static_cast<unsigned long long>(st.frames_lost), static_cast<unsigned long long>(st.timeouts),
      static_cast<unsigned long long>(st.buffer_errors), drivers::toString(st.state));
  (*src)->stop();
  return enoughFrames(spec->location, *got, o);
}

}  // namespace

Subcommand addProbeCommand(CLI::App& app) {
  auto o = std::make_shared<ProbeOptions>();
  CLI::App* cmd = app.add_subcommand(
      "probe", "Show what a camera offers and the metadata of a few captured frames");
  cmd->add_option("--source", o->source,
                  "v4l2:/dev/videoN, or libcamera:ID|INDEX (libcamera: "
                  "lists the cameras)")
      ->required();
  cmd->add_option("--config", o->config_path,
                  "YAML file with the v4l2: / libcamera: settings to capture with");
  cmd->add_option("--size", o->size,
                  "capture size WxH (default: v4l2.width/height, else the device's current; "
                  "libcamera: the camera's default)");
  cmd->add_option("--frames", o->frames, "frames to capture and list (0: only describe)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--timeout", o->timeout_s, "seconds to wait for those frames")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  return {cmd, [o] { return probeCommand(*o); }};
}

}  // namespace lumaslam::app
