// ORB front end speed at 640x480, one core, on frames of the simulated `const` preset (seed 1,
// frames 0-29, rendered once before timing). Baselines in the same run: a memcpy of the 8-bit
// frame and OpenCV's cv::ORB (1000 features, 8 levels, 1.2: the same budget and pyramid) on the
// same frame. Matching: the previous frame's features against the next frame's, windowed
// (15 px); tracking: one FeatureTracker::track() step (extraction included) over the sequence.
#include <cstring>
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

#include "sim/simulator.h"
#include "slam/features/feature_tracker.h"

namespace {

using lumaslam::ImageU8;
namespace sim = lumaslam::sim;
namespace features = lumaslam::features;

constexpr int kFrames = 30;

// The frames, rendered once (nullptr after an error, reported by the benchmark).
const std::vector<ImageU8>* frames() {
  static const std::vector<ImageU8>* cached = [] {
    auto* out = new std::vector<ImageU8>();
    auto cfg = sim::presetConfig("const", 1);
    if (!cfg) {
      return static_cast<std::vector<ImageU8>*>(nullptr);
    }
    cfg->response = "builtin";
    auto s = sim::Simulator::create(*cfg);
    if (!s) {
      return static_cast<std::vector<ImageU8>*>(nullptr);
    }
    for (int i = 0; i < kFrames; ++i) {
      ImageU8 f;
      (*s)->next(f);
      out->push_back(std::move(f));
    }
    return out;
  }();
  return cached;
}

void BM_FeaturesMemcpyFrame(benchmark::State& state) {
  const auto* fs = frames();
  if (fs == nullptr) {
    state.SkipWithError("simulator failed");
    return;
  }
  const ImageU8& f = (*fs)[0];
  ImageU8 dst(f.width(), f.height());
  for (auto _ : state) {
    std::memcpy(dst.data(), f.data(), f.pixelCount());
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_FeaturesMemcpyFrame);

void BM_FeaturesOrbExtract(benchmark::State& state) {
  const auto* fs = frames();
  if (fs == nullptr) {
    state.SkipWithError("simulator failed");
    return;
  }
  features::OrbExtractor e;
  if (!e.configure(640, 480, features::OrbConfig{})) {
    state.SkipWithError("configure failed");
    return;
  }
  std::size_t n = 0;
  for (auto _ : state) {
    auto r = e.extract((*fs)[0].view());
    n = r ? r->size() : 0;
    benchmark::DoNotOptimize(n);
  }
  state.counters["features"] = static_cast<double>(n);
}
BENCHMARK(BM_FeaturesOrbExtract)->Unit(benchmark::kMillisecond);

// The detection half alone (pyramid, smoothing, FAST, suppression; no description).
void BM_FeaturesOrbDetect(benchmark::State& state) {
  const auto* fs = frames();
  if (fs == nullptr) {
    state.SkipWithError("simulator failed");
    return;
  }
  features::OrbExtractor e;
  if (!e.configure(640, 480, features::OrbConfig{})) {
    state.SkipWithError("configure failed");
    return;
  }
  for (auto _ : state) {
    auto r = e.detect((*fs)[0].view());
    benchmark::DoNotOptimize(r);
  }
  double n = 0;
  for (int l = 0; l < e.numLevels(); ++l) {
    n += static_cast<double>(e.candidates(l).size());
  }
  state.counters["candidates"] = n;
}
BENCHMARK(BM_FeaturesOrbDetect)->Unit(benchmark::kMillisecond);

void BM_FeaturesOpenCvOrb(benchmark::State& state) {
  const auto* fs = frames();
  if (fs == nullptr) {
    state.SkipWithError("simulator failed");
    return;
  }
  cv::setNumThreads(1);                         // one core, like ours
  ImageU8& f = const_cast<ImageU8&>((*fs)[0]);  // NOLINT: cv::Mat wants a mutable pointer
  const cv::Mat m(f.height(), f.width(), CV_8UC1, f.data());
  auto orb = cv::ORB::create(1000);
  std::vector<cv::KeyPoint> kp;
  cv::Mat desc;
  for (auto _ : state) {
    orb->detectAndCompute(m, cv::noArray(), kp, desc);
    benchmark::DoNotOptimize(desc.data);
  }
  state.counters["features"] = static_cast<double>(kp.size());
}
BENCHMARK(BM_FeaturesOpenCvOrb)->Unit(benchmark::kMillisecond);

void BM_FeaturesMatchWindowed(benchmark::State& state) {
  const auto* fs = frames();
  if (fs == nullptr) {
    state.SkipWithError("simulator failed");
    return;
  }
  features::OrbExtractor e;
  features::Matcher m;
  if (!e.configure(640, 480, features::OrbConfig{}) || !m.configure(640, 480, 1000)) {
    state.SkipWithError("configure failed");
    return;
  }
  auto a = e.extract((*fs)[0].view());
  const std::vector<features::Feature> prev(a->begin(), a->end());
  auto b = e.extract((*fs)[1].view());
  std::size_t n = 0;
  for (auto _ : state) {
    n = m.matchWindowed(prev, *b, 15.0F, features::MatchConfig{}).size();
    benchmark::DoNotOptimize(n);
  }
  state.counters["matches"] = static_cast<double>(n);
}
BENCHMARK(BM_FeaturesMatchWindowed)->Unit(benchmark::kMicrosecond);

void BM_FeaturesTrack(benchmark::State& state) {
  const auto* fs = frames();
  if (fs == nullptr) {
    state.SkipWithError("simulator failed");
    return;
  }
  features::FeatureTracker t;
  features::TrackerConfig tc;
  tc.orb.levels = static_cast<int>(state.range(0));  // 0: the default
  if (tc.orb.levels == 0) {
    tc.orb.levels = features::OrbConfig{}.levels;
  }
  tc.guided_radius = static_cast<float>(state.range(1)) / 2.0F;
  if (state.range(1) == 0) {
    tc.guided_radius = features::TrackerConfig{}.guided_radius;
  }
  if (!t.configure(640, 480, tc)) {
    state.SkipWithError("configure failed");
    return;
  }
  std::size_t i = 0;
  double tracked = 0;
  for (auto _ : state) {
    auto r = t.track((*fs)[i % kFrames].view());
    benchmark::DoNotOptimize(r);
    tracked += t.stats().tracked;
    ++i;
  }
  state.counters["tracked"] = tracked / static_cast<double>(i);
  state.counters["described"] = static_cast<double>(t.stats().described);
}
// Arguments: pyramid levels (0: default), guided radius in half pixels (0: default).
BENCHMARK(BM_FeaturesTrack)
    ->Args({0, 0})
    ->Args({5, 0})
    ->Args({0, 6})
    ->Args({5, 6})
    ->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
