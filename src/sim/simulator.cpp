#include "sim/simulator.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <unistd.h>

#include <fmt/format.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <spdlog/spdlog.h>

#include "io/atomic_file.h"
#include "io/camera_file.h"
#include "io/data_dir.h"
#include "io/photometric_files.h"
#include "io/trajectory.h"
#include "sim/rng.h"

#ifndef LUMASLAM_DEFAULT_DATA_DIR
#define LUMASLAM_DEFAULT_DATA_DIR ""
#endif

namespace lumaslam::sim {
namespace fs = std::filesystem;
namespace {

using Mode = ExposureConfig::Mode;

// A random physical vignette with the corner at [lo, hi] of the centre.
photometric::VignetteModel drawVignette(Rng& rng, double lo, double hi) {
  for (int attempt = 0; attempt < 1000; ++attempt) {
    photometric::VignetteModel v{rng.uniform(-0.7, -0.1), rng.uniform(-0.4, 0.2),
                                 rng.uniform(-0.2, 0.15)};
    const double corner = v(1.0);
    if (corner >= lo && corner <= hi && v.physical()) {
      return v;
    }
  }
  // cos^4-like fallback with the corner at the middle of the range.
  const double c = 0.5 * (lo + hi);
  return {c - 1.0, 0.0, 0.0};
}

// f(0.18) (mid-grey) must look like a real camera's, and no 8-bit step of g may be huge.
bool plausible(const photometric::Response& r) {
  const double mid = static_cast<double>(r.forward(0.18F)) / 255.0;
  if (mid < 0.35 || mid > 0.8) {
    return false;
  }
  const auto& g = r.inverseTable();
  for (std::size_t m = 1; m < 256; ++m) {
    if (g[m] - g[m - 1] > 0.04F) {
      return false;
    }
  }
  return true;
}

}  // namespace

std::vector<std::string> presetNames() {
  return {"const", "autoexp", "lowtex", "fast", "dark", "loop"};
}

Result<SimConfig> presetConfig(const std::string& name, std::uint64_t seed) {
  SimConfig c;
  c.preset = name;
  c.seed = seed;
  Rng rng(seed, 0x9E5E7);
  // The view swings around a direction drawn from the seed unless the preset needs one.
  const double yaw = rng.uniform(-180.0, 180.0);
  if (name == "const") {
    c.frames = 300;
    c.exposure.mode = Mode::Fixed;
    c.motion.yaw_centre_deg = yaw;
  } else if (name == "autoexp") {
    c.frames = 600;
    c.scene.window_ratio = 25.0;
    c.scene.window_size[0] = 3.0;  // a glass front: large enough to swing the auto-exposure
    c.scene.window_size[1] = 2.0;
    c.motion.yaw_centre_deg = 0.0;  // facing the window wall; swings bring it in and out
    c.motion.yaw_range_deg = 110.0;
  } else if (name == "lowtex") {
    c.frames = 450;
    c.scene.plain_faces = {0, 2, 3};
    c.scene.boxes = 2;
    c.scene.pillars = 0;
    c.motion.yaw_centre_deg = 90.0;  // the plain y-max wall
    c.motion.yaw_range_deg = 35.0;
    c.motion.region = {2.5, 5.5, 1.8, 3.2, 1.2, 1.6};
  } else if (name == "fast") {
    c.frames = 300;
    c.motion.mean_speed = 1.2;
    c.motion.control_points = 10;
    c.motion.region = {1.8, 6.2, 1.5, 4.5, 1.0, 1.8};
    c.motion.yaw_centre_deg = yaw;
    c.motion.yaw_range_deg = 120.0;
    c.render.motion_blur = true;
    c.exposure.max_ms = 12.0;
    c.scene.light_scale = 2.0;  // a bright room: short exposures, as fast motion needs
    c.exposure.target_mean = 95.0;
  } else if (name == "dark") {
    c.frames = 300;
    c.scene.light_scale = 0.025;  // dim even at the longest exposure and gain 8
    c.sensor.gain = 8.0;
    c.exposure.max_ms = 30.0;
    c.motion.yaw_centre_deg = yaw;
  } else if (name == "loop") {
    c.frames = 2100;         // 70 s
    c.scene.room[0] = 16.0;  // a hall: one lap of the loop is ~26 m
    c.scene.room[1] = 10.0;
    c.scene.pillars = 3;
    c.scene.boxes = 12;
    c.scene.pillar_region[0] = 0.42F;
    c.scene.pillar_region[1] = 0.58F;
    c.scene.pillar_region[2] = 0.4F;
    c.scene.pillar_region[3] = 0.6F;
    c.motion.kind = MotionConfig::Kind::Circuit;
    c.motion.mean_speed = 0.5;  // upper bound: a loop of ~30 m takes > 60 s
    c.motion.control_points = 16;
    c.motion.region = {2.3, 13.7, 2.0, 8.0, 1.2, 1.6};
    c.motion.yaw_range_deg = 20.0;
  } else {
    std::string names;
    for (const auto& n : presetNames()) {
      names += (names.empty() ? "" : ", ") + n;
    }
    return usageError(fmt::format("unknown preset '{}' (presets: {})", name, names));
  }
  finalizeConfig(c);
  return c;
}

void finalizeConfig(SimConfig& c) {
  c.motion.duration_s = c.frames / c.fps;
}

Result<std::unique_ptr<Simulator>> Simulator::create(const SimConfig& config) {
  if (config.width < 32 || config.height < 32 || config.width > 8192 || config.height > 8192) {
    return usageError(
        fmt::format("image size {}x{} out of range (32..8192)", config.width, config.height));
  }
  if (config.frames < 1) {
    return usageError("--frames must be at least 1");
  }
  if (!(config.fps > 0.0) || !(config.hfov_deg > 10.0 && config.hfov_deg < 150.0)) {
    return usageError("fps must be positive and the field of view within 10..150 degrees");
  }
  std::unique_ptr<Simulator> s(new Simulator());
  s->config_ = config;
  Rng rng(config.seed, 0xCA11);

  // Camera: ideal pinhole, square pixels, principal point at the image centre.
  const double f = 0.5 * config.width / std::tan(0.5 * config.hfov_deg * std::numbers::pi / 180.0);
  s->k_ = Intrinsics{
      f, f, 0.5 * (config.width - 1), 0.5 * (config.height - 1), config.width, config.height};

  // Response.
  const std::string data_dir = io::sharedDataDir(config.data_dir);
  const std::string emor_path = data_dir.empty() ? "" : data_dir + "/emor/emor.txt";
  const bool want_emor = config.response == "emor" ||
                         (config.response == "auto" && !emor_path.empty() && fs::exists(emor_path));
  if (want_emor) {
    auto model = photometric::readEmor(emor_path);
    if (!model) {
      return tl::unexpected(model.error());
    }
    static constexpr double kSigma[] = {1.2, 0.6, 0.3, 0.15};
    bool found = false;
    for (int attempt = 0; attempt < 200 && !found; ++attempt) {
      std::vector<double> coeffs;
      for (const double sigma : kSigma) {
        coeffs.push_back(rng.normal(0.0, sigma));
      }
      auto r = photometric::Response::fromEmor(*model, coeffs);
      if (r && plausible(*r)) {
        s->response_ = *r;
        s->emor_coeffs_ = coeffs;
        found = true;
      }
    }
    if (!found) {
      auto r = photometric::Response::fromEmor(*model, {});
      if (!r) {
        return tl::unexpected(r.error());
      }
      s->response_ = *r;
    }
    s->response_source_ = "emor:" + emor_path;
  } else if (config.response == "auto" || config.response == "builtin") {
    s->response_ = photometric::Response::builtin();
    s->response_source_ = "builtin";
  } else {
    auto g = io::readPcalib(config.response);
    if (!g) {
      return tl::unexpected(g.error());
    }
    auto r = photometric::Response::fromInverse(*g, config.response);
    if (!r) {
      return tl::unexpected(r.error());
    }
    s->response_ = *r;
    s->response_source_ = "file:" + config.response;
  }

  s->vignette_ = drawVignette(rng, config.vignette_corner_min, config.vignette_corner_max);
  s->sensor_ = std::make_unique<Sensor>(
      config.sensor, s->response_,
      photometric::vignetteImage(s->vignette_, config.width, config.height));

  s->scene_ = Scene::build(config.scene, config.seed);
  s->path_ = std::make_unique<CameraPath>(config.motion, config.seed);
  // Keep the camera out of the furniture: drop boxes within 0.45 m of the path.
  s->scene_.removeBoxesNear(s->path_->samples(0.05), 0.45F);
  s->renderer_ = std::make_unique<Renderer>(s->scene_, s->k_, config.render);

  // Start exposure: what brings frame 0 to the target mean (an auto-exposure that has
  // settled before recording starts), found on the noise-free frame.
  {
    SensorConfig quiet = config.sensor;
    quiet.noise = false;
    const Sensor probe(quiet, s->response_,
                       photometric::vignetteImage(s->vignette_, config.width, config.height));
    s->renderer_->render(*s->path_, 0.0, 0.0, s->radiance_);
    ImageU8 tmp;
    double e = 10.0;
    for (int it = 0; it < 8; ++it) {
      const double mean = probe.expose(s->radiance_, e, 0, tmp);
      const double ratio =
          static_cast<double>(
              s->response_.inverse(static_cast<float>(config.exposure.target_mean))) /
          std::max(static_cast<double>(s->response_.inverse(static_cast<float>(mean))), 1e-4);
      e = std::clamp(e * ratio, config.exposure.min_ms, config.exposure.max_ms);
    }
    s->initial_exposure_ms_ = e;
  }
  s->exposure_ = std::make_unique<ExposureController>(config.exposure, config.fps,
                                                      s->initial_exposure_ms_, s->response_);
  return s;
}

FrameInfo Simulator::next(ImageU8& out, ImageF32* radiance) {
  FrameInfo info;
  info.index = next_;
  const double t = timeOf(next_);
  info.t_s = config_.t0_s + t;
  info.exposure_ms = exposure_->exposureFor(next_);
  info.T_world_cam = path_->pose(t);
  ImageF32& target = radiance != nullptr ? *radiance : radiance_;
  info.blur_samples = renderer_->render(*path_, t, info.exposure_ms * 1e-3, target);
  std::uint64_t state = config_.seed * 0x9E3779B97F4A7C15ULL + static_cast<std::uint64_t>(next_);
  info.mean_grey = sensor_->expose(target, info.exposure_ms, splitMix64(state), out);
  exposure_->observe(next_, info.mean_grey);
  max_blur_samples_ = std::max(max_blur_samples_, info.blur_samples);
  exposure_min_seen_ =
      next_ == 0 ? info.exposure_ms : std::min(exposure_min_seen_, info.exposure_ms);
  exposure_max_seen_ = std::max(exposure_max_seen_, info.exposure_ms);
  ++next_;
  return info;
}

CameraSpec Simulator::cameraSpec() const {
  CameraSpec spec;
  spec.model = CameraModelKind::Pinhole;
  spec.params = {k_.fx, k_.fy, k_.cx, k_.cy};
  spec.width = k_.width;
  spec.height = k_.height;
  spec.rectify = RectifyMode::None;
  spec.output_width = k_.width;
  spec.output_height = k_.height;
  return spec;
}

nlohmann::json Simulator::truth() const {
  using nlohmann::json;
  json j;
  j["generator"] = "lumaslam sim";
  j["preset"] = config_.preset;
  j["seed"] = config_.seed;
  j["frames"] = config_.frames;
  j["frames_rendered"] = next_;
  j["fps"] = config_.fps;
  j["t0_s"] = config_.t0_s;
  j["conventions"] = {
      {"pose",
       "groundtruth.txt: T_world_cam (camera-to-world), TUM format, world z up; camera "
       "x right, y down, z forward"},
      {"timestamp", "centre of the exposure of the centre row"},
      {"pixel", "(0,0) is the centre of the top-left pixel"},
      {"photometry",
       "M = round(f(E)), E = L * V(x) * exposure_ms * sensitivity * gain (+ noise), "
       "pcalib.txt = 255 * f^-1, vignette.png = V"}};
  j["camera"] = {{"model", "pinhole"},  {"fx", k_.fx},
                 {"fy", k_.fy},         {"cx", k_.cx},
                 {"cy", k_.cy},         {"width", k_.width},
                 {"height", k_.height}, {"hfov_deg", config_.hfov_deg}};
  j["response"] = {{"source", response_source_},
                   {"emor_coefficients", emor_coeffs_},
                   {"inverse", response_.inverseTable()}};
  j["vignette"] = {{"model", "V(R) = 1 + v1 R^2 + v2 R^4 + v3 R^6, R = 1 at the corners"},
                   {"v1", vignette_.v1},
                   {"v2", vignette_.v2},
                   {"v3", vignette_.v3},
                   {"corner", vignette_(1.0)}};
  const auto& e = config_.exposure;
  j["exposure"] = {{"mode", exposureModeName(e.mode)},
                   {"initial_ms", initial_exposure_ms_},
                   {"target_mean", e.target_mean},
                   {"lag_frames", e.lag_frames},
                   {"smoothing", e.smoothing},
                   {"min_ms", e.min_ms},
                   {"max_ms", e.max_ms},
                   {"schedule_octaves", e.schedule_octaves},
                   {"schedule_period_s", e.schedule_period_s},
                   {"seen_min_ms", exposure_min_seen_},
                   {"seen_max_ms", exposure_max_seen_}};
  const auto& sc = config_.sensor;
  j["sensor"] = {{"full_well_e", sc.full_well_e},
                 {"read_noise_e", sc.read_noise_e},
                 {"gain", sc.gain},
                 {"sensitivity", sc.sensitivity},
                 {"noise", sc.noise ? "gaussian approximation of poisson-gaussian" : "off"}};
  j["render"] = {{"motion_blur", config_.render.motion_blur},
                 {"max_blur_samples_used", max_blur_samples_},
                 {"rolling_shutter_line_time_s", config_.render.line_time_s},
                 {"edge_supersampling", config_.render.edge_supersampling},
                 {"texture_filter", "trilinear mip-map"}};
  j["scene"] = scene_.describe();
  j["motion"] = path_->describe();
  return j;
}

Result<void> writeTruthFiles(const Simulator& s, const std::vector<FrameInfo>& frames,
                             const std::string& dir, const nlohmann::json& extra) {
  std::string times;
  io::Trajectory gt;
  gt.reserve(frames.size());
  for (const FrameInfo& info : frames) {
    times += fmt::format("{:05d} {:.9f} {:.6f}\n", info.index, info.t_s, info.exposure_ms);
    io::StampedPose p;
    p.t_ns = static_cast<std::int64_t>(std::llround(info.t_s * 1e9));
    p.q = Eigen::Quaterniond(info.T_world_cam.so3().matrix());
    p.t = info.T_world_cam.translation();
    gt.push_back(p);
  }
  if (auto r = io::writeFileAtomic(dir + "/times.txt", times); !r) {
    return r;
  }
  if (auto r = io::writeTumTrajectory(dir + "/groundtruth.txt", gt); !r) {
    return r;
  }
  if (auto r = io::writeCameraFile(dir + "/camera.txt", s.cameraSpec()); !r) {
    return r;
  }
  if (auto r = io::writePcalib(dir + "/pcalib.txt", s.response().pcalib()); !r) {
    return r;
  }
  if (auto r = io::writeVignette(dir + "/vignette.png", s.sensor().vignette().view()); !r) {
    return r;
  }
  nlohmann::json truth = s.truth();
  truth.update(extra);
  return io::writeFileAtomic(dir + "/truth.json", truth.dump(2) + "\n");
}

Result<WriteSummary> writeSequence(const SimConfig& config, const std::string& out_dir,
                                   const WriteOptions& options) {
  using Clock = std::chrono::steady_clock;
  const auto t_start = Clock::now();
  std::error_code ec;
  const fs::path out(out_dir);
  if (fs::exists(out, ec) && !fs::is_directory(out, ec)) {
    return usageError(out_dir + ": exists and is not a directory");
  }
  if (fs::is_directory(out, ec) && !fs::is_empty(out, ec) && !options.force) {
    return usageError(out_dir + ": exists and is not empty (use --force to replace it)");
  }
  const fs::path parent = out.has_parent_path() ? out.parent_path() : fs::path(".");
  fs::create_directories(parent, ec);
  const fs::path stage =
      parent / fmt::format(".{}.partial-{}", out.filename().string(), static_cast<int>(getpid()));
  fs::remove_all(stage, ec);
  if (!fs::create_directories(stage / "images", ec)) {
    return inputError(fmt::format("{}: cannot create ({})", stage.string(), ec.message()));
  }
  // Removes the staging folder on every early return.
  struct Cleanup {
    fs::path dir;
    bool armed = true;
    ~Cleanup() {
      if (armed) {
        std::error_code e;
        fs::remove_all(dir, e);
      }
    }
  } cleanup{stage};

  auto sim = Simulator::create(config);
  if (!sim) {
    return tl::unexpected(sim.error());
  }
  Simulator& s = **sim;
  WriteSummary summary;
  summary.response_source = s.responseSource();

  std::vector<FrameInfo> frames;
  frames.reserve(static_cast<std::size_t>(std::max(config.frames, 0)));
  ImageU8 frame;
  std::vector<std::uint8_t> png;
  const std::vector<int> png_params = {cv::IMWRITE_PNG_COMPRESSION, 1, cv::IMWRITE_PNG_STRATEGY,
                                       cv::IMWRITE_PNG_STRATEGY_RLE};
  const int n = config.frames;
  const std::vector<int> sheet_frames = {0, n / 3, (2 * n) / 3, n - 1};
  std::vector<cv::Mat> sheet_tiles;
  std::vector<std::string> sheet_labels;
  double render_s = 0.0;
  double encode_s = 0.0;
  for (int i = 0; i < n; ++i) {
    if (options.stop && options.stop()) {
      return inputError(
          fmt::format("{}: interrupted after {} of {} frames; nothing written", out_dir, i, n));
    }
    const auto t0 = Clock::now();
    const FrameInfo info = s.next(frame);
    const auto t1 = Clock::now();
    const cv::Mat mat(frame.height(), frame.width(), CV_8UC1, frame.data());
    if (!cv::imencode(".png", mat, png, png_params)) {
      return makeError(ErrorKind::Internal, "PNG encoding failed");
    }
    const std::string name = fmt::format("{:05d}.png", i);
    {
      std::ofstream f(stage / "images" / name, std::ios::binary);
      f.write(reinterpret_cast<const char*>(png.data()), static_cast<std::streamsize>(png.size()));
      if (!f) {
        return inputError(fmt::format("{}: write failed", (stage / "images" / name).string()));
      }
    }
    render_s += std::chrono::duration<double>(t1 - t0).count();
    encode_s += std::chrono::duration<double>(Clock::now() - t1).count();
    frames.push_back(info);
    if (!options.contact_sheet.empty() &&
        std::find(sheet_frames.begin(), sheet_frames.end(), i) != sheet_frames.end()) {
      cv::Mat small;
      cv::resize(mat, small, cv::Size(mat.cols / 2, mat.rows / 2), 0, 0, cv::INTER_AREA);
      sheet_tiles.push_back(small);
      sheet_labels.push_back(fmt::format("{} #{} e={:.2f}ms", config.preset, i, info.exposure_ms));
    }
    if (options.progress && (i % 30 == 29 || i + 1 == n)) {
      std::fprintf(stderr, "\rlumaslam: sim: %d/%d frames (%.1f fps)   ", i + 1, n,
                   (i + 1) / std::max(render_s + encode_s, 1e-9));
      if (i + 1 == n) {
        std::fputc('\n', stderr);
      }
    }
  }

  summary.frames = n;
  summary.render_s = render_s;
  summary.encode_s = encode_s;
  const nlohmann::json timing = {{"timing",
                                  {{"render_s", render_s},
                                   {"encode_s", encode_s},
                                   {"render_fps", n / std::max(render_s, 1e-9)}}}};
  if (auto r = writeTruthFiles(s, frames, stage.string(), timing); !r) {
    return tl::unexpected(r.error());
  }

  // Contact sheet (outside the sequence folder, so it is written directly, atomically).
  if (!options.contact_sheet.empty() && !sheet_tiles.empty()) {
    const int tw = sheet_tiles[0].cols;
    const int th = sheet_tiles[0].rows;
    cv::Mat sheet(2 * th, 2 * tw, CV_8UC1, cv::Scalar(0));
    for (std::size_t k = 0; k < sheet_tiles.size() && k < 4; ++k) {
      cv::Mat roi =
          sheet(cv::Rect(static_cast<int>(k % 2) * tw, static_cast<int>(k / 2) * th, tw, th));
      sheet_tiles[k].copyTo(roi);
      cv::putText(roi, sheet_labels[k], cv::Point(6, th - 8), cv::FONT_HERSHEY_SIMPLEX, 0.45,
                  cv::Scalar(0), 3, cv::LINE_AA);
      cv::putText(roi, sheet_labels[k], cv::Point(6, th - 8), cv::FONT_HERSHEY_SIMPLEX, 0.45,
                  cv::Scalar(255), 1, cv::LINE_AA);
    }
    std::vector<std::uint8_t> buf;
    cv::imencode(".png", sheet, buf, {cv::IMWRITE_PNG_COMPRESSION, 9});
    if (auto r = io::writeFileAtomic(
            options.contact_sheet,
            std::string_view(reinterpret_cast<const char*>(buf.data()), buf.size()));
        !r) {
      return tl::unexpected(r.error());
    }
  }

  // Flush the staged folder to disk once, then move it into place.
  ::sync();
  if (fs::exists(out, ec)) {
    const fs::path old =
        parent / fmt::format(".{}.old-{}", out.filename().string(), static_cast<int>(getpid()));
    fs::rename(out, old, ec);
    if (ec) {
      return inputError(fmt::format("{}: cannot replace ({})", out_dir, ec.message()));
    }
    fs::rename(stage, out, ec);
    fs::remove_all(old);
  } else {
    fs::rename(stage, out, ec);
  }
  if (ec) {
    return inputError(fmt::format("{}: cannot move the finished sequence into place ({})", out_dir,
                                  ec.message()));
  }
  cleanup.armed = false;
  summary.total_s = std::chrono::duration<double>(Clock::now() - t_start).count();
  return summary;
}

}  // namespace lumaslam::sim
