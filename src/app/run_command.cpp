#include "app/run_command.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <sys/resource.h>
#include <thread>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "app/calibration_files.h"
#include "app/config.h"
#include "app/run_input.h"
#include "app/service_notifier.h"
#include "app/source_spec.h"
#include "io/atomic_file.h"
#include "io/dataset.h"
#include "io/trajectory.h"
#include "pipeline/alloc_counter.h"
#include "pipeline/clock.h"
#include "pipeline/dataset_player.h"
#include "pipeline/exposure_control.h"
#include "pipeline/frame_pool.h"
#include "pipeline/frontend_stage.h"
#include "pipeline/inline_calibration.h"
#include "pipeline/odometry_stage.h"
#include "pipeline/photometric_stage.h"
#include "pipeline/runner.h"
#include "pipeline/shutdown.h"
#include "pipeline/thread_table.h"

namespace lumaslam::app {
namespace {

using nlohmann::json;

std::int64_t peakRssKib() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return ru.ru_maxrss;  // Linux reports KiB
}

double ms(std::int64_t ns) {
  return static_cast<double>(ns) * 1e-6;
}

// Decides the photometric correction from the mode and what the dataset brought along.
Result<pipeline::PhotometricConfig> photometricConfig(PhotometricMode mode, const RunInput& in,
                                                      std::string* mode_used) {
  pipeline::PhotometricConfig pc;
  pc.width = in.width;
  pc.height = in.height;
  const io::PhotometricFiles& files = in.photometric();
  const bool has_files = files.inverse_response.has_value() || files.vignette.has_value();
  switch (mode) {
    case PhotometricMode::Online:
      *mode_used = "online";
      return pc;  // identity until the calibration thread publishes tables
    case PhotometricMode::Off:
      *mode_used = "off";
      return pc;
    case PhotometricMode::File:
      if (!has_files) {
        return usageError(
            fmt::format("--photometric file: {} has neither pcalib.txt nor vignette.png{}", in.path,
                        in.live ? " beside its camera file" : ""));
      }
      break;
    case PhotometricMode::Auto:
      if (!has_files) {
        *mode_used = "off";
        return pc;
      }
      break;
  }
  *mode_used = "file";
  pc.inverse_response = files.inverse_response;
  if (files.vignette) {
    // The stage wants 1/V; a vignette that reaches zero cannot be inverted there.
    ImageF32 inv(files.vignette->width(), files.vignette->height());
    for (int y = 0; y < inv.height(); ++y) {
      for (int x = 0; x < inv.width(); ++x) {
        const float v = (*files.vignette)(x, y);
        if (!(v > 1e-3F)) {
          return inputError(
              fmt::format("{}: vignette.png is (near) zero at pixel ({}, {})", in.path, x, y));
        }
        inv(x, y) = 1.0F / v;
      }
    }
    pc.inverse_vignette = std::move(inv);
  }
  return pc;
}

// The odometry's resolution: full, or half (pyramid level 1) for the embedded preset when the
// half is large enough and the frame size even.
int slamDownscale(const AppConfig& cfg, int width, int height) {
  const int d =
      cfg.slam.downscale >= 0 ? cfg.slam.downscale : (cfg.slam.preset == "embedded" ? 1 : 0);
  if (d == 1 && (width / 2 < 160 || height / 2 < 120 || width % 2 != 0 || height % 2 != 0 ||
                 cfg.pipeline.pyramid_levels < 2)) {
    spdlog::warn(
        "slam: {}x{} is not halved (needs an even size of at least 320x240 and 2 "
        "pyramid levels): the odometry runs at full resolution",
        width, height);
    return 0;
  }
  return d;
}

// The odometry's settings from the config's slam section and its preset, at the resolution it
// runs at (width x height: after the downscale).
direct::OdometryConfig odometryConfig(const AppConfig& cfg, int width, int height) {
  direct::OdometryConfig oc;
  oc.levels = cfg.pipeline.pyramid_levels;
  const bool embedded = cfg.slam.preset == "embedded";
  oc.active_points = embedded ? 800 : 2000;
  oc.window.max_keyframes = embedded ? 5 : 7;
  oc.selector.target = embedded ? 1000 : 2000;
  // Sizes are for 640x480 (default) or 320x240 (embedded, half of it); other resolutions scale
  // with the pixel count.
  const double ref = embedded ? 320.0 * 240.0 : 640.0 * 480.0;
  const double px = static_cast<double>(width) * height / ref;
  oc.active_points = std::max(100, static_cast<int>(oc.active_points * px));
  oc.selector.target = std::max(100, static_cast<int>(oc.selector.target * px));
  if (cfg.slam.active_points > 0) {
    oc.active_points = cfg.slam.active_points;
  }
  if (cfg.slam.keyframes > 0) {
    oc.window.max_keyframes = cfg.slam.keyframes;
  }
  if (cfg.slam.candidates > 0) {
    oc.selector.target = cfg.slam.candidates;
  }
  // Measured in docs/DIRECT.md: fewer tracking losses with the embedded preset's 800 points and
  // 5 keyframes, worse accuracy with the default's 2000 and 7.
  oc.max_pixel_interval = static_cast<float>(cfg.slam.activation_pixel_interval >= 0.0
                                                 ? cfg.slam.activation_pixel_interval
                                                 : (embedded ? 8.0 : 0.0));
  oc.max_frames = cfg.slam.max_frames;
  oc.init_min_points = std::max(50, oc.active_points / 10);
  return oc;
}

io::StampedPose stamped(std::int64_t t_ns, const SE3d& T_wc) {
  io::StampedPose p;
  p.t_ns = t_ns;
  p.q = T_wc.unitQuaternion();
  p.t = T_wc.translation();
  return p;
}

// map.ply: ASCII, x y z and the host intensity as grey.
Result<void> writeMapPly(const std::string& path, std::span<const direct::MapPoint> points) {
  std::string out = fmt::format(
      "ply\nformat ascii 1.0\ncomment lumaslam map: marginalised and active points, world "
      "frame\nelement vertex {}\nproperty float x\nproperty float y\nproperty float "
      "z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n",
      points.size());
  for (const auto& p : points) {
    const int g = std::clamp(static_cast<int>(std::lround(p.intensity)), 0, 255);
    out += fmt::format("{} {} {} {} {} {}\n", p.x, p.y, p.z, g, g, g);
  }
  return io::writeFileAtomic(path, out);
}

json latencyJson(std::int64_t p50, std::int64_t p99, std::int64_t max_ns = -1) {
  json j = {{"p50", ms(p50)}, {"p99", ms(p99)}};
  if (max_ns >= 0) {
    j["max"] = ms(max_ns);
  }
  return j;
}

json statsJson(const pipeline::RunStats& s, const json& source, const std::string& photometric,
               const pipeline::FramePool& pool, const pipeline::MemoryLockStatus& mlock,
               std::uint64_t warmup, double wall_s) {
  json stages = json::object();
  json stage_allocs = json::object();
  json latency = json::object();
  std::uint64_t stage_allocs_total = 0;  // the per-frame path: every stage thread's whole loop
  for (const auto& st : s.stages) {
    stage_allocs_total += st.allocs_on_thread;
    stages[st.name] = {{"processed", st.processed},
                       {"consumed", st.consumed},
                       {"errors", st.errors},
                       {"sequence_gaps", st.sequence_gaps},
                       {"ring_dropped", st.ring_dropped}};
    latency[st.name] = latencyJson(st.latency_p50_ns, st.latency_p99_ns, st.latency_max_ns);
    stage_allocs[st.name] = {{"in_process", st.allocs_in_process},
                             {"thread_loop", st.allocs_on_thread}};
  }
  latency["end_to_end"] = latencyJson(s.end_to_end_p50_ns, s.end_to_end_p99_ns);
  json threads = json::array();
  for (const auto& t : s.threads) {
    threads.push_back({{"name", t.requested.name},
                       {"requested",
                        {{"cpu", t.requested.cpu},
                         {"policy", pipeline::toString(t.requested.policy)},
                         {"priority", t.requested.priority},
                         {"stack_bytes", t.requested.stack_bytes}}},
                       {"applied",
                        {{"cpu", t.cpu},
                         {"policy", pipeline::toString(t.policy)},
                         {"priority", t.priority},
                         {"stack_bytes", t.stack_bytes}}},
                       {"fell_back", t.fell_back},
                       {"reason", t.reason}});
  }
  const double fps = wall_s > 0 ? static_cast<double>(s.frames_in) / wall_s : 0.0;
  json j = {
      {"lumaslam_version", LUMASLAM_VERSION},
      {"source", source},
      {"photometric_mode", photometric},
      {"frames",
       {{"in", s.frames_in},
        {"completed", s.frames_completed},
        {"consumed", s.frames_consumed},
        {"dropped", s.droppedTotal()},
        {"dropped_pool_exhausted", s.dropped_pool_exhausted},
        {"pool_exhausted_events", s.pool_exhausted_events},
        {"source_sequence_gaps", s.source_sequence_gaps}}},
      // Fields of DESIGN.md §8 whose producers (tracking, mapping, loop closure) are not in this
      // build yet: null, not invented. calibration_validated_frame is set by --photometric
      // online (null otherwise, or when it did not validate).
      {"tracked", nullptr},
      {"lost", nullptr},
      {"relocalisations", nullptr},
      {"loop_closures", nullptr},
      {"keyframes", nullptr},
      {"map_points", nullptr},
      {"slam", nullptr},
      {"calibration_validated_frame", nullptr},
      {"stages", stages},
      {"latency_ms", latency},
      {"peak_rss_kib", peakRssKib()},
      {"heap_allocations_after_warmup",
       {{"counting_available", s.alloc_counting},
        {"warmup_frames", warmup},
        {"per_frame_path", s.alloc_counting ? json(stage_allocs_total) : json(nullptr)},
        {"stages", stage_allocs},
        // The dataset player decodes PNG/JPEG with OpenCV, which allocates; a camera driver
        // hands over mmap'ed buffers. Reported apart from the per-frame path for that reason.
        {"source_thread", s.alloc_counting ? json(s.source_allocs) : json(nullptr)}}},
      {"pool", {{"slots", pool.size()}, {"bytes", pool.bytes()}}},
      {"memory_lock", {{"locked", mlock.locked}, {"reason", mlock.reason}}},
      {"threads", threads},
      {"wall_time_s", wall_s},
      {"fps", fps},
      {"stopped_by_signal", s.signal != 0 ? json(s.signal) : json(nullptr)},
      {"source_error", s.source_error ? json(s.source_error->message) : json(nullptr)},
  };
  return j;
}

}  // namespace

int runCommand(const RunOptions& options) {
  // First: a SIGTERM during start-up (systemd stopping a service that is still opening its
  // source) then ends the run cleanly at its first frame instead of killing the process.
  if (auto r = pipeline::shutdown::install(); !r) {
    return fail(r.error());
  }
  auto cfg = loadConfig(options.config_path);
  if (!cfg) {
    return fail(cfg.error());
  }
  if (options.photometric) {
    auto mode = parseConfig(fmt::format("photometric: {{ mode: {} }}\n", *options.photometric),
                            "--photometric", *cfg);
    if (!mode) {
      return fail(mode.error());
    }
    cfg = std::move(mode);
  }
  if (options.realtime) {
    cfg->player.realtime = true;
  }
  if (options.max_frames) {
    cfg->player.max_frames = *options.max_frames;
  }

  const std::string source_text = !options.source.empty() ? options.source : cfg->source;
  if (source_text.empty()) {
    spdlog::error(
        "no source: give --source dataset:PATH|v4l2:/dev/videoN|libcamera:ID or a "
        "'source:' key in the --config file");
    return 2;
  }
  auto spec = parseSourceSpec(source_text);
  if (!spec) {
    return fail(spec.error());
  }
  // A camera delivers at its own pace: the pipeline runs as for a paced replay (drops instead of
  // lag, asynchronous mapping).
  if (spec->kind != SourceSpec::Kind::Dataset && spec->kind != SourceSpec::Kind::Sim) {
    cfg->player.realtime = true;
  }
  auto input = openRunInput(*spec, *cfg, options.camera_path, cfg->player.realtime);
  if (!input) {
    return fail(input.error());
  }
  RunInput& in = *input;

  std::error_code ec;
  std::filesystem::create_directories(options.out_dir, ec);
  if (ec) {
    return fail(Error{ErrorKind::Usage, fmt::format("--out {}: cannot create directory: {}",
                                                    options.out_dir, ec.message())});
  }

  std::string photometric_mode;
  auto pc = photometricConfig(cfg->photometric_mode, in, &photometric_mode);
  if (!pc) {
    return fail(pc.error());
  }
  pc->normalize_exposure = cfg->calibration.normalize_exposure;
  pc->saturated_from = cfg->calibration.saturated_from;
  const bool online = photometric_mode == "online";
  // The SLAM needs room for its pyramid, ORB cells and point pattern; below this it is off (the
  // pipeline still runs: photometric correction, calibration, stats).
  constexpr int kSlamMinWidth = 160;
  constexpr int kSlamMinHeight = 120;
  std::string slam_off_reason;
  if (!cfg->slam.enabled) {
    slam_off_reason = "disabled by slam.enabled";
  } else if (in.width < kSlamMinWidth || in.height < kSlamMinHeight) {
    slam_off_reason = fmt::format("{}x{} is too small for the SLAM (needs at least {}x{})",
                                  in.width, in.height, kSlamMinWidth, kSlamMinHeight);
    spdlog::warn("{}: {}; running the pipeline without it", in.path, slam_off_reason);
  }
  const bool slam = slam_off_reason.empty();
  // The inline calibration changes the tables while the SLAM keeps keyframes corrected with
  // older ones: it re-corrects them with the tables the photometric stage keeps for it. Only
  // when the SLAM runs: the stage holds back a swap until the odometry released an old version,
  // so a history nobody releases would stop the swaps after four versions.
  pc->keep_history = online && slam;
  const std::string calib_dir = (std::filesystem::path(options.out_dir) / "photometric").string();

  // Everything the frame path uses is allocated here, before the first frame.
  pipeline::FramePoolConfig pool_cfg;
  pool_cfg.slots = static_cast<std::uint32_t>(cfg->pipeline.pool_slots);
  pool_cfg.width = in.width;
  pool_cfg.height = in.height;
  pool_cfg.pyramid_levels = cfg->pipeline.pyramid_levels;
  pool_cfg.max_tracks = static_cast<std::uint32_t>(cfg->calibration.max_features) * 2;
  auto pool = pipeline::FramePool::create(pool_cfg);
  if (!pool) {
    return fail(pool.error());
  }
  pipeline::PhotometricStage photometric;
  if (auto r = photometric.configure(std::move(*pc)); !r) {
    return fail(r.error());
  }
  // --photometric online: the calibration thread, fed by the front end's tracks; a validated
  // calibration saved by an earlier run (the service's state directory) is the starting point.
  pipeline::InlineCalibration calibration;
  bool had_saved_calibration = false;
  const bool icc_lossless = !cfg->player.realtime;
  if (online) {
    auto basis = responseBasis(*cfg);
    if (!basis) {
      return fail(basis.error());
    }
    pipeline::InlineCalibrationConfig icc =
        inlineCalibrationConfig(*cfg, in.width, in.height, false);
    // A replay as fast as possible is lossless in the calibration too (deterministic); paced
    // playback behaves like a camera: the calibrator never holds the tracking thread up.
    icc.lossless = icc_lossless;
    if (auto r = calibration.configure(icc, std::move(*basis), photometric); !r) {
      return fail(r.error());
    }
    if (cfg->calibration.persist) {
      auto saved = readSavedCalibration(calib_dir, in.width, in.height);
      if (!saved) {
        // A broken saved calibration must not stop the service: start from nothing.
        spdlog::warn("calibration: {}; starting from nothing", saved.error().message);
      } else if (*saved) {
        calibration.load(**saved);
        had_saved_calibration = true;
        spdlog::info(
            "calibration: starting from the one saved in {} (re-checked on the first "
            "frames)",
            calib_dir);
      }
      calibration.onValidated([&](const photometric::OnlineCalibrator& cal) {
        if (auto r = writeCalibrationFolder(calib_dir, cal, cal.exposures(), in.width, in.height);
            !r) {
          spdlog::error("calibration: could not save: {}", r.error().message);
        }
      });
    }
  }
  const int odometry_downscale = slam ? slamDownscale(*cfg, in.width, in.height) : 0;
  pipeline::FrontEndConfig fe;
  fe.width = in.width;
  fe.height = in.height;
  if (online || cfg->features.always || slam) {
    features::TrackerConfig tc;
    tc.orb.max_features = cfg->calibration.max_features;
    tc.max_tracks = cfg->calibration.max_features;
    fe.tracker = tc;
    // With the inline calibration; -1: halved when the odometry is (the embedded preset).
    fe.downscale = cfg->features.downscale >= 0 ? cfg->features.downscale : odometry_downscale;
  }
  pipeline::FrontEndStage frontend;
  if (auto r = frontend.configure(fe, online ? &calibration : nullptr); !r) {
    return fail(r.error());
  }
  if (online && icc_lossless) {
    // A replay as fast as possible: new tables are applied at a frame fixed by the frame they
    // were computed after, not by thread timing (PhotometricStage::setReplayGate).
    photometric.setReplayGate(
        &calibration,
        std::min<std::uint64_t>(4, static_cast<std::uint64_t>(cfg->pipeline.ring_capacity)));
  }
  std::vector<pipeline::Stage*> stages{&photometric, &frontend};
  // The SLAM: a pinhole camera (the sim's and TUM monoVO's rectified ones). A distorted model
  // is used through its pinhole part: geometric rectification is not in the pipeline yet.
  pipeline::MappingStage odometry;
  pipeline::TrackingStage tracking;
  bool sync_mapping = false;
  if (slam) {
    const CameraSpec& cam = in.camera;
    if (cam.params.size() < 4) {
      return fail(
          Error{ErrorKind::Input, fmt::format("{}: camera model without fx fy cx cy", in.path)});
    }
    if (cam.model != CameraModelKind::Pinhole) {
      spdlog::warn(
          "{}: {} camera: the SLAM uses its pinhole part only (no geometric rectification in "
          "the pipeline yet)",
          in.path, toString(cam.model));
    }
    pipeline::OdometryStageConfig oc;
    oc.downscale = odometry_downscale;
    oc.odometry = odometryConfig(*cfg, in.width >> oc.downscale, in.height >> oc.downscale);
    oc.camera = {cam.params[0], cam.params[1], cam.params[2], cam.params[3]};
    oc.width = in.width;
    oc.height = in.height;
    oc.max_tracks = pool_cfg.max_tracks;
    oc.trusted_calibration = photometric_mode == "file" && cfg->calibration.normalize_exposure;
    oc.photometric = online ? &photometric : nullptr;
    // auto: a replay as fast as possible is deterministic (sync); at a camera's pace the
    // tracking must never wait for the mapping (async).
    sync_mapping =
        cfg->slam.mapping == "sync" || (cfg->slam.mapping == "auto" && !cfg->player.realtime);
    oc.mode = sync_mapping ? pipeline::MappingMode::Sync : pipeline::MappingMode::Async;
    // Skipping only makes sense when frames come at the camera's pace: replayed as fast as
    // possible, the rings hold the tracking back instead (WaitForSpace), and skipping would
    // starve the mapping for nothing.
    oc.max_backlog = cfg->player.realtime ? cfg->slam.max_backlog : 0;
    // A camera never waits (DropOldest); a replay as fast as possible keeps the tracking within
    // max_lead frames of the mapping, as a camera's pace would.
    oc.max_lead = cfg->player.realtime ? -1 : cfg->slam.max_lead;
    if (oc.mode == pipeline::MappingMode::Sync && cfg->player.realtime) {
      return fail(usageError("slam.mapping: sync needs frames that are never dropped between the "
                             "stages: not with --realtime / player.realtime (use async)")
                      .value());
    }
    if (auto r = odometry.configure(oc, &frontend); !r) {
      return fail(r.error());
    }
    if (auto r = tracking.configure(&odometry); !r) {
      return fail(r.error());
    }
    stages.push_back(&tracking);
    stages.push_back(&odometry);
    // Without the calibration or features.track: always, ORB tracks are only needed to
    // initialise.
    if (!online && !cfg->features.always) {
      frontend.setTracksWanted(odometry.tracksWanted());
    }
  }

  pipeline::RunnerConfig rc;
  rc.ring_capacity = static_cast<std::uint32_t>(cfg->pipeline.ring_capacity);
  // Replaying as fast as possible must not lose frames to scheduling noise; paced (real-time)
  // playback behaves like a camera and drops the oldest frame instead of lagging.
  rc.overflow = cfg->player.realtime ? pipeline::OverflowPolicy::DropOldest
                                     : pipeline::OverflowPolicy::WaitForSpace;
  rc.threads.set(threadSpec("source", cfg->threads.source));
  rc.threads.set(threadSpec("photometric", cfg->threads.photometric));
  rc.threads.set(threadSpec("tracking", cfg->threads.tracking));
  rc.threads.set(threadSpec("mapping", cfg->threads.mapping));
  rc.warmup_frames = static_cast<std::uint64_t>(cfg->pipeline.warmup_frames);
  rc.max_frames = static_cast<std::uint64_t>(cfg->player.max_frames);
  std::optional<pipeline::ExposureControl> exposure_control;
  if (cfg->exposure_control.lumaslam) {
    auto setup = exposureControlSetup(*cfg, in);
    if (!setup) {
      return fail(setup.error());
    }
    exposure_control.emplace(setup->config, setup->initial_us);
    rc.exposure_control = &*exposure_control;
    if (online) {
      rc.sweep_wanted = [&calibration] { return calibration.wantsExposureSweep(); };
    }
    spdlog::info(
        "exposure: lumaslam's (target mean {:.0f}, {:.0f}-{:.0f} us, sweep {:g} octaves "
        "while calibrating)",
        setup->config.target_mean, setup->config.min_us, exposure_control->maxUs(),
        online ? setup->config.sweep_octaves : 0.0);
  }
  auto runner = pipeline::Runner::create(**pool, in.source(), stages, rc);
  if (!runner) {
    return fail(runner.error());
  }

  pipeline::MemoryLockStatus mlock;
  if (cfg->threads.lock_memory) {
    mlock = pipeline::lockMemory();
  } else {
    mlock.reason = "disabled by threads.lock_memory";
  }
  json source = in.describe(source_text);
  if (in.live) {
    spdlog::info("{}: camera {}x{}, photometric {}", in.path, in.width, in.height,
                 photometric_mode);
  } else {
    spdlog::info("{}: {} frames {}x{}, photometric {}, {}", in.path, in.frames_available, in.width,
                 in.height, photometric_mode,
                 cfg->player.realtime ? "real-time pacing" : "as fast as possible");
  }

  const auto t0 = std::chrono::steady_clock::now();
  if (online) {
    if (auto r = calibration.start(); !r) {
      pipeline::shutdown::uninstall();
      return fail(r.error());
    }
  }
  if (auto r = (*runner)->start(); !r) {
    calibration.stop();
    pipeline::shutdown::uninstall();
    return fail(r.error());
  }
  ServiceNotifier notifier = ServiceNotifier::fromEnvironment();
  notifier.ready(in.live
                     ? fmt::format("running: {}", source_text)
                     : fmt::format("running: {} ({} frames)", source_text, in.frames_available));
  // The watchdog also watches the calibration thread (last entry).
  std::vector<std::uint64_t> beats((*runner)->threadCount() + (online ? 1 : 0));
  const bool progress = !options.quiet && cfg->progress_interval_s > 0;
  bool printed_progress = false;
  auto last = t0;
  auto last_status = t0;
  bool stop_announced = false;
  while (!(*runner)->finished()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    (*runner)->heartbeats(beats);
    if (online) {
      beats.back() = calibration.heartbeat();
    }
    notifier.poll(beats, pipeline::monotonicNs());
    if (notifier.notifying()) {
      const auto now = std::chrono::steady_clock::now();
      if (pipeline::shutdown::requested() && !stop_announced) {
        notifier.stopping("stopping: draining the pipeline and writing outputs");
        stop_announced = true;
      } else if (std::chrono::duration<double>(now - last_status).count() >= 5.0) {
        last_status = now;
        const auto s = (*runner)->stats();
        const double el = std::chrono::duration<double>(now - t0).count();
        notifier.status(fmt::format("running: {} frames, {:.1f} fps, {} dropped", s.frames_in,
                                    el > 0 ? static_cast<double>(s.frames_in) / el : 0.0,
                                    s.droppedTotal()));
      }
    }
    if (progress) {
      const auto now = std::chrono::steady_clock::now();
      if (std::chrono::duration<double>(now - last).count() >= cfg->progress_interval_s) {
        last = now;
        printed_progress = true;
        const auto s = (*runner)->stats();
        const double el = std::chrono::duration<double>(now - t0).count();
        std::fprintf(stderr, "\rframes %llu/%s  %.1f fps  dropped %llu   ",
                     static_cast<unsigned long long>(s.frames_in),
                     in.live ? "live" : std::to_string(in.frames_available).c_str(),
                     el > 0 ? static_cast<double>(s.frames_in) / el : 0.0,
                     static_cast<unsigned long long>(s.droppedTotal()));
      }
    }
  }
  const pipeline::RunStats stats = (*runner)->join();
  calibration.stop();  // processes what the front end offered last, then joins
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  pipeline::shutdown::uninstall();
  if (printed_progress) {
    std::fputc('\n', stderr);
  }

  if (!stop_announced) {
    notifier.stopping("stopping: writing outputs");
  }
  json j = statsJson(stats, source, photometric_mode, **pool, mlock, rc.warmup_frames, wall_s);
  if (in.live) {
    j["source"]["driver"] = in.driverStats();
    if (const json t = in.triggerStats(); !t.is_null()) {
      j["source"]["trigger"].update(t);  // the settings of describe() plus the counters
    }
  }
  if (exposure_control) {
    const pipeline::ExposureControlStats& es = exposure_control->stats();
    j["exposure_control"] = {{"mode", "lumaslam"},
                             {"frames", es.frames},
                             {"skipped", es.skipped},
                             {"sweep_frames", es.sweep_frames},
                             {"clamped", es.clamped},
                             {"min_requested_us", es.min_requested_us},
                             {"max_requested_us", es.max_requested_us},
                             {"base_us", exposure_control->base()},
                             {"response_slope", exposure_control->slope()}};
  } else {
    j["exposure_control"] = {{"mode", "camera"}};
  }
  j["photometric"] = {{"normalize_exposure", cfg->calibration.normalize_exposure},
                      {"saturated_from", cfg->calibration.saturated_from},
                      {"tables_swapped", photometric.swaps()},
                      {"last_tables_version", photometric.current().version}};
  if (slam) {
    direct::Odometry& od = odometry.odometry();
    od.finish();
    const direct::OdometryCounters& c = od.counters();
    io::Trajectory traj;
    traj.reserve(od.frames().size());
    for (const direct::FrameRecord& r : od.frames()) {
      traj.push_back(stamped(r.t_ns, od.worldPose(r)));
    }
    std::sort(traj.begin(), traj.end(),
              [](const io::StampedPose& a, const io::StampedPose& b) { return a.t_ns < b.t_ns; });
    io::Trajectory kfs;
    for (const direct::KeyframeRecord& k : od.keyframes()) {
      kfs.push_back(stamped(k.t_ns, k.T_cw.inverse()));
    }
    const std::filesystem::path out(options.out_dir);
    if (auto r = io::writeTumTrajectory((out / "trajectory.txt").string(), traj); !r) {
      return fail(r.error());
    }
    if (auto r = io::writeTumTrajectory((out / "keyframes.txt").string(), kfs); !r) {
      return fail(r.error());
    }
    if (auto r = writeMapPly((out / "map.ply").string(), od.mapPoints()); !r) {
      return fail(r.error());
    }
    j["tracked"] = c.tracked;
    j["lost"] = c.lost;
    j["relocalisations"] = 0;
    j["loop_closures"] = 0;
    j["keyframes"] = c.keyframes;
    j["map_points"] = od.mapPoints().size();
    j["slam"] = {
        {"enabled", true},
        {"preset", cfg->slam.preset},
        {"resolution",
         fmt::format("{}x{}", in.width >> odometry_downscale, in.height >> odometry_downscale)},
        {"state", direct::toString(od.state())},
        {"initializing_frames", c.initializing},
        {"initialized_at_frame",
         c.initialized_at_frame >= 0 ? json(c.initialized_at_frame) : json(nullptr)},
        {"init_attempts", c.init_attempts},
        {"init_frames_tracked_afterwards", c.init_frames_tracked},
        {"reinitializations", c.reinitializations},
        {"recorrections", c.recorrections},
        {"mapping",
         {{"mode", sync_mapping ? "sync" : "async"},
          {"configured", cfg->slam.mapping},
          {"max_lead", odometry.config().max_lead},
          {"max_backlog", odometry.config().max_backlog},
          {"references_published", odometry.referencesPublished()},
          {"references_adopted", tracking.tracker().counters().adopted},
          {"references_carried_over", tracking.tracker().counters().carried_over},
          {"references_recorrected_by_tracking", tracking.tracker().counters().recorrected},
          {"frames_tracked_by_mapping", c.tracked_by_mapping},
          {"keyframes_declined", c.keyframes_declined},
          {"traces_skipped", c.traces_skipped},
          {"tracking_waited_s", static_cast<double>(tracking.waitedNs()) * 1e-9}}},
        {"table_swaps_deferred", photometric.deferredSwaps()},
        {"activated_points", c.activated},
        {"activated_by_pixel_interval", c.activated_by_pixel_interval},
        {"active_points", od.activePoints()},
        {"window_optimizations", c.optimizations},
        {"last_window_rmse", c.last_rmse},
        {"map_points_dropped", c.map_points_dropped},
        {"time_s",
         {{"track",
           static_cast<double>(od.timing().track_ns + tracking.tracker().counters().track_ns) *
               1e-9},
          {"trace", static_cast<double>(od.timing().trace_ns) * 1e-9},
          {"keyframe", static_cast<double>(od.timing().keyframe_ns) * 1e-9},
          {"keyframe_marginalize", static_cast<double>(od.timing().marginalize_ns) * 1e-9},
          {"keyframe_activate", static_cast<double>(od.timing().activate_ns) * 1e-9},
          {"keyframe_optimize", static_cast<double>(od.timing().optimize_ns) * 1e-9}}}};
    spdlog::info("slam: {} of {} frames tracked, {} lost, {} keyframes, {} map points", c.tracked,
                 c.frames, c.lost, c.keyframes, od.mapPoints().size());
  }
  if (!slam) {
    j["slam"] = {{"enabled", false}, {"reason", slam_off_reason}};
  }
  j["features"] = {{"tracking", frontend.tracking()},
                   {"resolution", fmt::format("{}x{}", in.width >> frontend.downscale(),
                                              in.height >> frontend.downscale())},
                   {"tracked_features", frontend.trackedFeatures()},
                   {"tracking_errors", frontend.trackingErrors()}};
  if (online) {
    const photometric::OnlineCalibrator& cal = calibration.calibrator();
    const pipeline::CalibrationSnapshot snap = calibration.snapshot();
    json c = calibrationJson(cal, in.width, in.height);
    c["started_from_saved"] = had_saved_calibration;
    c["feed"] = {{"lossless", icc_lossless},
                 {"offered", snap.frames_offered},
                 {"processed", snap.frames_processed},
                 {"dropped_oldest", snap.dropped_oldest},
                 {"skipped_busy", snap.skipped_no_record},
                 {"tables_published", snap.tables_published},
                 {"estimates_held", snap.estimates_held}};
    c["thread"] = {{"fell_back", calibration.threadOutcome().fell_back},
                   {"reason", calibration.threadOutcome().reason}};
    // Off the frame path (at a camera's pace tracking never waits for it): reported, not required
    // to be zero (but see CalibrationSnapshot).
    c["thread"]["heap_allocations"] =
        alloc::available()
            ? json{{"frames_with_estimate", snap.frames_with_estimate},
                   {"in_estimates", snap.allocations_in_estimates},
                   {"in_other_frames_estimating", snap.allocations_other_frames_estimating},
                   {"in_other_frames_validated", snap.allocations_other_frames_validated}}
            : json(nullptr);
    j["calibration"] = c;
    j["calibration_validated_frame"] =
        cal.stats().validated_at_frame >= 0 ? json(cal.stats().validated_at_frame) : json();
    // The folder keeps a validated calibration; an estimate only replaces it when there was
    // none or the saved one failed its re-check (then it must not be reused). Nothing is
    // written before a first estimate exists.
    const bool validated = cal.state() == photometric::CalibrationState::Validated;
    const bool keep_saved = had_saved_calibration && cal.stats().reopened == 0;
    if (cal.model().has_estimate && (validated || !keep_saved)) {
      if (auto r = writeCalibrationFolder(calib_dir, cal, cal.exposures(), in.width, in.height);
          !r) {
        return fail(r.error());
      }
    }
  }
  j["service"] = {
      {"notify", notifier.notifying()},
      {"watchdog_interval_s", notifier.watchdogIntervalNs() > 0
                                  ? json(static_cast<double>(notifier.watchdogIntervalNs()) * 1e-9)
                                  : json(nullptr)},
      {"watchdog_pings", notifier.pings()}};
  if (in.sim) {
    // What a `lumaslam sim` folder would hold, for the frames rendered: `lumaslam eval --gt` it.
    const std::string truth_dir = (std::filesystem::path(options.out_dir) / "sim").string();
    if (auto r = in.sim->writeTruth(truth_dir); !r) {
      return fail(r.error());
    }
    j["source"]["truth"] = truth_dir;
    spdlog::info("sim: truth of the {} frames rendered in {}", stats.frames_in, truth_dir);
  }
  const std::string stats_path = (std::filesystem::path(options.out_dir) / "stats.json").string();
  if (auto r = io::writeFileAtomic(stats_path, j.dump(2) + "\n"); !r) {
    return fail(r.error());
  }
  spdlog::info("{} frames in {:.2f} s ({:.1f} fps), {} dropped; wrote {}", stats.frames_in, wall_s,
               wall_s > 0 ? static_cast<double>(stats.frames_in) / wall_s : 0.0,
               stats.droppedTotal(), stats_path);
  if (stats.signal != 0) {
    spdlog::info("stopped by signal {}; outputs written", stats.signal);
  }
  if (stats.source_error) {
    return fail(*stats.source_error);
  }
  return 0;
}

Subcommand addRunCommand(CLI::App& app) {
  // Parsed values live as long as the returned closure (main() keeps it until exit).
  struct Parsed {
    RunOptions opts;
    std::string photometric;
    std::int64_t max_frames = -1;
  };
  auto parsed = std::make_shared<Parsed>();
  CLI::App* run =
      app.add_subcommand("run", "Play a source through the pipeline and write outputs into --out");
  run->add_option("--source", parsed->opts.source,
                  "dataset:PATH (TUM monoVO folder or EuRoC mav0), v4l2:/dev/videoN, libcamera:ID "
                  "(default: the config's 'source:' key)");
  run->add_option("--config", parsed->opts.config_path,
                  "YAML file overriding keys of config/default.yaml");
  run->add_option("--camera", parsed->opts.camera_path,
                  "a camera's intrinsics (DSO camera.txt; pcalib.txt / vignette.png beside it are "
                  "its photometric files), for v4l2: sources (default: the config's 'camera:')");
  run->add_option("--out", parsed->opts.out_dir, "output directory (created if missing)")
      ->capture_default_str();
  run->add_option("--photometric", parsed->photometric,
                  "photometric mode: auto (file if the dataset has pcalib/vignette, else off), "
                  "file, off, online")
      ->check(CLI::IsMember({"auto", "file", "off", "online"}));
  run->add_flag("--realtime", parsed->opts.realtime,
                "pace playback at the recorded frame rate and drop frames rather than lag");
  run->add_option("--max-frames", parsed->max_frames, "stop after N frames (0: all)")
      ->check(CLI::NonNegativeNumber);
  run->add_flag("-q,--quiet", parsed->opts.quiet, "no progress line on the terminal");
  return {run, [parsed] {
            RunOptions opts = parsed->opts;
            if (!parsed->photometric.empty()) {
              opts.photometric = parsed->photometric;
            }
            if (parsed->max_frames >= 0) {
              opts.max_frames = parsed->max_frames;
            }
            return runCommand(opts);
          }};
}

}  // namespace lumaslam::app
