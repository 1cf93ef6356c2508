// Photometric rectification of one 640x480 frame with the baked tables (photometric/correction.h)
// beside the baselines the target is stated against, measured in the same run: a memcpy of the
// 8-bit input frame (307 kB) and a memcpy of a float frame (1.2 MB, the bytes the kernel writes).
// The kernel reads 0.3 MB of pixels and 1.2 MB of 1/V map and writes 1.2 MB: it moves ~2.3x the
// float memcpy's read traffic, so the float memcpy is the fair baseline and the 8-bit one the
// strict one. Inputs are a deterministic pseudo-random frame (no cache-friendly constant rows).
// Two cache states: "hot" repeats one frame (input, map and output stay in L2/L3: the CPU-bound
// case, where a memcpy runs at cache bandwidth), "Cold" walks a ring of 64 frames (~100 MB, past
// the last-level cache) like a camera's DMA buffers, for both the kernel and the memcpy.
#include <cstdint>
#include <cstring>
#include <vector>

#include <benchmark/benchmark.h>

#include "photometric/correction.h"
#include "photometric/response.h"
#include "photometric/vignette.h"

namespace {

namespace ph = lumaslam::photometric;
constexpr int kW = 640;
constexpr int kH = 480;

lumaslam::ImageU8 noiseFrame() {
  lumaslam::ImageU8 f(kW, kH);
  std::uint32_t s = 12345U;
  for (std::size_t i = 0; i < f.pixelCount(); ++i) {
    s = s * 1664525U + 1013904223U;
    f.data()[i] = static_cast<std::uint8_t>(s >> 24U);
  }
  return f;
}

void rectifyBench(benchmark::State& state, bool vignette) {
  const lumaslam::ImageU8 in = noiseFrame();
  lumaslam::ImageF32 out(kW, kH);
  ph::CorrectionTables t;
  t.reserve(kW, kH);
  const ph::VignetteModel v{-0.3, 0.05, -0.1};
  if (!ph::bake(ph::Response::builtin(), vignette ? &v : nullptr, kW, kH, t)) {
    state.SkipWithError("bake failed");
    return;
  }
  for (auto _ : state) {
    ph::rectify(in.view(), t, 1.01F, out.view());
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * kW * kH);
}

constexpr int kColdFrames = 64;

// One frame of kColdFrames per iteration: every input and output comes from memory.
void BM_Rectify_LutVignette_Cold(benchmark::State& state) {
  std::vector<lumaslam::ImageU8> in;
  std::vector<lumaslam::ImageF32> out;
  for (int i = 0; i < kColdFrames; ++i) {
    in.push_back(noiseFrame());
    out.emplace_back(kW, kH);
    out.back().fill(0.0F);  // touched once, like the memcpy's buffers: no first-touch faults
  }
  ph::CorrectionTables t;
  t.reserve(kW, kH);
  const ph::VignetteModel v{-0.3, 0.05, -0.1};
  if (!ph::bake(ph::Response::builtin(), &v, kW, kH, t)) {
    state.SkipWithError("bake failed");
    return;
  }
  std::size_t i = 0;
  for (auto _ : state) {
    ph::rectify(in[i].view(), t, 1.01F, out[i].view());
    benchmark::DoNotOptimize(out[i].data());
    benchmark::ClobberMemory();
    i = (i + 1) % in.size();
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * kW * kH);
}

void BM_Memcpy_F32Frame_Cold(benchmark::State& state) {
  std::vector<lumaslam::ImageF32> a;
  std::vector<lumaslam::ImageF32> b;
  for (int i = 0; i < kColdFrames; ++i) {
    a.emplace_back(kW, kH);
    a.back().fill(1.0F);
    b.emplace_back(kW, kH);
    b.back().fill(0.0F);
  }
  std::size_t i = 0;
  for (auto _ : state) {
    std::memcpy(b[i].data(), a[i].data(), a[i].pixelCount() * sizeof(float));
    benchmark::DoNotOptimize(b[i].data());
    benchmark::ClobberMemory();
    i = (i + 1) % a.size();
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * kW * kH);
}

void BM_Rectify_LutVignette(benchmark::State& s) {
  rectifyBench(s, true);
}
void BM_Rectify_LutOnly(benchmark::State& s) {
  rectifyBench(s, false);
}

template <typename T>
void memcpyBench(benchmark::State& state) {
  lumaslam::Image<T> a(kW, kH);
  lumaslam::Image<T> b(kW, kH);
  a.fill(T{1});
  for (auto _ : state) {
    std::memcpy(b.data(), a.data(), a.pixelCount() * sizeof(T));
    benchmark::DoNotOptimize(b.data());
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * kW * kH);
}
void BM_Memcpy_U8Frame(benchmark::State& s) {
  memcpyBench<std::uint8_t>(s);
}
void BM_Memcpy_F32Frame(benchmark::State& s) {
  memcpyBench<float>(s);
}

// Baking (once per validation, off the frame path): LUT + 1/V map at 640x480.
void BM_Bake640x480(benchmark::State& state) {
  ph::CorrectionTables t;
  t.reserve(kW, kH);
  const ph::VignetteModel v{-0.3, 0.05, -0.1};
  const ph::Response r = ph::Response::builtin();
  for (auto _ : state) {
    benchmark::DoNotOptimize(ph::bake(r, &v, kW, kH, t).has_value());
  }
}

BENCHMARK(BM_Memcpy_U8Frame)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Memcpy_F32Frame)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Rectify_LutOnly)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Rectify_LutVignette)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Memcpy_F32Frame_Cold)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Rectify_LutVignette_Cold)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Bake640x480)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
