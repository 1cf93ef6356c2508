#include "photometric/correction.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstring>

#include <fmt/format.h>

namespace lumaslam::photometric {

std::uint16_t inverseVignetteEntry(double v) {
  const double e = std::round(static_cast<double>(kInverseVignetteOne) / std::max(v, 1e-9));
  return static_cast<std::uint16_t>(std::clamp(e, 1.0, 65535.0));
}

namespace {
bool clamped(double v) {
  return static_cast<double>(kInverseVignetteOne) / std::max(v, 1e-9) > 65535.0;
}
}  // namespace

double correctionChange(const std::array<float, 256>& g_a, const VignetteModel& v_a,
                        const std::array<float, 256>& g_b, const VignetteModel& v_b) {
  // The variance of d(i) over i = 0 .. n-1.
  const auto variance = [](int n, const auto& d) {
    double s = 0.0;
    double s2 = 0.0;
    for (int i = 0; i < n; ++i) {
      const double v = d(i);
      s += v;
      s2 += v * v;
    }
    const double mean = s / n;
    return std::max(s2 / n - mean * mean, 0.0);
  };
  // Levels 8..247: the dark end's few grey levels of g make a log ratio mostly quantisation.
  constexpr int kLo = 8;
  constexpr int kHi = 247;
  const double var_g = variance(kHi - kLo + 1, [&](int i) {
    const std::size_t m = static_cast<std::size_t>(kLo) + static_cast<std::size_t>(i);
    return std::log(std::max(static_cast<double>(g_b[m]), 1e-12) /
                    std::max(static_cast<double>(g_a[m]), 1e-12));
  });
  // Radii spaced evenly in R^2: equal image area per sample (inside the inscribed circle).
  constexpr int kRadii = 16;
  const double var_v = variance(kRadii, [&](int i) {
    const double r = std::sqrt((i + 0.5) / kRadii);
    return std::log(std::max(v_a(r), 1e-9) / std::max(v_b(r), 1e-9));
  });
  return std::sqrt(var_g + var_v);
}

void bakeIdentity(CorrectionTables& out) {
  for (std::size_t m = 0; m < out.lut.size(); ++m) {
    out.lut[m] = static_cast<float>(m);
  }
  out.has_vignette = false;
  out.flags = CorrectionIdentity;
}

void copyTables(const CorrectionTables& src, CorrectionTables& dst) {
  dst.lut = src.lut;
  dst.has_vignette = src.has_vignette;
  dst.version = src.version;
  dst.flags = src.flags;
  dst.saturated_from = src.saturated_from;
  if (src.has_vignette) {
    copyPixels(src.inverse_vignette.view(), dst.inverse_vignette.view());
  }
}

Result<std::size_t> bake(const Response& response, const VignetteModel* vignette, int width,
                         int height, CorrectionTables& out) {
  if (vignette != nullptr &&
      (out.inverse_vignette.width() != width || out.inverse_vignette.height() != height)) {
    return usageError(fmt::format("photometric bake: vignette map reserved at {}x{}, frames {}x{}",
                                  out.inverse_vignette.width(), out.inverse_vignette.height(),
                                  width, height));
  }
  const auto& g = response.inverseTable();
  for (std::size_t m = 0; m < out.lut.size(); ++m) {
    out.lut[m] = 255.0F * g[m];
  }
  out.has_vignette = vignette != nullptr;
  std::size_t n_clamped = 0;
  if (vignette != nullptr) {
    const RadiusMap radius(width, height);
    for (int y = 0; y < height; ++y) {
      std::uint16_t* row = out.inverse_vignette.view().row(y);
      for (int x = 0; x < width; ++x) {
        const double v = (*vignette)(radius(x, y));
        n_clamped += clamped(v) ? 1 : 0;
        row[x] = inverseVignetteEntry(v);
      }
    }
  }
  out.flags = 0;
  return n_clamped;
}

Result<std::size_t> bakeTables(const std::array<float, 256>& g, const ImageView<const float>& v,
                               CorrectionTables& out) {
  const float lo = g.front();
  const float hi = g.back();
  for (std::size_t m = 1; m < g.size(); ++m) {
    if (!(g[m] > g[m - 1]) || !std::isfinite(g[m])) {
      return inputError(fmt::format("inverse response is not strictly increasing at M = {}", m));
    }
  }
  for (std::size_t m = 0; m < g.size(); ++m) {
    out.lut[m] = 255.0F * (g[m] - lo) / (hi - lo);
  }
  out.has_vignette = !v.empty();
  std::size_t n_clamped = 0;
  if (!v.empty()) {
    if (out.inverse_vignette.width() != v.width() || out.inverse_vignette.height() != v.height()) {
      return usageError(fmt::format("photometric tables: vignette is {}x{}, map reserved at {}x{}",
                                    v.width(), v.height(), out.inverse_vignette.width(),
                                    out.inverse_vignette.height()));
    }
    for (int y = 0; y < v.height(); ++y) {
      const float* src = v.row(y);
      std::uint16_t* dst = out.inverse_vignette.view().row(y);
      for (int x = 0; x < v.width(); ++x) {
        const auto vx = static_cast<double>(src[x]);
        n_clamped += clamped(vx) ? 1 : 0;
        dst[x] = inverseVignetteEntry(vx);
      }
    }
  }
  out.flags = CorrectionFromFile;
  return n_clamped;
}

namespace {

// dst[x] = lut[src[x]] for one row. On little-endian hosts eight pixels come from one 64-bit
// load (pixel x + j is byte j); the scalar gathers are the floor of this kernel, there is no
// portable vector gather.
void gatherRow(const std::uint8_t* src, const std::array<float, 256>& lut, float* dst, int w) {
  constexpr int kBlock = 8;
  int x = 0;
  if constexpr (std::endian::native == std::endian::little) {
    for (; x + kBlock <= w; x += kBlock) {
      std::uint64_t word = 0;
      std::memcpy(&word, src + x, sizeof(word));
      for (int j = 0; j < kBlock; ++j) {
        dst[x + j] =
            lut[static_cast<std::size_t>((word >> (8U * static_cast<unsigned>(j))) & 0xFFU)];
      }
    }
  }
  for (; x < w; ++x) {
    dst[x] = lut[src[x]];
  }
}

}  // namespace

void rectify(const ImageView<const std::uint8_t>& in, const CorrectionTables& tables, float scale,
             const ImageView<float>& out) {
  // The exposure scale (and the map's fixed-point unit) go into a copy of the LUT: 256
  // multiplies per frame instead of one per pixel.
  std::array<float, 256> lut;  // NOLINT(cppcoreguidelines-pro-type-member-init): filled below
  const float map_unit = tables.has_vignette ? 1.0F / kInverseVignetteOne : 1.0F;
  const auto clipped = static_cast<std::size_t>(std::clamp(tables.saturated_from, 0, 256));
  for (std::size_t m = 0; m < lut.size(); ++m) {
    lut[m] = tables.lut[m] * (m < clipped ? scale * map_unit : map_unit);
  }
  // Two passes per row: the gathers write the output row (2.5 kB at 640 px, still in L1), then
  // one contiguous multiply by 1/V that the compiler vectorises (SSE2/NEON). Gathering into a
  // small block and multiplying it right away (the previous form) was 2x slower: the vector
  // reload of eight just-written scalars cannot be store-forwarded and stalls.
  const int w = in.width();
  for (int y = 0; y < in.height(); ++y) {
    float* dst = out.row(y);
    gatherRow(in.row(y), lut, dst, w);
    if (tables.has_vignette) {
      const std::uint16_t* iv = tables.inverse_vignette.view().row(y);
      for (int x = 0; x < w; ++x) {
        dst[x] *= static_cast<float>(iv[x]);
      }
    }
  }
}

}  // namespace lumaslam::photometric
