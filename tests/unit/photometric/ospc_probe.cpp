// Diagnostic driver (not a test): renders a simulated sequence in memory, runs FeatureTracker +
// OnlineCalibrator over it as `lumaslam calibrate` does (pass 1 estimates, pass 2 re-runs with the
// final model for the exposure log) and prints the errors against the simulator's truth, plus
// per-stage diagnostics of the stored samples (their intensity error against the truth, and the
// estimators re-run on truth-corrected samples).
//
// usage: photometric_ospc_probe [preset] [seed] [frames] [width] [noise 0/1] [blur 0/1]
// (environment overrides of the calibrator's options: PROBE_* below; PROBE_PER_SET=1 prints
// every stored response pair with its frames' blur estimate and sample error)
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "eval/photometric_metrics.h"
#include "photometric/online_calibrator.h"
#include "photometric/response.h"
#include "photometric/response_estimation.h"
#include "photometric/vignette.h"
#include "photometric/vignette_estimation.h"
#include "pipeline/exposure_control.h"
#include "sim/simulator.h"
#include "slam/features/feature_tracker.h"

namespace ph = lumaslam::photometric;
using namespace lumaslam;

int main(int argc, char** argv) {
  const std::string preset = argc > 1 ? argv[1] : "autoexp";
  const auto seed = static_cast<std::uint64_t>(argc > 2 ? std::atoi(argv[2]) : 1);
  const int frames = argc > 3 ? std::atoi(argv[3]) : 600;
  const int width = argc > 4 ? std::atoi(argv[4]) : 640;
  const bool noise = argc > 5 ? std::atoi(argv[5]) != 0 : true;
  const bool blur = argc > 6 ? std::atoi(argv[6]) != 0 : true;
  // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
  const char* model_env = std::getenv("PROBE_MODEL");
  auto cfg = sim::presetConfig(preset, seed);
  if (!cfg) {
    std::fprintf(stderr, "%s\n", cfg.error().message.c_str());
    return 1;
  }
  cfg->frames = frames;
  cfg->width = width;
  cfg->height = width * 3 / 4;
  cfg->data_dir = LUMASLAM_SHARED_DATA_DIR;
  cfg->sensor.noise = noise;
  cfg->render.motion_blur = blur;
  if (!blur) {
    cfg->render.line_time_s = 0.0;
  }
  // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
  if (const char* n = std::getenv("PROBE_SCHEDULE_OCTAVES")) {
    cfg->exposure.mode = sim::ExposureConfig::Mode::Schedule;
    cfg->exposure.schedule_octaves = std::atof(n);
  }
  // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
  if (const char* n = std::getenv("PROBE_MAX_MS")) {
    cfg->exposure.max_ms = std::atof(n);
  }
  // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
  if (std::getenv("PROBE_CONTROL") != nullptr) {
    cfg->exposure.mode = sim::ExposureConfig::Mode::External;
  }
  sim::finalizeConfig(*cfg);
  auto simr = sim::Simulator::create(*cfg);
  if (!simr) {
    std::fprintf(stderr, "%s\n", simr.error().message.c_str());
    return 1;
  }
  sim::Simulator& s = **simr;
  const int w = cfg->width;
  const int h = cfg->height;
  std::vector<ImageU8> images(static_cast<std::size_t>(frames));
  std::vector<sim::FrameInfo> infos;
  infos.reserve(static_cast<std::size_t>(frames));
  // PROBE_CONTROL=1: the camera under lumaslam's exposure control (auto-exposure + calibration
  // sweep while not validated), frames rendered in the first pass as the control asks.
  // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
  const bool control_on = std::getenv("PROBE_CONTROL") != nullptr;
  std::optional<pipeline::ExposureControl> control;
  if (control_on) {
    pipeline::ExposureControlConfig ec;
    ec.fps = cfg->fps;
    ec.target_mean = cfg->exposure.target_mean;
    // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
    if (const char* n = std::getenv("PROBE_CONTROL_OCTAVES")) {
      ec.sweep_octaves = std::atof(n);
    }
    // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
    if (const char* n = std::getenv("PROBE_CONTROL_PERIOD")) {
      ec.sweep_period_s = std::atof(n);
    }
    // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
    if (const char* n = std::getenv("PROBE_CONTROL_STEPS")) {
      ec.sweep_steps = std::atoi(n);
    }
    control.emplace(ec, s.initialExposureMs() * 1000.0);
  }
  for (int i = 0; i < frames && !control_on; ++i) {
    infos.push_back(s.next(images[static_cast<std::size_t>(i)]));
  }
  if (!control_on) {
    std::vector<double> hist(9, 0.0);
    for (const ImageU8& img : images) {
      for (std::size_t i = 0; i < img.pixelCount(); ++i) {
        const int v = img.data()[i];
        hist[static_cast<std::size_t>(v >= 252 ? 8 : v / 32)] += 1.0;
      }
    }
    std::printf("pixel hist %% /32 (last: >=252):");
    for (double v : hist)
      std::printf(" %.2f", 100.0 * v / (static_cast<double>(frames) * w * (w * 3.0 / 4.0)));
    std::printf("\n");
  }
  auto basis = ph::readInvEmor(std::string(LUMASLAM_SHARED_DATA_DIR) + "/emor/invemor.txt");
  const auto fwd = ph::readEmor(std::string(LUMASLAM_SHARED_DATA_DIR) + "/emor/emor.txt");
  ph::CalibratorConfig cc;
  if (control) {  // what `lumaslam run` uses under the exposure control (vignette_max_ratio auto)
    cc.vignette_max_log_ratio = ph::kSweepVignetteMaxLogRatio;
  }
  cc.width = w;
  cc.height = h;
  cc.max_tracks = 600;
  if (model_env != nullptr && std::string(model_env) == "quadratic") {
    cc.response.model = ph::ResponseModelKind::Quadratic;
  }
  // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
  if (const char* n = std::getenv("PROBE_N")) {
    cc.response.emor_coefficients = std::atoi(n);
  }
  // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
  if (const char* n = std::getenv("PROBE_RIDGE")) {
    cc.response.ridge = std::atof(n);
  }
  // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
  if (const char* n = std::getenv("PROBE_RES")) {
    cc.correspondences.refine_max_residual = std::atof(n);
  }
  // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
  if (const char* n = std::getenv("PROBE_PATCH")) {
    cc.correspondences.patch_radius = std::atoi(n);
    cc.correspondences.sample = ph::SampleMode::Patch;
  }
  // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
  if (const char* n = std::getenv("PROBE_FLAT_GRAD")) {
    cc.correspondences.flat_max_gradient = std::atof(n);
  }
  // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
  if (const char* n = std::getenv("PROBE_SETS")) {
    cc.vignette_sets = static_cast<std::size_t>(std::atoi(n));
    cc.response_sets = cc.vignette_sets;
  }
  // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
  if (const char* n = std::getenv("PROBE_VIG_MAXLK")) {
    cc.vignette_max_log_ratio = std::atof(n);
  }
  // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
  if (const char* n = std::getenv("PROBE_MINSETS")) {
    cc.min_sets_to_validate = static_cast<std::size_t>(std::atoi(n));
  }
  // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
  if (const char* n = std::getenv("PROBE_FLAT_AVG")) {
    cc.correspondences.flat_average = std::atoi(n) != 0;
  }
  // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
  if (const char* n = std::getenv("PROBE_FLAT_N")) {
    cc.correspondences.flat_samples = std::atoi(n);
  }
  // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
  if (const char* n = std::getenv("PROBE_ORDER")) {
    cc.response.min_order_agreement = std::atof(n);  // < 0: no sign test on response pairs
  }
  // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
  if (const char* n = std::getenv("PROBE_RGAP")) {
    cc.response_max_gap = std::atoi(n);
  }
  // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
  if (const char* n = std::getenv("PROBE_STORE")) {
    cc.response_store_by_coverage = std::string(n) == "coverage";
  }
  // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
  if (const char* n = std::getenv("PROBE_RSETS")) {
    cc.response_sets = static_cast<std::size_t>(std::atoi(n));
  }
  // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
  if (const char* n = std::getenv("PROBE_VIG_WEIGHT")) {
    cc.vignette.weight_by_noise = std::atoi(n) != 0;
  }
  // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
  if (const char* n = std::getenv("PROBE_REFINE_SIM")) {
    // 1: every pair; 2: the vignette and validation pairs only
    cc.correspondences.refine_similarity = std::atoi(n) == 1;
    cc.vignette_refine_similarity = std::atoi(n) == 2;
  }
  // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
  if (const char* n = std::getenv("PROBE_VIG_MIN")) {
    cc.vignette.min_value = static_cast<float>(std::atof(n));
  }
  // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
  if (const char* n = std::getenv("PROBE_MISSES")) {
    cc.validation.allowed_misses = static_cast<std::size_t>(std::atoi(n));
  }
  // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
  if (const char* n = std::getenv("PROBE_ROUNDS")) {
    cc.estimate_rounds = std::atoi(n);
  }
  // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
  if (const char* n = std::getenv("PROBE_VSETS")) {
    cc.vignette_sets = static_cast<std::size_t>(std::atoi(n));
  }
  // NOLINTNEXTLINE(concurrency-mt-unsafe): read before any thread starts
  if (const char* lvl = std::getenv("PROBE_LEVEL")) {
    cc.max_feature_level = std::atoi(lvl);
  }
  // Per-frame blur length estimate (px): median track displacement to the previous frame times
  // exposure / frame period (filled by the first pass).
  std::vector<double> blur_px(static_cast<std::size_t>(frames), 0.0);
  std::vector<double> track_radii;  // R of every track of the first pass (the features' reach)
  const ph::RadiusMap radius_of(w, h);
  const auto run = [&](const ph::CalibrationModel* start, ph::OnlineCalibrator& cal) {
    std::vector<std::pair<std::uint64_t, std::pair<float, float>>> prev_tracks;
    features::TrackerConfig tc;
    tc.orb.max_features = 600;
    tc.max_tracks = 600;
    features::FeatureTracker tracker;
    if (auto r = tracker.configure(w, h, tc); !r) {
      std::fprintf(stderr, "tracker: %s\n", r.error().message.c_str());
      std::exit(1);  // NOLINT(concurrency-mt-unsafe): single-threaded tool
    }
    if (auto r = cal.configure(cc, basis ? std::optional<ph::InvEmorModel>(*basis) : std::nullopt);
        !r) {
      std::fprintf(stderr, "cal: %s\n", r.error().message.c_str());
      std::exit(1);  // NOLINT(concurrency-mt-unsafe): single-threaded tool
    }
    if (start != nullptr) {
      cal.load(*start);
    }
    ph::CalibrationFrame f;
    f.reserve(w, h, 600);
    for (int i = 0; i < frames; ++i) {
      if (static_cast<std::size_t>(i) >= infos.size()) {  // closed loop, first pass
        infos.push_back(s.next(images[static_cast<std::size_t>(i)]));
      }
      const ImageU8& img = images[static_cast<std::size_t>(i)];
      auto tracks = tracker.track(img.view());
      f.sequence = static_cast<std::uint64_t>(i);
      f.t_s = infos[static_cast<std::size_t>(i)].t_s;
      f.exposure_ms = infos[static_cast<std::size_t>(i)].exposure_ms;
      f.exposure_known = true;
      std::copy(img.data(), img.data() + img.pixelCount(), f.raw.data());
      f.tracks.clear();
      std::vector<std::pair<std::uint64_t, std::pair<float, float>>> cur;
      std::vector<double> disp;
      if (tracks) {
        for (const auto& t : *tracks) {
          f.tracks.push_back({t.track_id, t.x, t.y, t.level});
          cur.push_back({t.track_id, {t.x, t.y}});
          if (start == nullptr) {
            track_radii.push_back(radius_of(static_cast<double>(t.x), static_cast<double>(t.y)));
          }
          for (const auto& p : prev_tracks) {
            if (p.first == t.track_id) {
              disp.push_back(
                  static_cast<double>(std::hypot(t.x - p.second.first, t.y - p.second.second)));
              break;
            }
          }
        }
      }
      prev_tracks = cur;
      if (!disp.empty() && start == nullptr) {
        std::nth_element(disp.begin(), disp.begin() + static_cast<std::ptrdiff_t>(disp.size() / 2),
                         disp.end());
        blur_px[static_cast<std::size_t>(i)] = disp[disp.size() / 2] *
                                               infos[static_cast<std::size_t>(i)].exposure_ms *
                                               cfg->fps / 1000.0;
      }
      cal.process(f);
      if (control && start == nullptr) {
        const double next_us =
            control->next(infos[static_cast<std::size_t>(i)].exposure_ms * 1000.0,
                          pipeline::sampledMean(img.view().asConst(), 4),
                          cal.state() != ph::CalibrationState::Validated);
        s.setNextExposureMs(next_us / 1000.0);
      }
      // NOLINTNEXTLINE(concurrency-mt-unsafe): single-threaded tool
      if (start == nullptr && std::getenv("PROBE_VAL") != nullptr) {
        std::printf("val %d %s %.4f\n", i, ph::toString(cal.state()),
                    cal.stats().last_validation_error);
      }
    }
  };
  ph::OnlineCalibrator cal;
  run(nullptr, cal);
  const ph::Response& truth_g = s.response();
  const ph::VignetteModel& truth_v = s.vignette();
  const auto report = [&](const char* name, const ph::Response& g, const ph::VignetteModel& v) {
    auto re = eval::responseErrors(g.pcalib(), truth_g.pcalib());
    const ImageF32 ve = ph::vignetteImage(v, w, h);
    const ImageF32 vt = ph::vignetteImage(truth_v, w, h);
    auto vr = eval::vignetteRmsePct(ve.view(), vt.view());
    std::printf("%-28s response %.2f %% (affine %.2f)  vignette %.2f %%  g/gt(255-norm):", name,
                re ? re->rmse_pct : -1.0, re ? re->rmse_affine_pct : -1.0, vr ? *vr : -1.0);
    for (int m = 16; m < 256; m += 24) {
      std::printf(" %.3f", static_cast<double>(g.inverseTable()[m] / truth_g.inverseTable()[m]));
    }
    std::printf("\n");
  };
  const ph::CalibratorStats& st = cal.stats();
  std::printf(
      "state %s validated_at %lld estimates %llu fails %llu resp_pairs %llu vig_pairs %llu "
      "median_val %.4f last_err '%s'\n",
      ph::toString(cal.state()), static_cast<long long>(st.validated_at_frame),
      static_cast<unsigned long long>(st.estimates),
      static_cast<unsigned long long>(st.estimate_failures),
      static_cast<unsigned long long>(st.response_pairs),
      static_cast<unsigned long long>(st.vignette_pairs), st.median_validation_error,
      st.last_error.c_str());
  const auto& cs = st.correspondences;
  std::printf("corr: in %zu border %zu disp %zu dir %zu clip %zu order %zu cap %zu acc %zu\n",
              cs.input, cs.border, cs.displacement_outliers, cs.direction_outliers,
              cs.black_or_saturated, cs.order_contradictions, cs.out_of_capacity, cs.accepted);
  std::printf("refine failures %zu not flat %zu\n", cs.refine_failures, cs.not_flat);
  if (!track_radii.empty()) {
    std::sort(track_radii.begin(), track_radii.end());
    const auto q = [&](double f) {
      return track_radii[std::min(
          track_radii.size() - 1,
          static_cast<std::size_t>(f * static_cast<double>(track_radii.size())))];
    };
    std::size_t beyond = 0;
    for (double r : track_radii)
      beyond += r > 0.8 ? 1 : 0;
    std::printf("track radii p50 %.2f p90 %.2f p99 %.2f max %.2f; beyond 0.8: %.2f %%\n", q(0.5),
                q(0.9), q(0.99), track_radii.back(),
                100.0 * static_cast<double>(beyond) / static_cast<double>(track_radii.size()));
  }
  report("estimate", cal.model().response, cal.model().vignette);
  if (cal.model().observed_min_level >= 0) {
    auto ro = eval::responseErrors(cal.model().response.pcalib(), truth_g.pcalib(),
                                   cal.model().observed_min_level, cal.model().observed_max_level);
    std::printf("observed levels %d-%d: response %.2f %% (best scale)\n",
                cal.model().observed_min_level, cal.model().observed_max_level,
                ro ? ro->rmse_observed_pct : -1.0);
  }
  if (cal.model().observed_radius > 0.0) {
    const ImageF32 ve = ph::vignetteImage(cal.model().vignette, w, h);
    const ImageF32 vt = ph::vignetteImage(truth_v, w, h);
    auto vw = eval::vignetteRmseWithinPct(ve.view(), vt.view(), cal.model().observed_radius);
    std::printf("observed radius %.3f: vignette %.2f %%\n", cal.model().observed_radius,
                vw ? *vw : -1.0);
  }

  // Sample diagnostics: m2 measured vs the m2 the truth predicts from m1.
  const auto tg = [&](double m) {
    return static_cast<double>(truth_g.inverse(static_cast<float>(m)));
  };
  for (int which = 0; which < 2; ++which) {
    const auto sets = which == 0 ? cal.responseSets() : cal.vignetteSets();
    double sum = 0;
    double sum2 = 0;
    std::size_t n = 0;
    std::vector<double> bins_sum(8, 0.0);
    std::vector<double> bins_n(8, 0.0);
    std::vector<std::vector<ph::PixelPair>> fixed(sets.size());
    std::vector<std::vector<ph::PixelPair>> novig(sets.size());
    std::vector<ph::PairSet> novig_sets(sets.size());
    std::vector<int> khist(12, 0);
    std::vector<int> mhist(8, 0);
    std::vector<ph::PairSet> fixed_sets(sets.size());
    for (std::size_t i = 0; i < sets.size(); ++i) {
      for (const ph::PixelPair& p : sets[i].pairs) {
        const double g2 = tg(static_cast<double>(p.m1)) * truth_v(static_cast<double>(p.r2)) /
                          (sets[i].k * truth_v(static_cast<double>(p.r1)));
        const double m2p = static_cast<double>(truth_g.forward(static_cast<float>(g2)));
        const double e = static_cast<double>(p.m2) - m2p;
        if (p.m1 > 5 && p.m1 < 250 && m2p > 5 && m2p < 250) {
          sum += e;
          sum2 += e * e;
          ++n;
          const auto b = static_cast<std::size_t>(std::min(m2p / 32.0, 7.0));
          bins_sum[b] += e;
          bins_n[b] += 1;
          ++mhist[static_cast<std::size_t>(p.m1 / 32.0F)];
        }
        ph::PixelPair q = p;
        q.m2 = static_cast<float>(m2p);
        fixed[i].push_back(q);
        q.m2 = truth_g.forward(static_cast<float>(tg(static_cast<double>(p.m1)) / sets[i].k));
        novig[i].push_back(q);
      }
      fixed_sets[i] = sets[i];
      fixed_sets[i].pairs = fixed[i];
      novig_sets[i] = sets[i];
      novig_sets[i].pairs = novig[i];
      ++khist[static_cast<std::size_t>(
          std::clamp(static_cast<int>(std::abs(std::log(sets[i].k)) / 0.05), 0, 11))];
    }
    std::printf("%s sets %zu samples %zu: m2 error mean %.3f rms %.3f; by m2/32:",
                which == 0 ? "resp" : "vig", sets.size(), n, n ? sum / static_cast<double>(n) : 0.0,
                n ? std::sqrt(sum2 / static_cast<double>(n)) : 0.0);
    for (int b = 0; b < 8; ++b) {
      std::printf(" %.2f", bins_n[b] > 0 ? bins_sum[b] / bins_n[b] : 0.0);
    }
    std::printf("\n");
    if (which == 0) {
      // Blur analysis: per set the larger and the differential blur, and the sample error.
      std::vector<std::pair<double, std::size_t>> by_blur;
      for (std::size_t i = 0; i < sets.size(); ++i) {
        const double b1 = blur_px[sets[i].frame1];
        const double b2 = blur_px[sets[i].frame2];
        double es = 0;
        double es2 = 0;
        std::size_t en = 0;
        for (std::size_t j = 0; j < sets[i].pairs.size(); ++j) {
          const ph::PixelPair& p = sets[i].pairs[j];
          const double e = static_cast<double>(p.m2 - fixed[i][j].m2);
          if (p.m1 > 5 && p.m1 < 250) {
            es += e;
            es2 += e * e;
            ++en;
          }
        }
        // NOLINTNEXTLINE(concurrency-mt-unsafe): single-threaded tool
        if (std::getenv("PROBE_PER_SET") != nullptr) {
          std::printf("  set %llu-%llu k %.3f blur %.1f/%.1f n %zu err mean %.2f rms %.2f\n",
                      static_cast<unsigned long long>(sets[i].frame1),
                      static_cast<unsigned long long>(sets[i].frame2), sets[i].k, b1, b2, en,
                      en ? es / static_cast<double>(en) : 0.0,
                      en ? std::sqrt(es2 / static_cast<double>(en)) : 0.0);
        }
        by_blur.push_back({std::max(b1, b2), i});
      }
      std::sort(by_blur.begin(), by_blur.end());
      {
        // The fixed sets (m2 exact from m1) plus white noise on m2 of the stored samples' rms:
        // does random noise alone explain the error?
        std::mt19937 rng(7);
        for (double sigma : {1.0, 2.0, 3.0}) {
          std::normal_distribution<double> nd(0.0, sigma);
          std::vector<std::vector<ph::PixelPair>> noisy(sets.size());
          std::vector<ph::PairSet> noisy_sets(sets.size());
          for (std::size_t i = 0; i < sets.size(); ++i) {
            for (ph::PixelPair q : fixed[i]) {
              q.m2 = static_cast<float>(
                  std::clamp(std::round(static_cast<double>(q.m2) + nd(rng)), 0.0, 255.0));
              noisy[i].push_back(q);
            }
            noisy_sets[i] = sets[i];
            noisy_sets[i].pairs = noisy[i];
          }
          if (!fwd) {
            break;
          }
          auto fs = ph::estimateForwardEmorResponse(noisy_sets, *fwd, cc.response);
          char name[64];
          std::snprintf(name, sizeof name, "FWD truth m2 + noise %.0f", sigma);
          if (fs)
            report(name, fs->response, truth_v);
        }
      }
      for (int part = 0; part < 3 && fwd; ++part) {
        std::vector<ph::PairSet> sub;
        const std::size_t a = by_blur.size() * static_cast<std::size_t>(part) / 3;
        const std::size_t b = by_blur.size() * static_cast<std::size_t>(part + 1) / 3;
        for (std::size_t i = a; i < b; ++i)
          sub.push_back(sets[by_blur[i].second]);
        auto fs = ph::estimateForwardEmorResponse(sub, *fwd, cc.response);
        char name[64];
        std::snprintf(name, sizeof name, "FWD blur third %d (<=%.1f)", part,
                      b > a ? by_blur[b - 1].first : 0.0);
        if (fs)
          report(name, fs->response, truth_v);
      }
      auto fit = ph::estimateResponse(fixed_sets, cc.response, basis ? &*basis : nullptr);
      if (fit) {
        report("resp fit on truth m2", fit->response, truth_v);
      }
      std::printf("m1 hist /32:");
      for (int b : mhist)
        std::printf(" %d", b);
      std::printf("\n|log k| hist /0.05:");
      for (int b : khist)
        std::printf(" %d", b);
      std::printf("\n");
      if (fwd) {
        auto f1 = ph::estimateForwardEmorResponse(novig_sets, *fwd, cc.response);
        if (f1)
          report("FWD fit truth m2, no vig", f1->response, truth_v);
        else
          std::printf("fwd fail %s\n", f1.error().message.c_str());
        auto f2 = ph::estimateForwardEmorResponse(sets, *fwd, cc.response);
        if (f2)
          report("FWD fit stored sets", f2->response, truth_v);
      }
      auto fit3 = ph::estimateResponse(novig_sets, cc.response, basis ? &*basis : nullptr);
      if (fit3) {
        report("resp fit truth m2, no vig", fit3->response, truth_v);
      }
      auto fit2 = ph::estimateResponse(sets, cc.response, basis ? &*basis : nullptr);
      if (fit2) {
        report("resp fit on stored sets", fit2->response, truth_v);
      }
    } else {
      auto v = ph::estimateVignette(fixed_sets, truth_g, cc.vignette);
      if (v) {
        report("vig fit truth m2, true g", truth_g, v->model);
      }
      auto v2 = ph::estimateVignette(sets, truth_g, cc.vignette);
      if (v2) {
        report("vig fit stored, true g", truth_g, v2->model);
      }
      for (const float lo : {16.0F, 32.0F, 48.0F}) {
        ph::VignetteEstimationOptions o = cc.vignette;
        o.min_value = lo;
        auto vl = ph::estimateVignette(sets, truth_g, o);
        char name[64];
        std::snprintf(name, sizeof name, "vig stored, true g, m >= %.0f", static_cast<double>(lo));
        if (vl) {
          report(name, truth_g, vl->model);
        }
      }
      // The stored samples' log residual against the truth (true g, true V), binned by the
      // radius the point moved from / to and by its level: a bias that depends on the radius is
      // what a vignette fit turns into a wrong V.
      {
        constexpr int kB = 5;
        std::vector<double> s_r1(kB, 0), n_r1(kB, 0), s_r2(kB, 0), n_r2(kB, 0), s_m(8, 0),
            n_m(8, 0), s_dr(6, 0), n_dr(6, 0);
        for (const ph::PairSet& set : sets) {
          for (const ph::PixelPair& p : set.pairs) {
            if (p.m1 < 3 || p.m1 > 252 || p.m2 < 3 || p.m2 > 252 || std::abs(p.r1 - p.r2) < 0.05F)
              continue;
            const double res = std::log(
                tg(static_cast<double>(p.m1)) * truth_v(static_cast<double>(p.r2)) /
                (set.k * tg(static_cast<double>(p.m2)) * truth_v(static_cast<double>(p.r1))));
            const auto b1 = static_cast<std::size_t>(std::min(p.r1 * kB, kB - 1.0F));
            const auto b2 = static_cast<std::size_t>(std::min(p.r2 * kB, kB - 1.0F));
            s_r1[b1] += res;
            n_r1[b1] += 1;
            s_r2[b2] += res;
            n_r2[b2] += 1;
            const auto bm = static_cast<std::size_t>(std::min(p.m1 / 32.0F, 7.0F));
            s_m[bm] += res;
            n_m[bm] += 1;
            const auto bd = static_cast<std::size_t>(
                std::clamp(static_cast<int>((p.r2 - p.r1 + 0.3F) / 0.1F), 0, 5));
            s_dr[bd] += res;
            n_dr[bd] += 1;
          }
        }
        const auto row = [](const char* name, const std::vector<double>& sums,
                            const std::vector<double>& counts) {
          std::printf("%s", name);
          for (std::size_t i = 0; i < sums.size(); ++i)
            std::printf(" %+.2f%%(%.0f)", counts[i] > 0 ? 100.0 * sums[i] / counts[i] : 0.0,
                        counts[i]);
          std::printf("\n");
        };
        std::printf("vig sample log residual vs truth (true g, true V), mean %% (count):\n");
        row("  by r1/0.2:", s_r1, n_r1);
        row("  by r2/0.2:", s_r2, n_r2);
        row("  by m1/32:", s_m, n_m);
        row("  by r2-r1 (-0.3..0.3 /0.1):", s_dr, n_dr);
      }
      // NOLINTNEXTLINE(concurrency-mt-unsafe): single-threaded tool
      if (std::getenv("PROBE_VIG_PER_SET") != nullptr) {
        for (const ph::PairSet& set : sets) {
          std::vector<double> res;
          double dr = 0;
          double mm1 = 0;
          for (const ph::PixelPair& p : set.pairs) {
            if (p.m1 < 3 || p.m1 > 252 || p.m2 < 3 || p.m2 > 252)
              continue;
            const double g1 = tg(static_cast<double>(p.m1)) * truth_v(static_cast<double>(p.r2));
            const double g2 =
                set.k * tg(static_cast<double>(p.m2)) * truth_v(static_cast<double>(p.r1));
            res.push_back(std::log(g1 / g2));
            dr += static_cast<double>(p.r2 - p.r1);
            mm1 += static_cast<double>(p.m1);
          }
          if (res.empty())
            continue;
          std::sort(res.begin(), res.end());
          std::printf(
              "  vset %llu-%llu k %.3f blur %.1f/%.1f n %zu mean dr %+.3f m1 %.0f "
              "median log res %+.4f\n",
              static_cast<unsigned long long>(set.frame1),
              static_cast<unsigned long long>(set.frame2), set.k, blur_px[set.frame1],
              blur_px[set.frame2], res.size(), dr / static_cast<double>(res.size()),
              mm1 / static_cast<double>(res.size()), res[res.size() / 2]);
        }
      }
      {
        std::vector<std::pair<double, std::size_t>> vb;
        for (std::size_t i = 0; i < sets.size(); ++i) {
          const double b1 = blur_px[sets[i].frame1];
          const double b2 = blur_px[sets[i].frame2];
          vb.push_back({std::max(b1, b2), i});
        }
        std::sort(vb.begin(), vb.end());
        for (int part = 0; part < 3; ++part) {
          std::vector<ph::PairSet> sub;
          const std::size_t a = vb.size() * static_cast<std::size_t>(part) / 3;
          const std::size_t b = vb.size() * static_cast<std::size_t>(part + 1) / 3;
          for (std::size_t i = a; i < b; ++i)
            sub.push_back(sets[vb[i].second]);
          auto vs = ph::estimateVignette(sub, truth_g, cc.vignette);
          char name[64];
          std::snprintf(name, sizeof name, "VIG blur third %d (<=%.1f)", part,
                        b > a ? vb[b - 1].first : 0.0);
          if (vs)
            report(name, truth_g, vs->model);
        }
      }
      // Which radii the vignette samples reach, and the error within / beyond them.
      std::vector<double> radii;
      for (const ph::PairSet& set : sets) {
        for (const ph::PixelPair& p : set.pairs) {
          radii.push_back(static_cast<double>(std::max(p.r1, p.r2)));
        }
      }
      if (!radii.empty()) {
        std::sort(radii.begin(), radii.end());
        const auto pct = [&](double q) {
          return radii[std::min(radii.size() - 1,
                                static_cast<std::size_t>(q * static_cast<double>(radii.size())))];
        };
        const double r99 = pct(0.99);
        const auto vv = [&](const ph::VignetteModel& est, double rmax, bool inside) {
          // Radial profile weighted by r (a disc's area; the corners are sparser).
          double sq = 0;
          double wsum = 0;
          for (int i = 0; i <= 1000; ++i) {
            const double r = i / 1000.0;
            if ((r <= rmax) != inside)
              continue;
            const double d = est(r) - truth_v(r);
            sq += d * d * r;
            wsum += r;
          }
          return wsum > 0 ? 100.0 * std::sqrt(sq / wsum) : 0.0;
        };
        std::printf(
            "vig radii p50 %.2f p90 %.2f p99 %.2f max %.2f; estimate RMS(r-weighted) "
            "inside p99 %.2f %% beyond %.2f %%\n",
            pct(0.5), pct(0.9), r99, radii.back(), vv(cal.model().vignette, r99, true),
            vv(cal.model().vignette, r99, false));
      }
    }
  }
  // Pass 2: exposures with the final model.
  ph::OnlineCalibrator check;
  run(&cal.model(), check);
  const auto rec = check.exposures();
  std::vector<double> log_e(rec.size(), 0.0);
  for (std::size_t i = 1; i < rec.size(); ++i) {
    const double step =
        std::isfinite(rec[i].log_ratio_to_previous)
            ? rec[i].log_ratio_to_previous
            : std::log(rec[i].exposure_ms_metadata / rec[i - 1].exposure_ms_metadata);
    log_e[i] = log_e[i - 1] + step;
  }
  std::vector<double> est;
  std::vector<double> tru;
  double step_err2 = 0;
  for (std::size_t i = 0; i < rec.size(); ++i) {
    est.push_back(std::exp(log_e[i]));
    tru.push_back(infos[i].exposure_ms);
    if (i > 0) {
      const double t = std::log(infos[i].exposure_ms / infos[i - 1].exposure_ms);
      const double d =
          (std::isfinite(rec[i].log_ratio_to_previous) ? rec[i].log_ratio_to_previous : t) - t;
      step_err2 += d * d;
    }
  }
  auto ee = eval::exposureErrors(est, tru);
  std::printf("exposure RMSE %.2f %% max %.2f %%, per-step log error rms %.4f %%\n",
              ee ? ee->rmse_pct : -1.0, ee ? ee->max_pct : -1.0,
              100.0 * std::sqrt(step_err2 / static_cast<double>(rec.size() - 1)));
  return 0;
}
