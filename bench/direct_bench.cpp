// Direct-part kernels on simulated 640x480 frames (`const` seed 1, rectified with the true
// calibration): gradient-based point selection, the gradient pyramid of a frame, and tracking
// one frame (5 levels, one hypothesis) against a keyframe of ~2000 points at their true depths.
// Baseline in the same run: a memcpy of one float frame.
#include <cstring>
#include <memory>
#include <vector>

#include <benchmark/benchmark.h>

#include "direct_fixture.h"
#include "slam/direct/direct_tracker.h"
#include "slam/direct/pixel_selector.h"

namespace {

namespace dr = lumaslam::direct;

const dr::testing::SimFrames& frames() {
  static const auto kFrames = std::make_unique<dr::testing::SimFrames>("const", 1, 4, 640);
  return *kFrames;
}

void BM_Memcpy_F32Frame(benchmark::State& state) {
  lumaslam::ImageF32 a(640, 480);
  lumaslam::ImageF32 b(640, 480);
  a.fill(1.0F);
  for (auto _ : state) {
    std::memcpy(b.data(), a.data(), a.pixelCount() * sizeof(float));
    benchmark::DoNotOptimize(b.data());
    benchmark::ClobberMemory();
  }
}

void BM_SelectPoints(benchmark::State& state) {
  const auto& sim = frames();
  dr::PixelSelector sel;
  dr::SelectorConfig cfg;
  cfg.target = static_cast<int>(state.range(0));
  if (!sel.configure(sim.width(), sim.height(), cfg)) {
    state.SkipWithError("configure");
    return;
  }
  std::vector<dr::Candidate> out(static_cast<std::size_t>(2 * cfg.target));
  int n = 0;
  for (auto _ : state) {
    n = sel.select(sim.image(0), {}, out);
    benchmark::DoNotOptimize(out.data());
  }
  state.counters["points"] = n;
}

void BM_GradientPyramid(benchmark::State& state) {
  const auto& sim = frames();
  dr::GradientPyramid gp;
  gp.allocate(sim.width(), sim.height(), sim.pyramid(0).levels());
  for (auto _ : state) {
    gp.build(sim.pyramid(1));
    benchmark::ClobberMemory();
  }
}

void BM_TrackFrame(benchmark::State& state) {
  const auto& sim = frames();
  dr::DirectTracker tracker;
  const std::vector<dr::ReferencePoint> pts =
      dr::testing::truePoints(sim, 0, static_cast<int>(state.range(0)));
  if (pts.empty() || !tracker.configure({}, sim.camera(), sim.width(), sim.height())) {
    state.SkipWithError("configure");
    return;
  }
  const auto n = static_cast<int>(pts.size());
  tracker.setReference(sim.gradients(0), pts);
  const lumaslam::SE3d guesses[] = {lumaslam::SE3d()};
  dr::TrackResult r;
  for (auto _ : state) {
    r = tracker.track(sim.gradients(3), guesses, {}, dr::AffinePrior{{0.0, 0.0}, 1e4, 1e4});
    benchmark::DoNotOptimize(r.rmse);
  }
  state.counters["points"] = n;
  state.counters["iterations"] = r.iterations;
  state.counters["ok"] = r.ok ? 1 : 0;
}

BENCHMARK(BM_Memcpy_F32Frame)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_GradientPyramid)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_SelectPoints)->Arg(800)->Arg(2000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TrackFrame)->Arg(800)->Arg(2000)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
