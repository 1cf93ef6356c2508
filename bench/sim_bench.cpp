// Simulator speed: one frame (render + sensor) at 640x480 for each preset, one core, after
// start-up (textures generated, auto-exposure settled), averaged over the first 150 frames (5 s
// of the sequence, so that blur and view changes are represented). Baselines in the same run: a
// memcpy of the 8-bit frame and the PNG encoding the sequence writer adds per frame.
#include <cstring>
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/imgcodecs.hpp>

#include "sim/simulator.h"

namespace {

using lumaslam::ImageU8;
namespace sim = lumaslam::sim;

void renderPreset(benchmark::State& state, const char* preset) {
  auto cfg = sim::presetConfig(preset, 1);
  if (!cfg) {
    state.SkipWithError(cfg.error().message.c_str());
    return;
  }
  cfg->response = "builtin";  // the response does not change the cost
  auto s = sim::Simulator::create(*cfg);
  if (!s) {
    state.SkipWithError(s.error().message.c_str());
    return;
  }
  ImageU8 frame;
  for (auto _ : state) {
    benchmark::DoNotOptimize((*s)->next(frame));
  }
  state.counters["fps"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

void BM_SimFrame_const(benchmark::State& s) {
  renderPreset(s, "const");
}
void BM_SimFrame_autoexp(benchmark::State& s) {
  renderPreset(s, "autoexp");
}
void BM_SimFrame_lowtex(benchmark::State& s) {
  renderPreset(s, "lowtex");
}
void BM_SimFrame_fast(benchmark::State& s) {
  renderPreset(s, "fast");
}
void BM_SimFrame_dark(benchmark::State& s) {
  renderPreset(s, "dark");
}
void BM_SimFrame_loop(benchmark::State& s) {
  renderPreset(s, "loop");
}
BENCHMARK(BM_SimFrame_const)->Unit(benchmark::kMillisecond)->Iterations(150);
BENCHMARK(BM_SimFrame_autoexp)->Unit(benchmark::kMillisecond)->Iterations(150);
BENCHMARK(BM_SimFrame_lowtex)->Unit(benchmark::kMillisecond)->Iterations(150);
BENCHMARK(BM_SimFrame_fast)->Unit(benchmark::kMillisecond)->Iterations(150);
BENCHMARK(BM_SimFrame_dark)->Unit(benchmark::kMillisecond)->Iterations(150);
BENCHMARK(BM_SimFrame_loop)->Unit(benchmark::kMillisecond)->Iterations(150);

// The writer's PNG encoding of one rendered frame (level 1, RLE), and a memcpy baseline.
void BM_SimPngEncode(benchmark::State& state) {
  auto cfg = sim::presetConfig("const", 1);
  cfg->response = "builtin";
  auto s = sim::Simulator::create(*cfg);
  ImageU8 frame;
  (*s)->next(frame);
  const cv::Mat mat(frame.height(), frame.width(), CV_8UC1, frame.data());
  std::vector<std::uint8_t> png;
  const std::vector<int> params = {cv::IMWRITE_PNG_COMPRESSION, 1, cv::IMWRITE_PNG_STRATEGY,
                                   cv::IMWRITE_PNG_STRATEGY_RLE};
  for (auto _ : state) {
    cv::imencode(".png", mat, png, params);
    benchmark::DoNotOptimize(png.data());
  }
  state.counters["bytes"] = static_cast<double>(png.size());
}
BENCHMARK(BM_SimPngEncode)->Unit(benchmark::kMillisecond);

void BM_Memcpy640x480u8(benchmark::State& state) {
  std::vector<std::uint8_t> a(std::size_t{640} * 480, 7);
  std::vector<std::uint8_t> b(std::size_t{640} * 480);
  for (auto _ : state) {
    std::memcpy(b.data(), a.data(), a.size());
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_Memcpy640x480u8)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
