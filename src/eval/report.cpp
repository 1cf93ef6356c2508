#include "eval/report.h"

#include <cmath>
#include <numbers>
#include <utility>

#include <fmt/format.h>

namespace lumaslam::eval {

double defaultMaxDtSeconds(const LoadedTrajectory& gt) {
  return gt.source == TrajectorySource::TumMonoVoFolder ? 0.001 : 0.02;
}

Result<EvalReport> evaluateTrajectories(const io::Trajectory& gt, const io::Trajectory& est,
                                        const EvalOptions& options) {
  if (!(options.max_dt_s > 0.0) || !std::isfinite(options.max_dt_s)) {
    return usageError(
        fmt::format("--max-dt must be a positive number of seconds, got {}", options.max_dt_s));
  }
  EvalReport r;
  r.options = options;
  r.gt_poses = gt.size();
  r.est_poses = est.size();
  const auto max_dt_ns = static_cast<std::int64_t>(std::llround(options.max_dt_s * 1e9));
  r.pairs = associate(gt, est, max_dt_ns);
  if (r.pairs.empty()) {
    return inputError(fmt::format(
        "no estimate pose is within {} s of a ground-truth pose (GT {:.6f}..{:.6f} s, estimate "
        "{:.6f}..{:.6f} s): wrong files, another clock, or KITTI poses without the times file?",
        options.max_dt_s, static_cast<double>(gt.front().t_ns) * 1e-9,
        static_cast<double>(gt.back().t_ns) * 1e-9, static_cast<double>(est.front().t_ns) * 1e-9,
        static_cast<double>(est.back().t_ns) * 1e-9));
  }
  r.tracked = trackedFraction(gt, est, r.pairs.size());
  auto ate = computeAte(gt, est, r.pairs, options.align);
  if (!ate) {
    return tl::unexpected(ate.error());
  }
  r.ate = std::move(*ate);

  RpeOptions rpe_options = options.rpe;
  rpe_options.est_scale = options.align == AlignMode::Sim3 ? r.ate.T_gt_est.scale() : 1.0;
  r.options.rpe = rpe_options;
  if (auto rpe = computeRpe(gt, est, rpe_options)) {
    r.rpe = *rpe;
  } else if (rpe.error().kind == ErrorKind::Usage) {
    return tl::unexpected(rpe.error());
  } else {
    r.rpe_unavailable = rpe.error().message;
  }
  if (auto mv = computeMonoVoDrift(gt, est, r.pairs, options.monovo)) {
    r.monovo = *mv;
  } else if (mv.error().kind == ErrorKind::Usage) {
    return tl::unexpected(mv.error());
  } else {
    r.monovo_unavailable = mv.error().message;
  }
  return r;
}

Result<PhotometricReport> evaluatePhotometric(const PhotometricFolder& est,
                                              const PhotometricFolder& truth,
                                              std::int64_t max_dt_ns) {
  PhotometricReport r;
  if (est.response && truth.response) {
    // A range of one level says nothing about the curve's shape: scored as no range.
    const bool range = est.observed_lo >= 0 && est.observed_hi > est.observed_lo;
    auto e = responseErrors(*est.response, *truth.response, range ? est.observed_lo : -1,
                            range ? est.observed_hi : -1);
    if (!e) {
      return inputError(
          fmt::format("{} vs {}: {}", est.response_file, truth.response_file, e.error().message));
    }
    r.response = *e;
  } else {
    r.response_unavailable =
        est.response ? "no pcalib.txt in " + truth.dir : "no pcalib.txt in " + est.dir;
  }
  if (est.vignette && truth.vignette) {
    auto v = vignetteRmsePct(est.vignette->view(), truth.vignette->view());
    if (!v) {
      return inputError(
          fmt::format("{} vs {}: {}", est.vignette_file, truth.vignette_file, v.error().message));
    }
    r.vignette_rmse_pct = *v;
    if (est.observed_radius > 0.0) {
      auto w =
          vignetteRmseWithinPct(est.vignette->view(), truth.vignette->view(), est.observed_radius);
      if (!w) {
        return inputError(
            fmt::format("{} vs {}: {}", est.vignette_file, truth.vignette_file, w.error().message));
      }
      r.vignette_rmse_observed_pct = *w;
      r.vignette_observed_radius = est.observed_radius;
    }
  } else {
    r.vignette_unavailable =
        est.vignette ? "no vignette.png in " + truth.dir : "no vignette.png in " + est.dir;
  }
  if (est.exposures && truth.exposures) {
    const auto pairs = associateStamps(truth.exposures->t_ns, est.exposures->t_ns, max_dt_ns);
    if (pairs.empty()) {
      r.exposure_unavailable =
          fmt::format("no stamp of {} is within {} s of one in {}", est.exposures->file,
                      static_cast<double>(max_dt_ns) * 1e-9, truth.exposures->file);
    } else {
      std::vector<double> e_est;
      std::vector<double> e_true;
      for (const IndexPair& p : pairs) {
        e_est.push_back(est.exposures->exposure_ms[p.est]);
        e_true.push_back(truth.exposures->exposure_ms[p.gt]);
      }
      auto e = exposureErrors(e_est, e_true);
      if (!e) {
        return inputError(fmt::format("{} vs {}: {}", est.exposures->file, truth.exposures->file,
                                      e.error().message));
      }
      r.exposure = *e;
    }
  } else {
    r.exposure_unavailable = est.exposures ? "no exposures (times.txt, 3 columns) in " + truth.dir
                                           : "no exposures.txt in " + est.dir;
  }
  return r;
}

namespace {

class Table {
 public:
  void row(std::string key, std::string value) {
    rows_.emplace_back(std::move(key), std::move(value));
  }
  void section(std::string title) { rows_.emplace_back(std::move(title), std::string()); }
  [[nodiscard]] std::string str() const {
    std::size_t width = 0;
    for (const auto& [k, v] : rows_) {
      if (!v.empty()) {
        width = std::max(width, k.size());
      }
    }
    std::string out;
    for (const auto& [k, v] : rows_) {
      if (v.empty()) {
        out += k + "\n";
      } else {
        out += fmt::format("  {:<{}}  {}\n", k, width, v);
      }
    }
    return out;
  }

 private:
  std::vector<std::pair<std::string, std::string>> rows_;
};

std::string num(double v) {
  return fmt::format("{:.6g}", v);
}

}  // namespace

std::string formatTable(const EvalReport& report, const LoadedTrajectory& gt,
                        const LoadedTrajectory& est) {
  Table t;
  t.section("inputs");
  t.row("ground truth", gt.file + " (" + gt.description() + ")");
  t.row("estimate", est.file + " (" + est.description() + ")");
  t.row("pairs",
        fmt::format("{} (|dt| < {} s)", report.pairs.size(), num(report.options.max_dt_s)));
  t.row("tracked fraction", fmt::format("{:.4f} associated, {:.4f} in GT time range",
                                        report.tracked.associated, report.tracked.in_gt_range));
  const Sim3d& T = report.ate.T_gt_est;
  t.row("alignment",
        fmt::format("{} (scale {}, rotation {:.4g} deg, |t| {})", toString(report.ate.align),
                    num(T.scale()), T.so3().log().norm() * 180.0 / std::numbers::pi,
                    num(T.translation().norm())));
  const ErrorStats& a = report.ate.stats;
  t.section("ATE [m]");
  t.row("rmse", num(a.rmse));
  t.row("mean", num(a.mean));
  t.row("median", num(a.median));
  t.row("max", num(a.max));
  t.row("std", num(a.std));
  t.row("rmse / GT path", report.ate.rmse_rel_path_pct
                              ? fmt::format("{:.4g} % of {} m", *report.ate.rmse_rel_path_pct,
                                            num(report.ate.gt_path_length))
                              : std::string("n/a (the GT does not move)"));
  if (report.rpe) {
    const RpeResult& r = *report.rpe;
    t.section(fmt::format("RPE over {} {} ({} pairs{})", num(r.options.delta),
                          toString(r.options.unit), r.trans.count,
                          r.options.est_scale != 1.0
                              ? ", estimate scaled by " + num(r.options.est_scale)
                              : std::string()));
    t.row("trans rmse / mean / max [m]",
          fmt::format("{} / {} / {}", num(r.trans.rmse), num(r.trans.mean), num(r.trans.max)));
    t.row("rot rmse / mean / max [deg]", fmt::format("{} / {} / {}", num(r.rot_deg.rmse),
                                                     num(r.rot_deg.mean), num(r.rot_deg.max)));
  } else {
    t.section("RPE");
    t.row("n/a", report.rpe_unavailable);
  }
  if (report.monovo) {
    const MonoVoResult& m = *report.monovo;
    t.section(fmt::format("TUM monoVO drift (segments of {} s: {} + {} poses)", num(m.segment_s),
                          m.start_pairs, m.end_pairs));
    t.row("e_align [m]", num(m.e_align));
    t.row("e_t [m]", num(m.e_t));
    t.row("e_r [deg]", num(m.e_r_deg));
    t.row("e_s", num(m.e_s));
  } else {
    t.section("TUM monoVO drift");
    t.row("n/a", report.monovo_unavailable);
  }
  if (report.photometric) {
    const PhotometricReport& p = *report.photometric;
    t.section("photometric calibration");
    t.row("response rmse [% of range]",
          p.response ? fmt::format("{:.4g} (affine-normalised {:.4g})", p.response->rmse_pct,
                                   p.response->rmse_affine_pct)
                     : "n/a: " + p.response_unavailable);
    if (p.response && p.response->observed_lo >= 0) {
      t.row("  on the observed levels [%]",
            fmt::format("{:.4g} (levels {}-{}, best scale)", p.response->rmse_observed_pct,
                        p.response->observed_lo, p.response->observed_hi));
    }
    t.row("vignette rmse [%]", p.vignette_rmse_pct ? fmt::format("{:.4g}", *p.vignette_rmse_pct)
                                                   : "n/a: " + p.vignette_unavailable);
    if (p.vignette_rmse_observed_pct) {
      t.row("  within the observed radius [%]",
            fmt::format("{:.4g} (R <= {:.2f})", *p.vignette_rmse_observed_pct,
                        p.vignette_observed_radius));
    }
    t.row("exposure ratio rmse [%]",
          p.exposure ? fmt::format("{:.4g} (max {:.4g}, {} frames, scale {})", p.exposure->rmse_pct,
                                   p.exposure->max_pct, p.exposure->count, num(p.exposure->scale))
                     : "n/a: " + p.exposure_unavailable);
  }
  return t.str();
}

}  // namespace lumaslam::eval
