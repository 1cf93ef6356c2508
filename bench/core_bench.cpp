// Core geometry benchmarks. Frame-sized kernels (remap, pyramid) run beside a memcpy of the same
// frame, the baseline DESIGN.md section 9 measures against.

#include <cstdint>
#include <cstring>
#include <random>
#include <vector>

#include <benchmark/benchmark.h>

#include "core/camera.h"
#include "core/pyramid.h"
#include "core/rectify.h"
#include "core/se3.h"

namespace lumaslam {
namespace {

constexpr int kWidth = 640;
constexpr int kHeight = 480;

template <typename S>
std::vector<typename SE3<S>::Tangent> randomTangents(int n) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<typename SE3<S>::Tangent> out(static_cast<std::size_t>(n));
  for (auto& xi : out) {
    for (int i = 0; i < 6; ++i) {
      xi[i] = static_cast<S>(u(rng));
    }
  }
  return out;
}

template <typename S>
void BM_SE3Exp(benchmark::State& state) {
  const auto xis = randomTangents<S>(256);
  std::size_t i = 0;
  for (auto _ : state) {  // NOLINT(clang-analyzer-deadcode.DeadStores): Google Benchmark idiom
    benchmark::DoNotOptimize(SE3<S>::exp(xis[i++ & 255]));
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_SE3Exp<float>);
BENCHMARK(BM_SE3Exp<double>);

template <typename S>
void BM_SE3Log(benchmark::State& state) {
  std::vector<SE3<S>> Ts;
  for (const auto& xi : randomTangents<S>(256)) {
    Ts.push_back(SE3<S>::exp(xi));
  }
  std::size_t i = 0;
  for (auto _ : state) {  // NOLINT(clang-analyzer-deadcode.DeadStores): Google Benchmark idiom
    benchmark::DoNotOptimize(Ts[i++ & 255].log());
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_SE3Log<float>);
BENCHMARK(BM_SE3Log<double>);

template <typename S>
void BM_SE3Compose(benchmark::State& state) {
  std::vector<SE3<S>> Ts;
  for (const auto& xi : randomTangents<S>(256)) {
    Ts.push_back(SE3<S>::exp(xi));
  }
  std::size_t i = 0;
  for (auto _ : state) {  // NOLINT(clang-analyzer-deadcode.DeadStores): Google Benchmark idiom
    benchmark::DoNotOptimize(Ts[i & 255] * Ts[(i + 1) & 255]);
    ++i;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_SE3Compose<float>);
BENCHMARK(BM_SE3Compose<double>);

CameraSpec benchSpec(CameraModelKind kind) {
  CameraSpec s;
  s.model = kind;
  s.width = kWidth;
  s.height = kHeight;
  switch (kind) {
    case CameraModelKind::Pinhole:
      s.params = {420, 420, 319.5, 239.5};
      break;
    case CameraModelKind::RadTan:
      s.params = {420, 418, 322, 236, -0.28340811, 0.07395907, 0.00019359, 1.76187114e-05};
      break;
    case CameraModelKind::Fov:
      s.params = {343, 343, 319.5, 239.5, 0.898};
      break;
    case CameraModelKind::KannalaBrandt:
      s.params = {240, 240, 319.5, 239.5, 0.0035, 0.0007, -0.002, 0.0002};
      break;
  }
  return s;
}

// Projection of 4096 points in view with the float model reached through visit(), the way a
// tracking loop uses it (one dispatch per loop, inlined projection per point).
void BM_Project(benchmark::State& state, CameraModelKind kind, bool with_jacobian) {
  const CameraF cam = makeCamera(benchSpec(kind))->cast<float>();
  std::mt19937 rng(2);
  std::uniform_real_distribution<float> u(0.0F, kWidth - 1.0F);
  std::uniform_real_distribution<float> v(0.0F, kHeight - 1.0F);
  std::vector<Eigen::Vector3f> pts;
  while (pts.size() < 4096) {
    if (auto b = cam.unproject(Eigen::Vector2f(u(rng), v(rng)))) {
      pts.push_back(3.0F * *b);
    }
  }
  for (auto _ : state) {  // NOLINT(clang-analyzer-deadcode.DeadStores): Google Benchmark idiom
    cam.visit([&](const auto& model) {
      Eigen::Vector2f uv;
      Eigen::Matrix<float, 2, 3> J;
      int in = 0;
      for (const auto& p : pts) {
        in += model.project(p, &uv, with_jacobian ? &J : nullptr) ? 1 : 0;
        benchmark::DoNotOptimize(uv);
      }
      benchmark::DoNotOptimize(in);
    });
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(pts.size()));
}
BENCHMARK_CAPTURE(BM_Project, Pinhole, CameraModelKind::Pinhole, false);
BENCHMARK_CAPTURE(BM_Project, RadTan, CameraModelKind::RadTan, false);
BENCHMARK_CAPTURE(BM_Project, Fov, CameraModelKind::Fov, false);
BENCHMARK_CAPTURE(BM_Project, KannalaBrandt, CameraModelKind::KannalaBrandt, false);
BENCHMARK_CAPTURE(BM_Project, PinholeJacobian, CameraModelKind::Pinhole, true);
BENCHMARK_CAPTURE(BM_Project, RadTanJacobian, CameraModelKind::RadTan, true);
BENCHMARK_CAPTURE(BM_Project, FovJacobian, CameraModelKind::Fov, true);
BENCHMARK_CAPTURE(BM_Project, KannalaBrandtJacobian, CameraModelKind::KannalaBrandt, true);

template <typename T>
void fillRandom(Image<T>& im) {
  std::mt19937 rng(3);
  for (std::size_t i = 0; i < im.pixelCount(); ++i) {
    im.data()[i] = static_cast<T>(rng() & 0xFF);
  }
}

template <typename T>
void BM_Memcpy640x480(benchmark::State& state) {
  Image<T> a(kWidth, kHeight);
  Image<T> b(kWidth, kHeight);
  fillRandom(a);
  for (auto _ : state) {  // NOLINT(clang-analyzer-deadcode.DeadStores): Google Benchmark idiom
    std::memcpy(b.data(), a.data(), a.pixelCount() * sizeof(T));
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(state.iterations() *
                          static_cast<std::int64_t>(a.pixelCount() * sizeof(T)));
}
BENCHMARK(BM_Memcpy640x480<std::uint8_t>);
BENCHMARK(BM_Memcpy640x480<float>);

template <typename In, typename Out>
void BM_Remap640x480(benchmark::State& state) {
  const Rectifier rect = std::move(
      *Rectifier::create(*makeCamera(benchSpec(CameraModelKind::RadTan)), RectifyMode::Crop));
  Image<In> in(kWidth, kHeight);
  fillRandom(in);
  Image<Out> out(rect.width(), rect.height());
  for (auto _ : state) {  // NOLINT(clang-analyzer-deadcode.DeadStores): Google Benchmark idiom
    rect.remap(in.view(), out.view());
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(state.iterations() *
                          static_cast<std::int64_t>(out.pixelCount() * sizeof(Out)));
}
BENCHMARK(BM_Remap640x480<std::uint8_t, std::uint8_t>);
BENCHMARK(BM_Remap640x480<std::uint8_t, float>);
BENCHMARK(BM_Remap640x480<float, float>);

void BM_PyramidBuild640x480(benchmark::State& state) {
  ImageF32 src(kWidth, kHeight);
  fillRandom(src);
  PyramidF32 pyr;
  pyr.allocate(kWidth, kHeight, 5);
  for (auto _ : state) {  // NOLINT(clang-analyzer-deadcode.DeadStores): Google Benchmark idiom
    pyr.build(src.view());
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(state.iterations() *
                          static_cast<std::int64_t>(src.pixelCount() * sizeof(float)));
}
BENCHMARK(BM_PyramidBuild640x480);

}  // namespace
}  // namespace lumaslam

BENCHMARK_MAIN();
