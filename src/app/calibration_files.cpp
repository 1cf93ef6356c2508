#include "app/calibration_files.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

#include <fmt/format.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <spdlog/spdlog.h>

#include "io/atomic_file.h"
#include "io/data_dir.h"
#include "io/photometric_files.h"
#include "photometric/vignette.h"

namespace lumaslam::app {

using nlohmann::json;
namespace ph = lumaslam::photometric;

pipeline::InlineCalibrationConfig inlineCalibrationConfig(const AppConfig& cfg, int width,
                                                          int height, bool synchronous) {
  pipeline::InlineCalibrationConfig ic;
  ph::CalibratorConfig& c = ic.calibrator;
  const AppConfig::Calibration& a = cfg.calibration;
  c.width = width;
  c.height = height;
  c.max_tracks = static_cast<std::size_t>(a.max_features);
  c.history = a.history_frames;
  c.vignette_gap = a.vignette_gap;
  c.response_max_gap = std::min(8, a.history_frames - 1);
  c.estimate_every = a.estimate_every;
  c.response.model = a.response_model == "quadratic" ? ph::ResponseModelKind::Quadratic
                                                     : ph::ResponseModelKind::Emor;
  c.response.emor_coefficients = a.emor_coefficients;
  c.vignette_before_response = a.vignette_before_response;
  c.validation.threshold = a.validation_threshold;
  c.validation.required_consecutive = static_cast<std::size_t>(a.validation_pairs);
  c.validation.allowed_misses = static_cast<std::size_t>(a.validation_misses);
  c.vignette_sets = static_cast<std::size_t>(a.vignette_pairs);
  if (a.vignette_max_ratio < 0.0) {  // auto
    c.vignette_max_log_ratio =
        cfg.exposure_control.lumaslam ? photometric::kSweepVignetteMaxLogRatio : 0.0;
  } else {
    c.vignette_max_log_ratio = a.vignette_max_ratio > 0.0 ? std::log(a.vignette_max_ratio) : 0.0;
  }
  c.vignette.weight_by_noise = a.vignette_weight_by_noise;
  c.vignette_refine_similarity = a.vignette_refine_similarity;
  c.response_store_by_coverage = a.response_store_by_coverage;
  c.validation.window = std::max<std::size_t>(2 * c.validation.required_consecutive, 30);
  c.validation.failure_median = a.failure_median;
  ic.synchronous = synchronous;
  ic.publish_estimates = a.publish_estimates;
  ic.republish_change = a.republish_change;
  ic.thread = {"calibration", cfg.threads.calibration.cpu, cfg.threads.calibration.policy,
               cfg.threads.calibration.priority,
               static_cast<std::size_t>(cfg.threads.calibration.stack_kib) * 1024};
  return ic;
}

Result<std::optional<ph::InvEmorModel>> responseBasis(const AppConfig& cfg) {
  const std::string& m = cfg.calibration.response_model;
  if (m == "quadratic") {
    return std::optional<ph::InvEmorModel>{};
  }
  const std::string path =
      (std::filesystem::path(io::sharedDataDir()) / "emor" / "invemor.txt").string();
  std::error_code ec;
  if (m == "auto" && !std::filesystem::exists(path, ec)) {
    spdlog::info("calibration: {} not found: the quadratic response model is used", path);
    return std::optional<ph::InvEmorModel>{};
  }
  auto basis = ph::readInvEmor(path);
  if (!basis) {
    return tl::unexpected(basis.error());
  }
  if (static_cast<int>(basis->hinv.size()) < cfg.calibration.emor_coefficients) {
    return usageError(fmt::format("photometric.emor_coefficients: {} has only {} basis functions",
                                  path, basis->hinv.size()));
  }
  return std::optional<ph::InvEmorModel>{std::move(*basis)};
}

namespace {

const char* modelName(ph::ResponseModelKind k) {
  return k == ph::ResponseModelKind::Emor ? "emor" : "quadratic";
}

// Exposure per frame from the chained ratio estimates, in ms, anchored to the metadata by the
// one global scale that cannot be observed (the geometric mean of the metadata where known;
// 1 ms at the first frame without any). A frame whose ratio could not be estimated continues
// the chain with the metadata ratio when both frames have one, else with no change.
}  // namespace

std::vector<double> estimatedExposuresMs(std::span<const ph::ExposureRecord> rec) {
  std::vector<double> log_e(rec.size(), 0.0);
  for (std::size_t i = 1; i < rec.size(); ++i) {
    double step = rec[i].log_ratio_to_previous;
    if (!std::isfinite(step)) {
      step = rec[i].exposure_ms_metadata > 0 && rec[i - 1].exposure_ms_metadata > 0
                 ? std::log(rec[i].exposure_ms_metadata / rec[i - 1].exposure_ms_metadata)
                 : 0.0;
    }
    log_e[i] = log_e[i - 1] + step;
  }
  double offset = 0.0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < rec.size(); ++i) {
    if (rec[i].exposure_ms_metadata > 0) {
      offset += std::log(rec[i].exposure_ms_metadata) - log_e[i];
      ++n;
    }
  }
  offset = n > 0 ? offset / static_cast<double>(n) : 0.0;
  std::vector<double> e(rec.size());
  for (std::size_t i = 0; i < rec.size(); ++i) {
    e[i] = std::exp(log_e[i] + offset);
  }
  return e;
}

namespace {

std::string base64(const std::vector<unsigned char>& in) {
  static constexpr char kTable[] =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((in.size() + 2) / 3 * 4);
  for (std::size_t i = 0; i < in.size(); i += 3) {
    const std::uint32_t b0 = in[i];
    const std::uint32_t b1 = i + 1 < in.size() ? in[i + 1] : 0U;
    const std::uint32_t b2 = i + 2 < in.size() ? in[i + 2] : 0U;
    const std::uint32_t v = (b0 << 16U) | (b1 << 8U) | b2;
    out += kTable[(v >> 18U) & 63U];
    out += kTable[(v >> 12U) & 63U];
    out += i + 1 < in.size() ? kTable[(v >> 6U) & 63U] : '=';
    out += i + 2 < in.size() ? kTable[v & 63U] : '=';
  }
  return out;
}

}  // namespace

json calibrationJson(const ph::OnlineCalibrator& cal, int width, int height) {
  const ph::CalibrationModel& m = cal.model();
  const ph::CalibratorStats& s = cal.stats();
  const ph::CorrespondenceStats& c = s.correspondences;
  return {
      {"format", "lumaslam-calibration-1"},
      {"width", width},
      {"height", height},
      {"state", ph::toString(cal.state())},
      {"validated", cal.state() == ph::CalibrationState::Validated},
      {"has_estimate", m.has_estimate},
      {"response",
       cal.vignetteOnly()
           ? json{{"model", "linear: not estimated (no exposure change yet; vignette only)"},
                  {"coefficients", json::array()}}
           : json{{"model", modelName(m.model)},
                  {"coefficients", m.coefficients},
                  // Where the fit's samples lay; outside, g is the model's extrapolation.
                  {"observed_levels",
                   m.observed_min_level >= 0
                       ? json::array({m.observed_min_level, m.observed_max_level})
                       : json()}}},
      {"vignette",
       {{"model", "1 + v1 R^2 + v2 R^4 + v3 R^6, R = 1 at the corners"},
        {"v1", m.vignette.v1},
        {"v2", m.vignette.v2},
        {"v3", m.vignette.v3},
        {"corner", m.vignette(1.0)},
        // The radius the fit's samples reached; beyond it V is the polynomial's extrapolation.
        {"observed_radius", m.observed_radius >= 0.0 ? json(m.observed_radius) : json()},
        // 2: the samples stopped short of the corners, so R^6 was not fitted (v3 = 0).
        {"terms", m.vignette_terms > 0 ? json(m.vignette_terms) : json()}}},
      {"validation",
       {{"last_error", s.last_validation_error},
        {"median_error", s.median_validation_error},
        {"pairs", s.validation_pairs},
        {"validated_at_frame", s.validated_at_frame >= 0 ? json(s.validated_at_frame) : json()},
        {"frames_used", s.validated_frames_used},
        {"reopened", s.reopened}}},
      {"frames", s.frames},
      {"response_pairs", s.response_pairs},
      {"response_pairs_order_rejected", s.response_pairs_order_rejected},
      {"vignette_pairs", s.vignette_pairs},
      {"estimates", s.estimates},
      {"estimate_failures", s.estimate_failures},
      {"vignette_only_estimates", s.vignette_only_estimates},
      {"last_estimator_error", s.last_error},
      {"exposure_estimated", s.exposure_estimated},
      {"correspondences",
       {{"input", c.input},
        {"border", c.border},
        {"displacement_outliers", c.displacement_outliers},
        {"direction_outliers", c.direction_outliers},
        {"black_or_saturated", c.black_or_saturated},
        {"order_contradictions", c.order_contradictions},
        {"refine_failures", c.refine_failures},
        {"not_flat", c.not_flat},
        {"out_of_capacity", c.out_of_capacity},
        {"accepted", c.accepted},
        {"pixel_pairs", c.pairs_written}}},
  };
}

Result<void> writeCalibrationFolder(const std::string& dir, const ph::OnlineCalibrator& cal,
                                    std::span<const ph::ExposureRecord> exposures, int width,
                                    int height, const json& extra) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) {
    return usageError(fmt::format("{}: cannot create directory: {}", dir, ec.message()));
  }
  const std::filesystem::path d(dir);
  const ph::CalibrationModel& m = cal.model();
  if (auto r = io::writePcalib((d / "pcalib.txt").string(), m.response.pcalib()); !r) {
    return r;
  }
  const ImageF32 v = ph::vignetteImage(m.vignette, width, height);
  if (auto r = io::writeVignette((d / "vignette.png").string(), v.view()); !r) {
    return r;
  }
  const auto rec = exposures;
  const std::vector<double> est = estimatedExposuresMs(rec);
  std::string text = "# id t_s exposure_ms_estimated exposure_ms_metadata\n";
  for (std::size_t i = 0; i < rec.size(); ++i) {
    text += fmt::format("{} {:.9f} {:.6f} {}\n", rec[i].sequence, rec[i].t_s, est[i],
                        rec[i].exposure_ms_metadata > 0
                            ? fmt::format("{:.6f}", rec[i].exposure_ms_metadata)
                            : std::string("nan"));
  }
  if (auto r = io::writeFileAtomic((d / "exposures.txt").string(), text); !r) {
    return r;
  }
  json j = calibrationJson(cal, width, height);
  if (!extra.is_null()) {
    j.update(extra);
  }
  return io::writeFileAtomic((d / "calibration.json").string(), j.dump(2) + "\n");
}

Result<std::optional<ph::CalibrationModel>> readSavedCalibration(const std::string& dir, int width,
                                                                 int height) {
  const std::filesystem::path d(dir);
  const std::string json_path = (d / "calibration.json").string();
  std::error_code ec;
  if (!std::filesystem::exists(json_path, ec)) {
    return std::optional<ph::CalibrationModel>{};
  }
  std::ifstream in(json_path);
  std::stringstream ss;
  ss << in.rdbuf();
  const json j = json::parse(ss.str(), nullptr, false);
  if (j.is_discarded() || !j.is_object()) {
    return inputError(json_path + ": not valid JSON");
  }
  if (!j.value("validated", false)) {
    spdlog::info("calibration: {} was not validated; starting from nothing", json_path);
    return std::optional<ph::CalibrationModel>{};
  }
  if (j.value("width", 0) != width || j.value("height", 0) != height) {
    spdlog::warn("calibration: {} is for {}x{} frames, these are {}x{}; starting from nothing",
                 json_path, j.value("width", 0), j.value("height", 0), width, height);
    return std::optional<ph::CalibrationModel>{};
  }
  auto g = io::readPcalib((d / "pcalib.txt").string());
  if (!g) {
    return tl::unexpected(g.error());
  }
  auto response = ph::Response::fromInverse(*g, (d / "pcalib.txt").string());
  if (!response) {
    return tl::unexpected(response.error());
  }
  ph::CalibrationModel m;
  m.response = std::move(*response);
  const json& v = j["vignette"];
  if (!v.is_object() || !v.contains("v1") || !v["v1"].is_number() || !v["v2"].is_number() ||
      !v["v3"].is_number()) {
    return inputError(json_path + ": 'vignette' lacks numeric v1, v2, v3");
  }
  m.vignette = {v["v1"].get<double>(), v["v2"].get<double>(), v["v3"].get<double>()};
  if (v.contains("observed_radius") && v["observed_radius"].is_number() &&
      v["observed_radius"].get<double>() > 0.0 && v["observed_radius"].get<double>() <= 1.0) {
    m.observed_radius = v["observed_radius"].get<double>();
  }
  if (v.contains("terms") && v["terms"].is_number_integer() &&
      (v["terms"].get<int>() == 3 || (v["terms"].get<int>() == 2 && m.vignette.v3 == 0.0))) {
    m.vignette_terms = v["terms"].get<int>();
  }
  if (!m.vignette.physical()) {
    return inputError(json_path +
                      ": the saved vignette is not physical (positive, non-increasing)");
  }
  const std::string model = j.contains("response") ? j["response"].value("model", "") : "";
  m.model = model == "emor" ? ph::ResponseModelKind::Emor : ph::ResponseModelKind::Quadratic;
  if (j.contains("response") && j["response"].is_object()) {
    const json& seen = j["response"].value("observed_levels", json());
    if (seen.is_array() && seen.size() == 2 && seen[0].is_number_integer() &&
        seen[1].is_number_integer() && seen[0].get<int>() >= 0 &&
        seen[0].get<int>() <= seen[1].get<int>() && seen[1].get<int>() <= 255) {
      m.observed_min_level = seen[0].get<int>();
      m.observed_max_level = seen[1].get<int>();
    }
  }
  m.has_estimate = true;
  return std::optional<ph::CalibrationModel>{std::move(m)};
}

namespace {

// One plot panel: data coordinates [x0, x1] x [y0, y1] mapped into a box.
struct Panel {
  double left, top, width, height;
  double x0, x1, y0, y1;
  [[nodiscard]] double px(double x) const { return left + (x - x0) / (x1 - x0) * width; }
  [[nodiscard]] double py(double y) const { return top + height - (y - y0) / (y1 - y0) * height; }
};

std::string polyline(const Panel& p, std::span<const double> xs, std::span<const double> ys,
                     const char* id, const char* color, const char* dash = "") {
  std::string pts;
  for (std::size_t i = 0; i < xs.size(); ++i) {
    if (!std::isfinite(ys[i])) {
      continue;
    }
    pts += fmt::format("{:.1f},{:.1f} ", p.px(xs[i]), p.py(std::clamp(ys[i], p.y0, p.y1)));
  }
  return fmt::format(
      "<polyline id=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"1.5\" "
      "stroke-dasharray=\"{}\" points=\"{}\"/>\n",
      id, color, dash, pts);
}

std::string frame(const Panel& p, const std::string& title, const std::string& xlabel,
                  const std::string& ylabel) {
  std::string s = fmt::format(
      "<rect x=\"{:.0f}\" y=\"{:.0f}\" width=\"{:.0f}\" height=\"{:.0f}\" fill=\"none\" "
      "stroke=\"#444\"/>\n",
      p.left, p.top, p.width, p.height);
  s += fmt::format("<text x=\"{:.0f}\" y=\"{:.0f}\" font-size=\"14\">{}</text>\n", p.left,
                   p.top - 8, title);
  s += fmt::format(
      "<text x=\"{:.0f}\" y=\"{:.0f}\" font-size=\"11\" text-anchor=\"middle\">{}</text>\n",
      p.left + p.width / 2, p.top + p.height + 28, xlabel);
  s += fmt::format("<text x=\"{:.0f}\" y=\"{:.0f}\" font-size=\"11\">{}</text>\n", p.left + 4,
                   p.top + 14, ylabel);
  for (int i = 0; i <= 4; ++i) {
    const double x = p.x0 + (p.x1 - p.x0) * i / 4.0;
    const double y = p.y0 + (p.y1 - p.y0) * i / 4.0;
    s += fmt::format(
        "<text x=\"{:.0f}\" y=\"{:.0f}\" font-size=\"10\" text-anchor=\"middle\">{:.3g}</text>\n",
        p.px(x), p.top + p.height + 13, x);
    s += fmt::format(
        "<text x=\"{:.0f}\" y=\"{:.0f}\" font-size=\"10\" text-anchor=\"end\">{:.3g}</text>\n",
        p.left - 4, p.py(y) + 3, y);
  }
  return s;
}

std::string legend(double x, double y, const char* color, const char* dash, const char* label) {
  return fmt::format(
      "<line x1=\"{:.0f}\" y1=\"{:.0f}\" x2=\"{:.0f}\" y2=\"{:.0f}\" stroke=\"{}\" "
      "stroke-width=\"1.5\" stroke-dasharray=\"{}\"/><text x=\"{:.0f}\" y=\"{:.0f}\" "
      "font-size=\"11\">{}</text>\n",
      x, y, x + 24, y, color, dash, x + 30, y + 4, label);
}

}  // namespace

std::string renderCalibrationReport(const ph::OnlineCalibrator& cal,
                                    std::span<const ph::ExposureRecord> exposures, int width,
                                    int height, const eval::PhotometricFolder* truth) {
  const ph::CalibrationModel& m = cal.model();
  const ph::CalibratorStats& st = cal.stats();
  constexpr const char* kEst = "#c0392b";
  constexpr const char* kTruth = "#2c3e50";
  std::string s =
      "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"1000\" height=\"760\" "
      "font-family=\"sans-serif\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  s += fmt::format(
      "<text x=\"20\" y=\"24\" font-size=\"16\">lumaslam calibration: {}, {} model, {} frames, "
      "validation error median {:.2f} % ({} pairs){}</text>\n",
      ph::toString(cal.state()), modelName(m.model), st.frames,
      100.0 * std::max(0.0, st.median_validation_error), st.validation_pairs,
      st.exposure_estimated ? ", exposure ratios estimated" : "");

  // Response.
  const Panel pr{70, 60, 380, 280, 0, 255, 0, 1};
  s += frame(pr, "inverse response g(M)", "pixel value M", "g (normalised)");
  if (m.observed_min_level >= 0) {
    // Grey: levels no sample of the fit covered, where g is the model's extrapolation.
    const auto shade = [&](double x0, double x1) {
      if (x1 > x0) {
        s += fmt::format(
            "<rect class=\"unobserved\" x=\"{:.1f}\" y=\"{:.0f}\" width=\"{:.1f}\" "
            "height=\"{:.0f}\" fill=\"#e5e5e5\"/>\n",
            pr.px(x0), pr.top, pr.px(x1) - pr.px(x0), pr.height);
      }
    };
    shade(0, m.observed_min_level);
    shade(m.observed_max_level, 255);
    s += fmt::format(
        "<text x=\"{:.0f}\" y=\"{:.0f}\" font-size=\"10\" text-anchor=\"end\">observed "
        "{}-{}; grey: extrapolated</text>\n",
        pr.left + pr.width - 4, pr.top + pr.height - 6, m.observed_min_level, m.observed_max_level);
  }
  std::vector<double> xs(256);
  std::vector<double> ys(256);
  for (int i = 0; i < 256; ++i) {
    xs[static_cast<std::size_t>(i)] = i;
    ys[static_cast<std::size_t>(i)] = m.response.inverseTable()[static_cast<std::size_t>(i)];
  }
  if (truth != nullptr && truth->response) {
    std::vector<double> yt(256);
    const auto& g = *truth->response;
    for (std::size_t i = 0; i < 256; ++i) {
      yt[i] = (g[i] - g[0]) / (g[255] - g[0]);
    }
    s += polyline(pr, xs, yt, "response_truth", kTruth, "5,3");
  }
  s += polyline(pr, xs, ys, "response", kEst);
  s += legend(pr.left + 12, pr.top + 30, kEst, "", "estimate");
  if (truth != nullptr) {
    s += legend(pr.left + 12, pr.top + 48, kTruth, "5,3", "truth");
  }

  // Vignette radial profile.
  const Panel pv{560, 60, 380, 280, 0, 1, 0, 1.05};
  s += frame(pv, "vignette V(R)", "normalised radius R (1 = corner)", "V");
  if (m.observed_radius > 0.0 && m.observed_radius < 1.0) {
    // Grey: radii beyond what 99 % of the fit's samples reached (extrapolated).
    s += fmt::format(
        "<rect class=\"unobserved\" x=\"{:.1f}\" y=\"{:.0f}\" width=\"{:.1f}\" "
        "height=\"{:.0f}\" fill=\"#e5e5e5\"/>\n",
        pv.px(m.observed_radius), pv.top, pv.px(1.0) - pv.px(m.observed_radius), pv.height);
    s += fmt::format(
        "<text x=\"{:.0f}\" y=\"{:.0f}\" font-size=\"10\" text-anchor=\"end\">observed "
        "R &lt;= {:.2f}; grey: extrapolated</text>\n",
        pv.left + pv.width - 4, pv.top + pv.height - 6, m.observed_radius);
  }
  constexpr int kBins = 40;
  std::vector<double> rs(kBins);
  std::vector<double> vs(kBins);
  for (int i = 0; i < kBins; ++i) {
    rs[static_cast<std::size_t>(i)] = (i + 0.5) / kBins;
    vs[static_cast<std::size_t>(i)] = m.vignette(rs[static_cast<std::size_t>(i)]);
  }
  if (truth != nullptr && truth->vignette && truth->vignette->width() == width &&
      truth->vignette->height() == height) {
    const ph::RadiusMap radius(width, height);
    std::vector<double> sum(kBins, 0.0);
    std::vector<double> cnt(kBins, 0.0);
    for (int y = 0; y < height; y += 2) {
      for (int x = 0; x < width; x += 2) {
        const int b = std::min(kBins - 1, static_cast<int>(radius(x, y) * kBins));
        sum[static_cast<std::size_t>(b)] += static_cast<double>((*truth->vignette)(x, y));
        cnt[static_cast<std::size_t>(b)] += 1.0;
      }
    }
    std::vector<double> vt(kBins);
    for (std::size_t b = 0; b < vt.size(); ++b) {
      vt[b] = cnt[b] > 0 ? sum[b] / cnt[b] : std::nan("");
    }
    s += polyline(pv, rs, vt, "vignette_truth", kTruth, "5,3");
  }
  s += polyline(pv, rs, vs, "vignette", kEst);

  // Exposure trace.
  const auto rec = exposures;
  const std::vector<double> est = estimatedExposuresMs(rec);
  double lo = 1e300;
  double hi = 0.0;
  std::vector<double> fi(rec.size());
  std::vector<double> meta(rec.size());
  for (std::size_t i = 0; i < rec.size(); ++i) {
    fi[i] = static_cast<double>(i);
    meta[i] = rec[i].exposure_ms_metadata > 0 ? rec[i].exposure_ms_metadata : std::nan("");
    for (const double e : {est[i], meta[i]}) {
      if (std::isfinite(e)) {
        lo = std::min(lo, e);
        hi = std::max(hi, e);
      }
    }
  }
  if (!(hi > lo)) {
    lo = 0.0;
    hi = 1.0;
  }
  const Panel pe{70,        430,      560,
                 270,       0,        std::max(1.0, static_cast<double>(rec.size()) - 1),
                 lo * 0.95, hi * 1.05};
  s += frame(pe, "exposure per frame", "frame", "exposure [ms]");
  s += polyline(pe, fi, meta, "exposure_metadata", kTruth, "5,3");
  s += polyline(pe, fi, est, "exposure", kEst);
  s += legend(pe.left + 12, pe.top + 30, kEst, "", "estimated (chained ratios)");
  s += legend(pe.left + 12, pe.top + 48, kTruth, "5,3", "metadata");

  // Vignette image (estimate), small, embedded as PNG.
  const int tw = 300;
  const int th = std::max(1, height * tw / std::max(1, width));
  cv::Mat img(th, tw, CV_8U);
  const ph::RadiusMap radius(tw, th);
  for (int y = 0; y < th; ++y) {
    for (int x = 0; x < tw; ++x) {
      img.at<std::uint8_t>(y, x) =
          static_cast<std::uint8_t>(std::clamp(m.vignette(radius(x, y)) * 255.0, 0.0, 255.0));
    }
  }
  std::vector<unsigned char> png;
  cv::imencode(".png", img, png);
  s += fmt::format("<text x=\"670\" y=\"422\" font-size=\"14\">vignette (estimate)</text>\n");
  s += fmt::format(
      "<image id=\"vignette_image\" x=\"670\" y=\"430\" width=\"{}\" height=\"{}\" "
      "href=\"data:image/png;base64,{}\"/>\n",
      tw, th, base64(png));
  s += "</svg>\n";
  return s;
}

}  // namespace lumaslam::app
