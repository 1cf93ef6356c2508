#pragma once
// Test helpers: synthetic correspondences with known truth (response, vignette, exposure
// ratios), rendered like the simulator's sensor: E = e V(R) L, M = round(f(E) + noise), clipped
// to 0..255; and the shared data files the tests read (skipping when they are missing).
//
// Thread-safety: plain functions and values.

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "../io/test_util.h"  // LUMASLAM_REQUIRE_SHARED_FILE
#include "photometric/response.h"
#include "photometric/samples.h"
#include "photometric/vignette.h"
#include "sim/rng.h"

namespace lumaslam::photometric::test {

inline std::string sharedData(const std::string& rel) {
  return std::string(LUMASLAM_SHARED_DATA_DIR) + "/" + rel;
}

struct SyntheticOptions {
  int sets = 40;
  int samples_per_set = 400;
  double noise = 0.7;          // grey levels (sigma) before quantisation
  double min_log_ratio = 0.1;  // |log k| drawn in [min, max]
  double max_log_ratio = 0.7;
  double radial_jitter = 0.01;     // |r1 - r2| <= this when !independent_radii
  bool independent_radii = false;  // vignette pairs: r1, r2 unrelated
  double outlier_fraction = 0.0;   // samples whose m2 is replaced by a random value
  double min_radiance = 0.003;     // L log-uniform in [min, 1]
  std::uint64_t seed = 1;
};

// Owns the samples; the sets' spans point into pairs.
struct SyntheticPairs {
  std::vector<PixelPair> pairs;
  std::vector<PairSet> sets;
  std::vector<double> true_k;
};

inline float renderPixel(const Response& f, double irradiance, double noise, sim::Rng& rng) {
  const double m =
      static_cast<double>(f.forward(static_cast<float>(std::clamp(irradiance, 0.0, 1.0)))) +
      noise * rng.normal();
  return static_cast<float>(std::clamp(std::round(m), 0.0, 255.0));
}

inline SyntheticPairs makePairs(const Response& response, const VignetteModel& vignette,
                                const SyntheticOptions& o) {
  SyntheticPairs out;
  sim::Rng rng(o.seed);
  const auto per_set = static_cast<std::size_t>(o.samples_per_set);
  out.pairs.reserve(static_cast<std::size_t>(o.sets) * per_set);
  for (int s = 0; s < o.sets; ++s) {
    const double sign = rng.uniform() < 0.5 ? -1.0 : 1.0;
    const double k = std::exp(sign * rng.uniform(o.min_log_ratio, o.max_log_ratio));
    const double e2 = 1.0 / std::max(k, 1.0);  // the brighter frame just reaches saturation
    const double e1 = k * e2;
    out.true_k.push_back(k);
    for (std::size_t i = 0; i < per_set; ++i) {
      const double L = std::exp(rng.uniform(std::log(o.min_radiance), 0.0));
      const double r1 = std::sqrt(rng.uniform());  // more samples at large radii, as in images
      double r2 = o.independent_radii
                      ? std::sqrt(rng.uniform())
                      : std::clamp(r1 + rng.uniform(-o.radial_jitter, o.radial_jitter), 0.0, 1.0);
      PixelPair p;
      p.m1 = renderPixel(response, e1 * vignette(r1) * L, o.noise, rng);
      p.m2 = renderPixel(response, e2 * vignette(r2) * L, o.noise, rng);
      if (rng.uniform() < o.outlier_fraction) {
        p.m2 = static_cast<float>(rng.below(256));
      }
      p.r1 = static_cast<float>(r1);
      p.r2 = static_cast<float>(r2);
      out.pairs.push_back(p);
    }
  }
  for (int s = 0; s < o.sets; ++s) {
    PairSet set;
    set.frame1 = 2 * static_cast<std::uint64_t>(s);
    set.frame2 = 2 * static_cast<std::uint64_t>(s) + 1;
    set.k = out.true_k[static_cast<std::size_t>(s)];
    set.pairs = std::span<const PixelPair>(out.pairs.data() + static_cast<std::size_t>(s) * per_set,
                                           per_set);
    out.sets.push_back(set);
  }
  return out;
}

inline bool strictlyIncreasing(const Response& r) {
  const auto& g = r.inverseTable();
  for (std::size_t m = 1; m < 256; ++m) {
    if (!(g[m] > g[m - 1])) {
      return false;
    }
  }
  return true;
}

// 256 values of a pcalib.txt-like file (ShutTUM gamma.txt).
inline Result<Response> readGamma(const std::string& path) {
  std::ifstream in(path);
  std::array<float, 256> g{};
  for (auto& v : g) {
    if (!(in >> v)) {
      return inputError(path + ": fewer than 256 values");
    }
  }
  return Response::fromInverse(g, path);
}

// Random EMoR forward curves (valid ones only), as the simulator draws them.
inline std::vector<Response> randomEmorResponses(const EmorModel& model, int count,
                                                 std::uint64_t seed) {
  std::vector<Response> out;
  sim::Rng rng(seed);
  while (static_cast<int>(out.size()) < count) {
    const std::vector<double> c = {rng.normal(0, 1.0), rng.normal(0, 0.5), rng.normal(0, 0.25)};
    if (auto r = Response::fromEmor(model, c)) {
      out.push_back(*r);
    }
  }
  return out;
}

}  // namespace lumaslam::photometric::test
