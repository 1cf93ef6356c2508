#include "app/eval_command.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "eval/inputs.h"
#include "eval/report.h"
#include "eval/svg_plot.h"
#include "io/atomic_file.h"

namespace lumaslam::app {
namespace {

using nlohmann::json;

json optionalJson(const std::optional<double>& v) {
  return v ? json(*v) : json(nullptr);
}

json trajectoryJson(const eval::LoadedTrajectory& t) {
  return {{"path", t.path},
          {"file", t.file},
          {"format", eval::toString(t.format)},
          {"source", eval::toString(t.source)},
          {"times_file", t.times_file.empty() ? json(nullptr) : json(t.times_file)},
          {"poses", t.poses.size()}};
}

json reportJson(const eval::EvalReport& r, const eval::LoadedTrajectory& gt,
                const eval::LoadedTrajectory& est) {
  json unavailable = json::object();
  const Sim3d& T = r.ate.T_gt_est;
  const Eigen::Quaterniond& q = T.unitQuaternion();
  const eval::ErrorStats& a = r.ate.stats;
  json j = {
      {"lumaslam_version", LUMASLAM_VERSION},
      {"gt", trajectoryJson(gt)},
      {"est", trajectoryJson(est)},
      {"max_dt_s", r.options.max_dt_s},
      {"pairs", r.pairs.size()},
      {"tracked_fraction", r.tracked.associated},
      {"tracked",
       {{"associated", r.tracked.associated},
        {"in_gt_range", r.tracked.in_gt_range},
        {"est_in_gt_range", r.tracked.est_in_gt_range},
        {"gt_poses", r.gt_poses},
        {"est_poses", r.est_poses}}},
      {"alignment", eval::toString(r.ate.align)},
      {"T_gt_est",
       {{"scale", T.scale()},
        {"rotation_xyzw", {q.x(), q.y(), q.z(), q.w()}},
        {"translation", {T.translation().x(), T.translation().y(), T.translation().z()}}}},
      {"ate",
       {{"rmse", a.rmse},
        {"mean", a.mean},
        {"median", a.median},
        {"min", a.min},
        {"max", a.max},
        {"std", a.std},
        {"gt_path_length", r.ate.gt_path_length},
        {"rmse_rel_path_pct", optionalJson(r.ate.rmse_rel_path_pct)}}},
  };
  if (!r.ate.rmse_rel_path_pct) {
    unavailable["ate.rmse_rel_path_pct"] = "the associated ground truth does not move";
  }
  if (r.rpe) {
    const eval::RpeResult& p = *r.rpe;
    j["rpe"] = {{"delta", p.options.delta},
                {"unit", eval::toString(p.options.unit)},
                {"scale", p.options.est_scale},
                {"pairs", p.trans.count},
                {"candidate_pairs", p.candidate_pairs},
                {"gt_max_time_difference_s", p.gt_max_time_difference_s},
                {"trans_rmse", p.trans.rmse},
                {"trans_mean", p.trans.mean},
                {"trans_median", p.trans.median},
                {"trans_max", p.trans.max},
                {"rot_rmse_deg", p.rot_deg.rmse},
                {"rot_mean_deg", p.rot_deg.mean},
                {"rot_median_deg", p.rot_deg.median},
                {"rot_max_deg", p.rot_deg.max}};
  } else {
    j["rpe"] = nullptr;
    unavailable["rpe"] = r.rpe_unavailable;
  }
  if (r.monovo) {
    const eval::MonoVoResult& m = *r.monovo;
    j["monovo"] = {{"segment_s", m.segment_s},
                   {"start_pairs", m.start_pairs},
                   {"end_pairs", m.end_pairs},
                   {"e_align", m.e_align},
                   {"e_t", m.e_t},
                   {"e_r_deg", m.e_r_deg},
                   {"e_s", m.e_s},
                   {"drift_scale", m.T_drift.scale()},
                   {"rmse_start", m.rmse_start},
                   {"rmse_end", m.rmse_end}};
  } else {
    j["monovo"] = nullptr;
    unavailable["monovo"] = r.monovo_unavailable;
  }
  if (r.photometric) {
    const eval::PhotometricReport& p = *r.photometric;
    json ph = json::object();
    ph["response_rmse_pct"] = p.response ? json(p.response->rmse_pct) : json(nullptr);
    ph["response_rmse_affine_pct"] = p.response ? json(p.response->rmse_affine_pct) : json(nullptr);
    const bool seen = p.response && p.response->observed_lo >= 0;
    ph["response_rmse_observed_pct"] = seen ? json(p.response->rmse_observed_pct) : json(nullptr);
    ph["response_observed_levels"] =
        seen ? json::array({p.response->observed_lo, p.response->observed_hi}) : json(nullptr);
    ph["vignette_rmse_pct"] = optionalJson(p.vignette_rmse_pct);
    ph["vignette_rmse_observed_pct"] = optionalJson(p.vignette_rmse_observed_pct);
    ph["vignette_observed_radius"] =
        p.vignette_rmse_observed_pct ? json(p.vignette_observed_radius) : json(nullptr);
    ph["exposure_ratio_rmse_pct"] = p.exposure ? json(p.exposure->rmse_pct) : json(nullptr);
    ph["exposure_ratio_max_pct"] = p.exposure ? json(p.exposure->max_pct) : json(nullptr);
    ph["exposure_scale"] = p.exposure ? json(p.exposure->scale) : json(nullptr);
    ph["exposure_pairs"] = p.exposure ? json(p.exposure->count) : json(nullptr);
    j["photometric"] = ph;
    if (!p.response) {
      unavailable["photometric.response"] = p.response_unavailable;
    }
    if (!p.vignette_rmse_pct) {
      unavailable["photometric.vignette"] = p.vignette_unavailable;
    }
    if (!p.exposure) {
      unavailable["photometric.exposure"] = p.exposure_unavailable;
    }
  } else {
    j["photometric"] = nullptr;
    unavailable["photometric"] = "no --calib given";
  }
  j["unavailable"] = unavailable;
  return j;
}

}  // namespace

int evalCommand(const EvalCommandOptions& options) {
  eval::EvalOptions eo;
  const auto align = eval::parseAlignMode(options.align);
  if (!align) {
    return fail(Error{ErrorKind::Usage, "--align " + options.align + ": use se3, sim3 or none"});
  }
  eo.align = *align;
  const auto unit = eval::parseRpeUnit(options.rpe_unit);
  if (!unit) {
    return fail(Error{ErrorKind::Usage, "--rpe-unit " + options.rpe_unit + ": use s, m or frames"});
  }
  eo.rpe.unit = *unit;
  eo.rpe.delta = options.rpe_delta;
  eo.monovo.segment_s = options.segment_s;

  auto gt = eval::loadTrajectory(options.gt_path, options.gt_times);
  if (!gt) {
    return fail(gt.error());
  }
  auto est = eval::loadTrajectory(options.est_path, options.est_times);
  if (!est) {
    return fail(est.error());
  }
  spdlog::info("ground truth {}: {}", gt->file, gt->description());
  spdlog::info("estimate {}: {}", est->file, est->description());
  if (!options.calib_dir.empty() && gt->source != eval::TrajectorySource::TumMonoVoFolder) {
    return fail(Error{ErrorKind::Usage,
                      "--calib " + options.calib_dir +
                          ": photometric metrics need --gt to be a TUM monoVO / sim folder "
                          "(pcalib.txt, vignette.png, times.txt), not " +
                          gt->file});
  }
  eo.max_dt_s = options.max_dt_s.value_or(eval::defaultMaxDtSeconds(*gt));

  auto report = eval::evaluateTrajectories(gt->poses, est->poses, eo);
  if (!report) {
    return fail(Error{report.error().kind,
                      fmt::format("{} vs {}: {}", est->file, gt->file, report.error().message)});
  }
  if (!options.calib_dir.empty()) {
    auto truth = eval::loadPhotometricTruth(options.gt_path);
    if (!truth) {
      return fail(truth.error());
    }
    auto calib = eval::loadPhotometricEstimate(options.calib_dir);
    if (!calib) {
      return fail(calib.error());
    }
    auto ph = eval::evaluatePhotometric(*calib, *truth,
                                        static_cast<std::int64_t>(std::llround(eo.max_dt_s * 1e9)));
    if (!ph) {
      return fail(ph.error());
    }
    report->photometric = std::move(*ph);
  }

  if (!options.json_path.empty()) {
    const json j = reportJson(*report, *gt, *est);
    if (auto r = io::writeFileAtomic(options.json_path, j.dump(2) + "\n"); !r) {
      return fail(r.error());
    }
  }
  if (!options.plot_path.empty()) {
    const std::string svg =
        eval::renderSvgPlot(gt->poses, est->poses, report->pairs, report->ate,
                            fmt::format("{} vs {} ({} pairs, ATE rmse {:.4g} m)",
                                        std::filesystem::path(est->file).filename().string(),
                                        std::filesystem::path(gt->file).filename().string(),
                                        report->pairs.size(), report->ate.stats.rmse));
    if (auto r = io::writeFileAtomic(options.plot_path, svg); !r) {
      return fail(r.error());
    }
  }
  const std::string table = eval::formatTable(*report, *gt, *est);
  std::fwrite(table.data(), 1, table.size(), stdout);
  std::fflush(stdout);
  return 0;
}

Subcommand addEvalCommand(CLI::App& app) {
  // Parsed values live as long as the returned closure (main() keeps it until exit).
  struct Parsed {
    EvalCommandOptions opts;
    double max_dt_s = -1.0;
  };
  auto parsed = std::make_shared<Parsed>();
  CLI::App* cmd = app.add_subcommand(
      "eval", "Trajectory and photometric-calibration errors of an estimate against the truth");
  cmd->add_option("--gt", parsed->opts.gt_path,
                  "ground truth: TUM monoVO / sim folder (groundtruth.txt), TUM or KITTI file, "
                  "EuRoC state_groundtruth_estimate0/data.csv (or its folder)")
      ->required();
  cmd->add_option("--gt-times", parsed->opts.gt_times, "times file of KITTI ground-truth poses");
  cmd->add_option("--est", parsed->opts.est_path, "estimate: TUM or KITTI file")->required();
  cmd->add_option("--est-times", parsed->opts.est_times, "times file of KITTI estimate poses");
  cmd->add_option("--json", parsed->opts.json_path, "write every metric as JSON (docs/EVAL.md)");
  cmd->add_option("--plot", parsed->opts.plot_path,
                  "write an SVG plot: top view after alignment and ATE over time");
  cmd->add_option("--align", parsed->opts.align, "alignment before the ATE")
      ->check(CLI::IsMember({"se3", "sim3", "none"}))
      ->capture_default_str();
  cmd->add_option("--max-dt", parsed->max_dt_s,
                  "association tolerance in seconds (default 0.001 for a monoVO/sim folder, "
                  "else 0.02)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--rpe-delta", parsed->opts.rpe_delta, "RPE pose distance, in --rpe-unit")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--rpe-unit", parsed->opts.rpe_unit,
                  "RPE delta unit: s (seconds), m (metres travelled), frames")
      ->check(CLI::IsMember({"s", "m", "frames"}))
      ->capture_default_str();
  cmd->add_option("--segment", parsed->opts.segment_s,
                  "TUM monoVO start/end segment length in seconds (capped to 1/4 of the GT)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--calib", parsed->opts.calib_dir,
                  "estimated photometric calibration folder (pcalib.txt, vignette.png, "
                  "exposures.txt); needs --gt to be a monoVO/sim folder");
  return {cmd, [parsed] {
            EvalCommandOptions opts = parsed->opts;
            if (parsed->max_dt_s > 0.0) {
              opts.max_dt_s = parsed->max_dt_s;
            }
            return evalCommand(opts);
          }};
}

}  // namespace lumaslam::app
