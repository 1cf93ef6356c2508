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

void bakeIdentity(CorrectionTables& out) {
  for (std::size_t m = 0; m < out.lut.size(); ++m) {
    out.lut[m] = static_cast<float>(m);
  }
  out.has_vignette = false;
  out.flags = CorrectionIdentity;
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

void rectify(const ImageView<const std::uint8_t>& in, const CorrectionTables& tables, float scale,
             const ImageView<float>& out) {
  // The exposure scale (and the map's fixed-point unit) go into a copy of the LUT: 256
  // multiplies per frame instead of one per pixel.
  std::array<float, 256> lut;  // NOLINT(cppcoreguidelines-pro-type-member-init): filled below
  const float unit = tables.has_vignette ? scale / kInverseVignetteOne : scale;
  for (std::size_t m = 0; m < lut.size(); ++m) {
    lut[m] = tables.lut[m] * unit;
  }
  // Blocks of 8: one 64-bit load of the pixels, eight scalar LUT gathers into a small array,
  // then a multiply loop over contiguous data the compiler vectorises (SSE2/NEON). The gather
  // is the floor of this kernel; there is no portable vector gather.
  constexpr int kBlock = 8;
  const int w = in.width();
  for (int y = 0; y < in.height(); ++y) {
    const std::uint8_t* src = in.row(y);
    float* dst = out.row(y);
    int x = 0;
    if (tables.has_vignette && std::endian::native == std::endian::little) {
      const std::uint16_t* iv = tables.inverse_vignette.view().row(y);
      for (; x + kBlock <= w; x += kBlock) {
        std::uint64_t word = 0;
        std::memcpy(&word, src + x, sizeof(word));
        std::array<float, kBlock> t;  // NOLINT(cppcoreguidelines-pro-type-member-init)
        for (int j = 0; j < kBlock; ++j) {
          // Little-endian byte order of the load: pixel x + j is byte j.
          t[static_cast<std::size_t>(j)] =
              lut[static_cast<std::size_t>((word >> (8U * static_cast<unsigned>(j))) & 0xFFU)];
        }
        for (int j = 0; j < kBlock; ++j) {
          dst[x + j] = t[static_cast<std::size_t>(j)] * static_cast<float>(iv[x + j]);
        }
      }
      for (; x < w; ++x) {
        dst[x] = lut[src[x]] * static_cast<float>(iv[x]);
      }
    } else if (tables.has_vignette) {  // big-endian hosts: the plain loop
      const std::uint16_t* iv = tables.inverse_vignette.view().row(y);
      for (; x < w; ++x) {
        dst[x] = lut[src[x]] * static_cast<float>(iv[x]);
      }
    } else {
      for (; x < w; ++x) {
        dst[x] = lut[src[x]];
      }
    }
  }
}

}  // namespace lumaslam::photometric
