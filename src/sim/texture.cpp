#include "sim/texture.h"

#include <algorithm>
#include <cassert>
#include <cmath>

#include "sim/rng.h"

namespace lumaslam::sim {
namespace {

int wrap(int i, int n) {
  return ((i % n) + n) % n;
}

// Periodic multi-octave value noise in [-1, 1] (roughly), added into `out` with amplitude
// `amp` starting at lattice period `base_period` texels, halving each octave.
void addValueNoise(ImageF32& out, int base_period, int octaves, double amp, double persistence,
                   std::uint64_t seed) {
  const int n = out.width();
  const ImageView<float> view = out.view();
  Rng rng(seed, 0x4E01);
  int period = base_period;
  double a = amp;
  for (int o = 0; o < octaves && period >= 2; ++o) {
    const int cells = std::max(1, n / period);
    std::vector<float> lattice(static_cast<std::size_t>(cells) * static_cast<std::size_t>(cells));
    for (auto& v : lattice) {
      v = static_cast<float>(rng.uniform(-1.0, 1.0));
    }
    const float inv = 1.0F / static_cast<float>(period);
    for (int y = 0; y < n; ++y) {
      const float fy = static_cast<float>(y) * inv;
      const int y0 = static_cast<int>(fy);
      float ty = fy - static_cast<float>(y0);
      ty = ty * ty * (3.0F - 2.0F * ty);
      const std::size_t r0 =
          static_cast<std::size_t>(wrap(y0, cells)) * static_cast<std::size_t>(cells);
      const std::size_t r1 =
          static_cast<std::size_t>(wrap(y0 + 1, cells)) * static_cast<std::size_t>(cells);
      float* row = view.row(y);
      for (int x = 0; x < n; ++x) {
        const float fx = static_cast<float>(x) * inv;
        const int x0 = static_cast<int>(fx);
        float tx = fx - static_cast<float>(x0);
        tx = tx * tx * (3.0F - 2.0F * tx);
        const auto c0 = static_cast<std::size_t>(wrap(x0, cells));
        const auto c1 = static_cast<std::size_t>(wrap(x0 + 1, cells));
        const float top = lattice[r0 + c0] + tx * (lattice[r0 + c1] - lattice[r0 + c0]);
        const float bot = lattice[r1 + c0] + tx * (lattice[r1 + c1] - lattice[r1 + c0]);
        row[x] += static_cast<float>(a) * (top + ty * (bot - top));
      }
    }
    period /= 2;
    a *= persistence;
  }
}

// Radius from p(r) ~ r^-3 on [rmin, rmax] (inverse CDF).
double powerLawRadius(Rng& rng, double rmin, double rmax) {
  const double a = 1.0 / (rmin * rmin);
  const double b = 1.0 / (rmax * rmax);
  return 1.0 / std::sqrt(a - rng.uniform() * (a - b));
}

// Fills a disc (periodic) with value v, with a one-texel anti-aliased rim.
void stampDisc(ImageF32& img, double cx, double cy, double r, float v) {
  const int n = img.width();
  const ImageView<float> view = img.view();
  const int x0 = static_cast<int>(std::floor(cx - r - 1));
  const int x1 = static_cast<int>(std::ceil(cx + r + 1));
  const int y0 = static_cast<int>(std::floor(cy - r - 1));
  const int y1 = static_cast<int>(std::ceil(cy + r + 1));
  for (int y = y0; y <= y1; ++y) {
    float* row = view.row(wrap(y, n));
    const double dy = (y + 0.5) - cy;
    for (int x = x0; x <= x1; ++x) {
      const double dx = (x + 0.5) - cx;
      const double cover = std::clamp(r + 0.5 - std::sqrt(dx * dx + dy * dy), 0.0, 1.0);
      if (cover > 0.0) {
        float& p = row[wrap(x, n)];
        p += static_cast<float>(cover) * (v - p);
      }
    }
  }
}

void stampRect(ImageF32& img, double x0, double y0, double w, double h, float v) {
  const int n = img.width();
  const ImageView<float> view = img.view();
  for (int y = static_cast<int>(std::floor(y0)); y < static_cast<int>(std::ceil(y0 + h)); ++y) {
    const double cy = std::clamp(std::min(y + 1.0, y0 + h) - std::max<double>(y, y0), 0.0, 1.0);
    float* row = view.row(wrap(y, n));
    for (int x = static_cast<int>(std::floor(x0)); x < static_cast<int>(std::ceil(x0 + w)); ++x) {
      const double cx = std::clamp(std::min(x + 1.0, x0 + w) - std::max<double>(x, x0), 0.0, 1.0);
      float& p = row[wrap(x, n)];
      p += static_cast<float>(cx * cy) * (v - p);
    }
  }
}

void deadLeaves(ImageF32& img, double rmin, double rmax, double coverage, double lo, double hi,
                Rng& rng) {
  const double n = img.width();
  // Mean disc area for p(r) ~ r^-3: pi * E[r^2] = pi * ln(rmax/rmin) / (0.5 (rmin^-2 - rmax^-2)).
  const double mean_area = std::numbers::pi * std::log(rmax / rmin) /
                           (0.5 * (1.0 / (rmin * rmin) - 1.0 / (rmax * rmax)));
  const auto count = static_cast<std::size_t>(coverage * n * n / mean_area);
  for (std::size_t i = 0; i < count; ++i) {
    const double r = powerLawRadius(rng, rmin, rmax);
    stampDisc(img, rng.uniform(0, n), rng.uniform(0, n), r,
              static_cast<float>(rng.uniform(lo, hi)));
  }
}

void clampAlbedo(ImageF32& img) {
  float* d = img.data();
  for (std::size_t i = 0; i < img.pixelCount(); ++i) {
    d[i] = std::clamp(d[i], 0.03F, 0.95F);
  }
}

}  // namespace

std::string_view textureKindName(TextureKind kind) {
  switch (kind) {
    case TextureKind::DeadLeaves:
      return "dead_leaves";
    case TextureKind::Noise:
      return "noise";
    case TextureKind::Bricks:
      return "bricks";
    case TextureKind::Tiles:
      return "tiles";
    case TextureKind::Poster:
      return "poster";
    case TextureKind::Plain:
      return "plain";
  }
  return "?";
}

MipTexture::MipTexture(ImageF32 level0) : size_(level0.width()) {
  assert(level0.width() == level0.height() && size_ >= 4 && (size_ & (size_ - 1)) == 0);
  // Box-filtered pyramid in float, stored as 16 bit.
  ImageF32 cur = std::move(level0);
  for (int l = 0;; ++l) {
    const int n = cur.width();
    Level lv;
    lv.mask = static_cast<std::uint32_t>(n - 1);
    lv.scale = 1.0F / static_cast<float>(1 << l);
    lv.bias = -0.5F + 4.0F * static_cast<float>(n);
    lv.texels.resize(cur.pixelCount());
    for (std::size_t i = 0; i < cur.pixelCount(); ++i) {
      lv.texels[i] =
          static_cast<std::uint16_t>(std::lround(std::clamp(cur.data()[i], 0.0F, 1.0F) * 65535.0F));
    }
    levels_.push_back(std::move(lv));
    if (n == 1) {
      break;
    }
    const int h = n / 2;
    ImageF32 next(h, h);
    const ImageView<const float> s = cur.view();
    const ImageView<float> d = next.view();
    for (int y = 0; y < h; ++y) {
      const float* r0 = s.row(2 * y);
      const float* r1 = s.row(2 * y + 1);
      float* out = d.row(y);
      for (int x = 0; x < h; ++x) {
        const std::ptrdiff_t i = 2 * static_cast<std::ptrdiff_t>(x);
        out[x] = 0.25F * (r0[i] + r0[i + 1] + r1[i] + r1[i + 1]);
      }
    }
    cur = std::move(next);
  }
}

ImageF32 generateTexture(TextureKind kind, int size, double texel_m, std::uint64_t seed) {
  ImageF32 img(size, size);
  Rng rng(seed, static_cast<std::uint64_t>(kind) + 1);
  const double mm = 0.001 / texel_m;  // texels per millimetre
  switch (kind) {
    case TextureKind::DeadLeaves: {
      img.fill(0.5F);
      deadLeaves(img, std::max(1.5, 5 * mm), std::max(8.0, 400 * mm), 4.0, 0.08, 0.9, rng);
      addValueNoise(img, std::max(2, size / 64), 5, 0.03, 0.6, seed);
      break;
    }
    case TextureKind::Noise: {
      img.fill(0.45F);
      addValueNoise(img, std::max(4, size / 4), 9, 0.14, 0.72, seed);
      break;
    }
    case TextureKind::Bricks: {
      const double bw = 240 * mm;
      const double bh = 70 * mm;
      const double mortar = std::max(1.0, 10 * mm);
      img.fill(0.75F);  // mortar
      const int rows = static_cast<int>(std::ceil(size / bh));
      const int cols = static_cast<int>(std::ceil(size / bw)) + 1;
      for (int r = 0; r < rows; ++r) {
        const double offset = (r % 2 == 0) ? 0.0 : 0.5 * bw;
        for (int c = 0; c < cols; ++c) {
          const auto v = static_cast<float>(std::clamp(rng.normal(0.38, 0.08), 0.15, 0.65));
          stampRect(img, c * bw + offset + mortar / 2, r * bh + mortar / 2, bw - mortar,
                    bh - mortar, v);
        }
      }
      addValueNoise(img, std::max(2, size / 128), 5, 0.06, 0.6, seed);
      break;
    }
    case TextureKind::Tiles: {
      const double tw = 300 * mm;
      const double grout = std::max(1.0, 6 * mm);
      img.fill(0.3F);
      const int cells = static_cast<int>(std::ceil(size / tw));
      for (int r = 0; r < cells; ++r) {
        for (int c = 0; c < cells; ++c) {
          const float base = ((r + c) % 2 == 0) ? 0.7F : 0.5F;
          stampRect(img, c * tw + grout / 2, r * tw + grout / 2, tw - grout, tw - grout,
                    base + static_cast<float>(rng.normal(0.0, 0.04)));
        }
      }
      addValueNoise(img, std::max(2, size / 32), 7, 0.08, 0.65, seed);
      break;
    }
    case TextureKind::Poster: {
      img.fill(0.85F);
      for (int i = 0; i < 60; ++i) {
        const double w = rng.uniform(80, 500) * mm;
        const double h = rng.uniform(80, 500) * mm;
        stampRect(img, rng.uniform(0, size), rng.uniform(0, size), w, h,
                  static_cast<float>(rng.uniform(0.05, 0.9)));
      }
      deadLeaves(img, std::max(1.5, 10 * mm), std::max(8.0, 150 * mm), 0.5, 0.05, 0.95, rng);
      // Text-like bars: lines of short dark dashes.
      for (int i = 0; i < 120; ++i) {
        const double x = rng.uniform(0, size);
        const double y = rng.uniform(0, size);
        const double h = std::max(1.5, rng.uniform(6, 14) * mm);
        double cx = x;
        const int words = 2 + static_cast<int>(rng.below(6));
        for (int k = 0; k < words; ++k) {
          const double w = rng.uniform(15, 60) * mm;
          stampRect(img, cx, y, w, h, 0.08F);
          cx += w + rng.uniform(6, 12) * mm;
        }
      }
      break;
    }
    case TextureKind::Plain: {
      img.fill(0.62F);
      addValueNoise(img, std::max(4, size / 2), 3, 0.008, 0.5, seed);
      break;
    }
  }
  clampAlbedo(img);
  return img;
}

}  // namespace lumaslam::sim
