#include "app/calibrate_command.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "app/calibration_files.h"
#include "app/config.h"
#include "app/source_spec.h"
#include "eval/inputs.h"
#include "eval/photometric_metrics.h"
#include "io/atomic_file.h"
#include "io/dataset.h"
#include "pipeline/dataset_player.h"
#include "pipeline/frame_pool.h"
#include "pipeline/frontend_stage.h"
#include "pipeline/inline_calibration.h"
#include "pipeline/photometric_stage.h"
#include "pipeline/runner.h"
#include "pipeline/shutdown.h"

namespace lumaslam::app {
namespace {

using nlohmann::json;
namespace ph = lumaslam::photometric;

struct CalibrateArgs {
  std::string source;
  std::string out;
  std::string config;
  std::string truth;
  std::int64_t max_frames = 0;
  bool ignore_exposure = false;
  bool quiet = false;
};

struct Pass {
  std::unique_ptr<pipeline::InlineCalibration> cal;
  pipeline::RunStats stats;
};

// One synchronous pass over the sequence: rectification off (identity), features tracked on the
// raw frames, every frame offered to the calibrator. `start` (optional) is a model to re-check.
Result<Pass> runPass(io::Dataset& ds, const AppConfig& cfg,
                     const std::optional<ph::InvEmorModel>& basis, const CalibrateArgs& a,
                     const ph::CalibrationModel* start) {
  auto pool = pipeline::FramePool::create({4, ds.width(), ds.height(), 1});
  if (!pool) {
    return tl::unexpected(pool.error());
  }
  pipeline::PhotometricStage photometric;
  if (auto r = photometric.configure({ds.width(), ds.height(), std::nullopt, std::nullopt}); !r) {
    return tl::unexpected(r.error());
  }
  Pass pass;
  pass.cal = std::make_unique<pipeline::InlineCalibration>();
  pipeline::InlineCalibrationConfig icc =
      inlineCalibrationConfig(cfg, ds.width(), ds.height(), true);
  // The files are a camera calibration: a vignette-only estimate (a linear "response" standing
  // in for an unobserved one, to correct a live fixed-exposure stream) is not one.
  icc.calibrator.vignette_before_response = false;
  if (start != nullptr) {
    icc.log_name = "calibration re-check";
  }
  if (auto r = pass.cal->configure(icc, basis, photometric); !r) {
    return tl::unexpected(r.error());
  }
  if (start != nullptr) {
    pass.cal->load(*start);
  }
  pipeline::FrontEndConfig fe;
  fe.width = ds.width();
  fe.height = ds.height();
  fe.build_pyramid = false;
  fe.ignore_exposure = a.ignore_exposure;
  features::TrackerConfig tc;
  tc.orb.max_features = cfg.calibration.max_features;
  tc.max_tracks = cfg.calibration.max_features;
  fe.tracker = tc;
  pipeline::FrontEndStage frontend;
  if (auto r = frontend.configure(fe, pass.cal.get()); !r) {
    return tl::unexpected(r.error());
  }
  pipeline::PlayerConfig pc;
  pc.count = static_cast<std::size_t>(a.max_frames);
  pipeline::DatasetPlayer player(ds, pc);
  std::array<pipeline::Stage*, 2> stages{&photometric, &frontend};
  pipeline::RunnerConfig rc;
  rc.overflow = pipeline::OverflowPolicy::WaitForSpace;
  auto runner = pipeline::Runner::create(**pool, player, stages, rc);
  if (!runner) {
    return tl::unexpected(runner.error());
  }
  auto st = (*runner)->runSync();
  if (!st) {
    return tl::unexpected(st.error());
  }
  pass.stats = std::move(*st);
  return pass;
}

// Errors against the truth folder (response, vignette, exposures matched by time stamp).
json truthErrors(const eval::PhotometricFolder& truth, const ph::OnlineCalibrator& cal,
                 std::span<const ph::ExposureRecord> rec, int width, int height) {
  json j = json::object();
  if (truth.response) {
    const ph::CalibrationModel& m = cal.model();
    const bool seen = m.observed_min_level >= 0 && m.observed_max_level > m.observed_min_level;
    auto e =
        eval::responseErrors(m.response.pcalib(), *truth.response, seen ? m.observed_min_level : -1,
                             seen ? m.observed_max_level : -1);
    if (e) {
      j["response_rmse_pct"] = e->rmse_pct;
      j["response_rmse_affine_pct"] = e->rmse_affine_pct;
      j["response_rmse_observed_pct"] = seen ? json(e->rmse_observed_pct) : json();
    }
  }
  if (truth.vignette) {
    const ImageF32 v = ph::vignetteImage(cal.model().vignette, width, height);
    auto e = eval::vignetteRmsePct(v.view(), truth.vignette->view());
    if (e) {
      j["vignette_rmse_pct"] = *e;
    }
    j["vignette_rmse_observed_pct"] = json();
    if (const double r = cal.model().observed_radius; r > 0.0) {
      if (auto w = eval::vignetteRmseWithinPct(v.view(), truth.vignette->view(), r)) {
        j["vignette_rmse_observed_pct"] = *w;
      }
    }
  }
  if (truth.exposures) {
    std::map<std::int64_t, double> by_time;
    for (std::size_t i = 0; i < truth.exposures->t_ns.size(); ++i) {
      by_time[std::llround(static_cast<double>(truth.exposures->t_ns[i]) * 1e-6)] =
          truth.exposures->exposure_ms[i];  // key: ms
    }
    const std::vector<double> est = estimatedExposuresMs(rec);
    std::vector<double> e_est;
    std::vector<double> e_true;
    for (std::size_t i = 0; i < rec.size(); ++i) {
      const auto it = by_time.find(std::llround(rec[i].t_s * 1e3));
      if (it != by_time.end()) {
        e_est.push_back(est[i]);
        e_true.push_back(it->second);
      }
    }
    if (!e_est.empty()) {
      auto e = eval::exposureErrors(e_est, e_true);
      if (e) {
        j["exposure_rmse_pct"] = e->rmse_pct;
        j["exposure_max_pct"] = e->max_pct;
        j["exposure_frames"] = e->count;
      }
    }
  }
  return j;
}

int runCalibrate(const CalibrateArgs& a) {
  if (auto r = pipeline::shutdown::install(); !r) {
    return fail(r.error());
  }
  auto cfg = loadConfig(a.config);
  if (!cfg) {
    return fail(cfg.error());
  }
  auto spec = parseSourceSpec(a.source);
  if (!spec) {
    return fail(spec.error());
  }
  if (spec->kind != SourceSpec::Kind::Dataset) {
    return fail(Error{ErrorKind::Device,
                      fmt::format("--source {}: only dataset: sources can be calibrated offline "
                                  "(live cameras calibrate inline: lumaslam run --photometric "
                                  "online)",
                                  a.source)});
  }
  auto dataset = io::openDataset(spec->location);
  if (!dataset) {
    return fail(dataset.error());
  }
  io::Dataset& ds = **dataset;
  std::optional<eval::PhotometricFolder> truth;
  if (!a.truth.empty()) {
    auto t = eval::loadPhotometricTruth(a.truth);
    if (!t) {
      return fail(t.error());
    }
    truth = std::move(*t);
  }
  auto basis = responseBasis(*cfg);
  if (!basis) {
    return fail(basis.error());
  }
  const auto t0 = std::chrono::steady_clock::now();
  auto pass1 = runPass(ds, *cfg, *basis, a, nullptr);
  if (!pass1) {
    return fail(pass1.error());
  }
  const double pass1_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const ph::OnlineCalibrator& cal = pass1->cal->calibrator();
  if (pass1->stats.signal != 0) {
    spdlog::warn("stopped by signal {}: nothing written", pass1->stats.signal);
    pipeline::shutdown::uninstall();
    return 130;
  }
  if (!cal.model().has_estimate) {
    pipeline::shutdown::uninstall();
    return fail(Error{
        ErrorKind::Input,
        fmt::format("{}: no calibration could be estimated from {} frames: {}", ds.path(),
                    cal.stats().frames,
                    cal.stats().last_error.empty() ? "too few frame pairs with an exposure change"
                                                   : cal.stats().last_error)});
  }
  // Pass 2: the final model over the whole sequence again — every frame's exposure ratio with
  // the final model (exposures.txt) and a validation on all pairs, not just those before the
  // freeze.
  const ph::CalibrationModel final_model = cal.model();
  auto pass2 = runPass(ds, *cfg, *basis, a, &final_model);
  pipeline::shutdown::uninstall();
  if (!pass2) {
    return fail(pass2.error());
  }
  const ph::OnlineCalibrator& check = pass2->cal->calibrator();
  const double total_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  json extra = {{"source", a.source},
                {"exposure_metadata_used", !a.ignore_exposure},
                {"recheck",
                 {{"state", ph::toString(check.state())},
                  {"pairs", check.stats().validation_pairs},
                  {"median_error", check.stats().median_validation_error},
                  {"reopened", check.stats().reopened}}},
                {"time_s", {{"pass1", pass1_s}, {"total", total_s}}}};
  if (truth) {
    extra["truth"] = a.truth;
    extra["truth_errors"] = truthErrors(*truth, cal, check.exposures(), ds.width(), ds.height());
  }
  if (auto r =
          writeCalibrationFolder(a.out, cal, check.exposures(), ds.width(), ds.height(), extra);
      !r) {
    return fail(r.error());
  }
  const std::string report = (std::filesystem::path(a.out) / "report.svg").string();
  if (auto r = io::writeFileAtomic(
          report, renderCalibrationReport(cal, check.exposures(), ds.width(), ds.height(),
                                          truth ? &*truth : nullptr));
      !r) {
    return fail(r.error());
  }
  const ph::CalibratorStats& s = cal.stats();
  std::printf("calibration: %s after %llu frames (%s model)%s\n", ph::toString(cal.state()),
              static_cast<unsigned long long>(s.frames),
              cal.model().model == ph::ResponseModelKind::Emor ? "EMoR" : "quadratic",
              s.exposure_estimated ? ", exposure ratios estimated (no metadata)" : "");
  if (s.validated_at_frame >= 0) {
    std::printf("  validated at frame %lld\n", static_cast<long long>(s.validated_at_frame));
  }
  // median_validation_error < 0: no pair had metadata to validate against (--ignore-exposure
  // or a source without exposures); say so instead of printing the sentinel as -100 %.
  if (s.median_validation_error < 0.0) {
    std::printf("  exposure-ratio error: not measurable (no exposure metadata to compare with)\n");
  } else {
    std::printf(
        "  exposure-ratio error: median %.3f %% over the last pairs; re-check over the "
        "whole sequence: median %.3f %% (%llu pairs)\n",
        100.0 * s.median_validation_error, 100.0 * check.stats().median_validation_error,
        static_cast<unsigned long long>(check.stats().validation_pairs));
  }
  const ph::CalibrationModel& fitted = cal.model();
  if (fitted.observed_min_level >= 0) {
    std::printf(
        "  response observed on levels %d-%d; outside them it is the model's extrapolation\n",
        fitted.observed_min_level, fitted.observed_max_level);
  }
  if (fitted.observed_radius > 0.0) {
    std::printf("  vignette observed out to R = %.2f (1 = the corners); beyond, extrapolated\n",
                fitted.observed_radius);
  }
  if (fitted.vignette_terms == 2) {
    std::printf("  vignette fitted with 2 terms (v3 = 0): the samples stop short of the corners\n");
  }
  if (truth) {
    const json& e = extra["truth_errors"];
    std::printf("  vs truth: response RMSE %.3f %%, vignette RMSE %.3f %%, exposure RMSE %.3f %%\n",
                e.value("response_rmse_pct", std::nan("")),
                e.value("vignette_rmse_pct", std::nan("")),
                e.value("exposure_rmse_pct", std::nan("")));
    if (e.contains("response_rmse_observed_pct") && e["response_rmse_observed_pct"].is_number()) {
      std::printf("  vs truth on the observed levels (best scale): response RMSE %.3f %%\n",
                  e["response_rmse_observed_pct"].get<double>());
    }
    if (e.contains("vignette_rmse_observed_pct") && e["vignette_rmse_observed_pct"].is_number()) {
      std::printf("  vs truth within the observed radius: vignette RMSE %.3f %%\n",
                  e["vignette_rmse_observed_pct"].get<double>());
    }
  }
  std::printf(
      "  wrote %s (pcalib.txt, vignette.png, exposures.txt, calibration.json, report.svg) "
      "in %.1f s\n",
      a.out.c_str(), total_s);
  if (cal.state() != ph::CalibrationState::Validated) {
    spdlog::warn("calibration not validated: the files hold the best estimate so far");
  }
  return 0;
}

}  // namespace

Subcommand addCalibrateCommand(CLI::App& app) {
  auto args = std::make_shared<CalibrateArgs>();
  CLI::App* c = app.add_subcommand(
      "calibrate", "photometric calibration only (response, vignette, exposures) from a sequence");
  c->add_option("--source", args->source, "dataset:PATH (TUM monoVO folder or EuRoC mav0)")
      ->required();
  c->add_option("--out", args->out,
                "output folder (pcalib.txt, vignette.png, exposures.txt, "
                "calibration.json, report.svg)")
      ->required();
  c->add_option("--config", args->config, "YAML config (the photometric: section applies)");
  c->add_option("--truth", args->truth,
                "a sequence folder with the true pcalib.txt/vignette.png/times.txt: print errors");
  c->add_option("--max-frames", args->max_frames, "use only the first N frames")
      ->check(CLI::NonNegativeNumber);
  c->add_flag("--ignore-exposure", args->ignore_exposure,
              "ignore the exposure metadata (estimate the ratios from the images)");
  c->add_flag("-q,--quiet", args->quiet, "no progress output");
  return {c, [args] { return runCalibrate(*args); }};
}

}  // namespace lumaslam::app
