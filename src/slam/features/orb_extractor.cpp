// FAST-9 + rBRIEF on a pyramid (orb_extractor.h).
#include "slam/features/orb_extractor.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>
#include <utility>

namespace lumaslam::features {
namespace {

// The 16-pixel Bresenham circle of radius 3, clockwise from the top (x right, y down).
constexpr std::array<std::array<int, 2>, 16> kCircle = {{{0, -3},
                                                         {1, -3},
                                                         {2, -2},
                                                         {3, -1},
                                                         {3, 0},
                                                         {3, 1},
                                                         {2, 2},
                                                         {1, 3},
                                                         {0, 3},
                                                         {-1, 3},
                                                         {-2, 2},
                                                         {-3, 1},
                                                         {-3, 0},
                                                         {-3, -1},
                                                         {-2, -2},
                                                         {-1, -3}}};

// A non-negative int as an index (computed in int, then widened).
constexpr std::size_t toIndex(int i) {
  return static_cast<std::size_t>(i);
}

// 7-tap Gaussian, sigma 2, in 1/256 (sums to 256).
constexpr std::array<std::uint32_t, 7> kGauss = {18, 34, 49, 54, 49, 34, 18};

// 16-bit rotate right.
constexpr std::uint16_t rotr16(std::uint16_t v, unsigned k) {
  return static_cast<std::uint16_t>((v >> k) | (v << (16U - k)));
}

// Non-zero when a 16-bit circular mask holds 9 contiguous set bits (16-bit lanes only, so that
// a loop over pixels vectorises): bit i of r1 = bits i, i+1 set; r2: i..i+3; r4: i..i+7.
constexpr std::uint16_t arc9(std::uint16_t m) {
  const auto r1 = static_cast<std::uint16_t>(m & rotr16(m, 1));
  const auto r2 = static_cast<std::uint16_t>(r1 & rotr16(r1, 2));
  const auto r4 = static_cast<std::uint16_t>(r2 & rotr16(r2, 4));
  return static_cast<std::uint16_t>(r4 & rotr16(m, 8));
}

constexpr std::uint16_t kStrongBit = 0x8000U;  // score map: passes at fast_threshold
constexpr std::uint16_t kScoreMask = 0x7FFFU;

// FAST-9 on kSegmentChunk pixels from p (reads up to kSegmentChunk - 1 + 3 pixels right of p:
// callers keep that inside the image). out[k] = 0 when pixel k fails the segment test at t (9
// contiguous circle pixels beyond +t or -t), else Rosten's score (the larger of the summed
// excesses over t of the brighter and of the darker circle pixels, >= 1) | kStrongBit when it
// also passes at t + dt. Branch-free in 8- and 16-bit lanes over chunk-local arrays with a
// fixed trip count, so that it vectorises (SSE2/NEON): per circle pixel the excesses
// max(q, v + t) - (v + t) and max(v - t, q) - q (saturated thresholds make both 0 where no
// excess is possible), whose non-zero / > dt bits form the masks that arc9() tests.
constexpr int kSegmentChunk = 64;
void fastChunk(const std::uint8_t* p, const std::array<std::ptrdiff_t, 16>& off, int t, int dt,
               std::array<std::uint16_t, kSegmentChunk>& out) {
  std::array<const std::uint8_t*, 16> q{};
  for (std::size_t i = 0; i < 16; ++i) {
    q[i] = p + off[i];
  }
  const auto t8 = static_cast<std::uint8_t>(t);
  const auto dt8 = static_cast<std::uint8_t>(dt);
  for (int x = 0; x < kSegmentChunk; ++x) {
    const std::uint8_t v = p[x];
    const auto hi = static_cast<std::uint8_t>(v > 255 - t8 ? 255 : v + t8);
    const auto lo = static_cast<std::uint8_t>(v < t8 ? 0 : v - t8);
    std::uint16_t b = 0;   // beyond +t
    std::uint16_t d = 0;   // beyond -t
    std::uint16_t sb = 0;  // beyond +(t + dt)
    std::uint16_t sd = 0;
    std::uint16_t sum_b = 0;
    std::uint16_t sum_d = 0;
    auto tap = [&](auto index) {
      constexpr unsigned kI = decltype(index)::value;
      const std::uint8_t c = q[kI][x];
      const auto eb = static_cast<std::uint8_t>(std::max(c, hi) - hi);
      const auto ed = static_cast<std::uint8_t>(std::max(lo, c) - c);
      b = static_cast<std::uint16_t>(b | (static_cast<std::uint16_t>(eb != 0) << kI));
      d = static_cast<std::uint16_t>(d | (static_cast<std::uint16_t>(ed != 0) << kI));
      sb = static_cast<std::uint16_t>(sb | (static_cast<std::uint16_t>(eb > dt8) << kI));
      sd = static_cast<std::uint16_t>(sd | (static_cast<std::uint16_t>(ed > dt8) << kI));
      sum_b = static_cast<std::uint16_t>(sum_b + eb);
      sum_d = static_cast<std::uint16_t>(sum_d + ed);
    };
    [&]<std::size_t... I>(std::index_sequence<I...> /*unused*/) {
      (tap(std::integral_constant<unsigned, I>{}), ...);
    }
    (std::make_index_sequence<16>{});
    const auto corner = static_cast<std::uint16_t>(arc9(b) | arc9(d));
    const auto strong = static_cast<std::uint16_t>(arc9(sb) | arc9(sd));
    const auto score =
        static_cast<std::uint16_t>(std::max(sum_b, sum_d) | (strong != 0 ? kStrongBit : 0U));
    out[toIndex(x)] = static_cast<std::uint16_t>(corner != 0 ? score : 0U);
  }
}

}  // namespace

Result<void> validate(const OrbConfig& c) {
  auto bad = [](const std::string& what) { return usageError("orb config: " + what); };
  if (c.max_features < 1 || c.max_features > 100000) {
    return bad("max_features must be in [1, 100000], got " + std::to_string(c.max_features));
  }
  if (c.levels < 1 || c.levels > 16) {
    return bad("levels must be in [1, 16], got " + std::to_string(c.levels));
  }
  if (!(c.scale_factor > 1.0F && c.scale_factor <= 2.0F)) {
    return bad("scale_factor must be in (1, 2]");
  }
  if (c.fast_min_threshold < 1 || c.fast_threshold < c.fast_min_threshold ||
      c.fast_threshold > 254) {
    return bad("need 1 <= fast_min_threshold <= fast_threshold <= 254");
  }
  if (c.cell_size < 8 || c.cell_size > 256) {
    return bad("cell_size must be in [8, 256], got " + std::to_string(c.cell_size));
  }
  if (c.edge_margin < BriefPattern::kRadius + 1 || c.edge_margin > 64) {
    return bad("edge_margin must be in [16, 64], got " + std::to_string(c.edge_margin));
  }
  return ok();
}

Result<void> OrbExtractor::configure(int width, int height, const OrbConfig& config,
                                     int feature_capacity) {
  if (auto v = validate(config); !v) {
    return v;
  }
  const int min_side = 2 * config.edge_margin + config.cell_size;
  if (width < min_side || height < min_side || width > 65535 || height > 65535) {
    return usageError("orb extractor: image " + std::to_string(width) + "x" +
                      std::to_string(height) + " too small for the margin and one cell");
  }
  config_ = config;
  width_ = width;
  height_ = height;
  levels_.clear();
  levels_.reserve(static_cast<std::size_t>(config.levels));
  for (int l = 0; l < config.levels; ++l) {
    const double scale = std::pow(static_cast<double>(config.scale_factor), l);
    Level lv;
    lv.scale = static_cast<float>(scale);
    lv.width = static_cast<int>(std::lround(static_cast<double>(width) / scale));
    lv.height = static_cast<int>(std::lround(static_cast<double>(height) / scale));
    if (l > 0 && (lv.width < min_side || lv.height < min_side)) {
      break;
    }
    if (l > 0) {
      const Level& prev = levels_.back();
      const double rx = static_cast<double>(prev.width) / lv.width;
      const double ry = static_cast<double>(prev.height) / lv.height;
      lv.ax = static_cast<float>(static_cast<double>(prev.ax) * rx);
      lv.bx = static_cast<float>(static_cast<double>(prev.ax) * 0.5 * (rx - 1.0) +
                                 static_cast<double>(prev.bx));
      lv.ay = static_cast<float>(static_cast<double>(prev.ay) * ry);
      lv.by = static_cast<float>(static_cast<double>(prev.ay) * 0.5 * (ry - 1.0) +
                                 static_cast<double>(prev.by));
      lv.image.resize(lv.width, lv.height);
      auto table = [](int n_out, int n_in, double r, std::vector<std::int32_t>& idx,
                      std::vector<std::int32_t>& w) {
        idx.resize(static_cast<std::size_t>(n_out));
        w.resize(static_cast<std::size_t>(n_out));
        for (int i = 0; i < n_out; ++i) {
          const double s = std::clamp((i + 0.5) * r - 0.5, 0.0, static_cast<double>(n_in - 1));
          auto i0 = static_cast<int>(std::floor(s));
          auto wi = static_cast<int>(std::lround((s - i0) * 256.0));
          if (i0 >= n_in - 1) {
            i0 = n_in - 2;
            wi = 256;
          }
          idx[static_cast<std::size_t>(i)] = i0;
          w[static_cast<std::size_t>(i)] = wi;
        }
      };
      table(lv.width, prev.width, rx, lv.src_x, lv.w_x);
      table(lv.height, prev.height, ry, lv.src_y, lv.w_y);
      lv.view = lv.image.view();
    }
    if (config.compute_descriptors) {
      lv.smooth.resize(lv.width, lv.height);
    }
    levels_.push_back(std::move(lv));
  }
  // ORB-SLAM's split: budget_l proportional to (1/scale_factor)^l, the rest to the last level.
  const int n_levels = static_cast<int>(levels_.size());
  const double f = 1.0 / static_cast<double>(config.scale_factor);
  double per = config.max_features * (1.0 - f) / (1.0 - std::pow(f, n_levels));
  int assigned = 0;
  for (int l = 0; l < n_levels - 1; ++l) {
    levels_[static_cast<std::size_t>(l)].target = static_cast<int>(std::lround(per));
    assigned += levels_[static_cast<std::size_t>(l)].target;
    per *= f;
  }
  levels_.back().target = std::max(0, config.max_features - assigned);

  // Orientation disc u^2 + v^2 <= r^2 + r (symmetric under 90-degree rotations).
  constexpr int kR = kOrientationRadius;
  umax_.assign(kR + 1, 0);
  for (int v = 0; v <= kR; ++v) {
    int u = 0;
    while ((u + 1) * (u + 1) + v * v <= kR * kR + kR) {
      ++u;
    }
    umax_[static_cast<std::size_t>(v)] = u;
    for (int k = 0; k < static_cast<int>(kDiscRow); ++k) {
      const int du = k - kR;
      const bool inside = du >= -u && du <= u;
      disc_u_[toIndex(v)][toIndex(k)] = static_cast<std::int16_t>(inside ? du : 0);
      disc_1_[toIndex(v)][toIndex(k)] = static_cast<std::int16_t>(inside ? 1 : 0);
    }
  }

  score_.resize(width, height);
  tmp_.resize(width, height);
  // Per-level grid: cells of at least cell_size, grown until there are no more cells than the
  // level's budget, so that the first round (every cell's best corner) spreads the budget over
  // the whole level instead of going to the strongest cells only.
  std::size_t max_cells = 0;
  const int m = config.edge_margin;
  std::size_t max_cand = 0;
  for (Level& lv : levels_) {
    const int rw = lv.width - 2 * m;
    const int rh = lv.height - 2 * m;
    lv.cell = config.cell_size;
    auto cells = [&](int c) { return ((rw + c - 1) / c) * ((rh + c - 1) / c); };
    while (lv.target > 0 && cells(lv.cell) > lv.target && lv.cell < std::max(rw, rh)) {
      ++lv.cell;
    }
    lv.cells_x = (rw + lv.cell - 1) / lv.cell;
    lv.cells_y = (rh + lv.cell - 1) / lv.cell;
    max_cells = std::max(max_cells, static_cast<std::size_t>(lv.cells_x) * lv.cells_y);
    // Suppression survivors are never 8-adjacent (strict one way, non-strict the other), so a
    // region holds at most one per 2x2 block.
    const std::size_t n =
        static_cast<std::size_t>((rw + 1) / 2) * static_cast<std::size_t>((rh + 1) / 2);
    lv.cand.assign(n, {});
    lv.n_cand = 0;
    lv.row_begin.assign(static_cast<std::size_t>(lv.height) + 1, 0);
    max_cand = std::max(max_cand, n);
  }
  cell_count_.resize(max_cells);
  cell_strong_.resize(max_cells);
  cell_begin_.resize(max_cells + 1);
  order_.resize(max_cand);
  round_.resize(max_cells);
  const auto capacity = static_cast<std::size_t>(std::max(config.max_features, feature_capacity));
  features_.resize(capacity);
  // Descriptions per frame: the budget, plus what a guided search looks at around the tracks.
  pool_.resize(std::max<std::size_t>(16 * capacity, 16384));
  pool_count_ = 0;
  count_ = 0;
  detected_ = false;
  return ok();
}

Point2f OrbExtractor::toLevel0(int l, float x, float y) const {
  const Level& lv = levels_[static_cast<std::size_t>(l)];
  return {lv.ax * x + lv.bx, lv.ay * y + lv.by};
}

Point2f OrbExtractor::fromLevel0(int l, float x, float y) const {
  const Level& lv = levels_[static_cast<std::size_t>(l)];
  return {(x - lv.bx) / lv.ax, (y - lv.by) / lv.ay};
}

void OrbExtractor::resizeLevel(int l) {
  Level& lv = levels_[static_cast<std::size_t>(l)];
  const ImageView<const std::uint8_t> src = levels_[static_cast<std::size_t>(l - 1)].view;
  const ImageView<std::uint8_t> dst = lv.image.view();
  const std::int32_t* sx = lv.src_x.data();
  const std::int32_t* wx = lv.w_x.data();
  for (int y = 0; y < lv.height; ++y) {
    const std::int32_t y0 = lv.src_y[static_cast<std::size_t>(y)];
    const std::int32_t wy = lv.w_y[static_cast<std::size_t>(y)];
    const std::uint8_t* r0 = src.row(y0);
    const std::uint8_t* r1 = src.row(y0 + 1);
    std::uint8_t* out = dst.row(y);
    for (int x = 0; x < lv.width; ++x) {
      const std::int32_t x0 = sx[x];
      const std::int32_t w1 = wx[x];
      const std::int32_t w0 = 256 - w1;
      const std::int32_t top = r0[x0] * w0 + r0[x0 + 1] * w1;
      const std::int32_t bot = r1[x0] * w0 + r1[x0 + 1] * w1;
      out[x] = static_cast<std::uint8_t>((top * (256 - wy) + bot * wy + 32768) >> 16);
    }
  }
}

void OrbExtractor::smoothLevel(int l) {
  Level& lv = levels_[static_cast<std::size_t>(l)];
  const int w = lv.width;
  const int h = lv.height;
  const ImageView<const std::uint8_t> src = lv.view;
  const ImageView<std::uint8_t> tmp(tmp_.data(), w, h);
  // Two 8-bit passes (each rounded), so that the sums fit 16 bits (255 * 256) and the inner
  // loops vectorise to 16-bit lanes.
  auto tap = [](std::uint32_t v) { return static_cast<std::uint16_t>(v); };
  // Horizontal: replicated border.
  for (int y = 0; y < h; ++y) {
    const std::uint8_t* in = src.row(y);
    std::uint8_t* out = tmp.row(y);
    auto at = [&](int x) { return static_cast<std::uint32_t>(in[std::clamp(x, 0, w - 1)]); };
    auto edge = [&](int x) {
      std::uint32_t s = 0;
      for (int k = -3; k <= 3; ++k) {
        s += kGauss[toIndex(k + 3)] * at(x + k);
      }
      out[x] = static_cast<std::uint8_t>((s + 128U) >> 8U);
    };
    for (int x = 0; x < std::min(3, w); ++x) {
      edge(x);
    }
    for (int x = 3; x < w - 3; ++x) {
      const auto s = static_cast<std::uint16_t>(
          tap(kGauss[0]) * static_cast<std::uint16_t>(in[x - 3] + in[x + 3]) +
          tap(kGauss[1]) * static_cast<std::uint16_t>(in[x - 2] + in[x + 2]) +
          tap(kGauss[2]) * static_cast<std::uint16_t>(in[x - 1] + in[x + 1]) +
          tap(kGauss[3]) * static_cast<std::uint16_t>(in[x]) + 128U);
      out[x] = static_cast<std::uint8_t>(s >> 8U);
    }
    for (int x = std::max(3, w - 3); x < w; ++x) {
      edge(x);
    }
  }
  // Vertical, rows clamped.
  const ImageView<std::uint8_t> dst = lv.smooth.view();
  for (int y = 0; y < h; ++y) {
    std::array<const std::uint8_t*, 7> r{};
    for (int k = 0; k < 7; ++k) {
      r[static_cast<std::size_t>(k)] = tmp.row(std::clamp(y + k - 3, 0, h - 1));
    }
    const std::uint8_t* r0 = r[0];
    const std::uint8_t* r1 = r[1];
    const std::uint8_t* r2 = r[2];
    const std::uint8_t* r3 = r[3];
    const std::uint8_t* r4 = r[4];
    const std::uint8_t* r5 = r[5];
    const std::uint8_t* r6 = r[6];
    std::uint8_t* out = dst.row(y);
    for (int x = 0; x < w; ++x) {
      const auto s =
          static_cast<std::uint16_t>(tap(kGauss[0]) * static_cast<std::uint16_t>(r0[x] + r6[x]) +
                                     tap(kGauss[1]) * static_cast<std::uint16_t>(r1[x] + r5[x]) +
                                     tap(kGauss[2]) * static_cast<std::uint16_t>(r2[x] + r4[x]) +
                                     tap(kGauss[3]) * static_cast<std::uint16_t>(r3[x]) + 128U);
      out[x] = static_cast<std::uint8_t>(s >> 8U);
    }
  }
}

void OrbExtractor::computeScores(int l) {
  const Level& lv = levels_[static_cast<std::size_t>(l)];
  const ImageView<const std::uint8_t> img = lv.view;
  const ImageView<std::uint16_t> score(score_.data(), lv.width, lv.height);
  const int t = config_.fast_min_threshold;
  const int t_hi = config_.fast_threshold;
  std::array<std::ptrdiff_t, 16> off{};
  for (std::size_t i = 0; i < 16; ++i) {
    off[i] = kCircle[i][1] * img.stride() + kCircle[i][0];
  }
  // Scores on the detection region plus a one-pixel ring for the suppression.
  const int m = config_.edge_margin - 1;
  const int x_begin = m;
  const int x_end = lv.width - m;
  const int n = x_end - x_begin;
  // The exact segment test at t, branch-free over chunks of a row in 8- and 16-bit lanes (it
  // vectorises; chunk-local arrays so that nothing may alias the image): per pixel the 16-bit
  // masks of circle pixels beyond +t and -t, then arc9(). Score and strength only for corners.
  constexpr int kChunk = kSegmentChunk;
  for (int y = m; y < lv.height - m; ++y) {
    std::uint16_t* s = score.row(y) + x_begin;
    for (int x0 = 0; x0 < n; x0 += kChunk) {
      const std::uint8_t* p = img.row(y) + x_begin + x0;
      const int len = std::min(kChunk, n - x0);
      std::array<std::uint16_t, kChunk> row{};
      fastChunk(p, off, t, t_hi - t, row);
      std::copy_n(row.begin(), len, s + x0);
    }
  }
}

void OrbExtractor::collectCandidates(int l) {
  Level& lv = levels_[static_cast<std::size_t>(l)];
  const ImageView<const std::uint16_t> score(score_.data(), lv.width, lv.height);
  const int m = config_.edge_margin;
  std::size_t n = 0;
  Candidate* out = lv.cand.data();
  std::int32_t* row_begin = lv.row_begin.data();
  for (int y = 0; y < std::min(m, lv.height); ++y) {
    row_begin[y] = 0;
  }
  // 3x3 suppression, branch-free over chunks of a row (vectorises), then the survivors:
  // strict against earlier (left/up) neighbours, non-strict against later ones, so that a
  // plateau keeps exactly one.
  constexpr int kChunk = 64;
  const int n_x = lv.width - 2 * m;
  for (int y = m; y < lv.height - m; ++y) {
    row_begin[y] = static_cast<std::int32_t>(n);
    const std::uint16_t* up = score.row(y - 1) + m;
    const std::uint16_t* mid = score.row(y) + m;
    const std::uint16_t* dn = score.row(y + 1) + m;
    for (int x0 = 0; x0 < n_x; x0 += kChunk) {
      const int len = std::min(kChunk, n_x - x0);
      std::array<std::uint8_t, kChunk> keep{};
      for (int x = x0; x < x0 + len; ++x) {
        auto sc = [](const std::uint16_t* r, int i) {
          return static_cast<std::uint16_t>(r[i] & kScoreMask);
        };
        const std::uint16_t s = sc(mid, x);
        auto gt = [s](std::uint16_t o) { return static_cast<std::uint8_t>(s > o); };
        auto ge = [s](std::uint16_t o) { return static_cast<std::uint8_t>(s >= o); };
        keep[toIndex(x - x0)] = static_cast<std::uint8_t>(
            static_cast<std::uint8_t>(s != 0) & gt(sc(up, x - 1)) & gt(sc(up, x)) &
            gt(sc(up, x + 1)) & gt(sc(mid, x - 1)) & ge(sc(mid, x + 1)) & ge(sc(dn, x - 1)) &
            ge(sc(dn, x)) & ge(sc(dn, x + 1)));
      }
      for (int j = 0; j < len; ++j) {
        if (keep[toIndex(j)] == 0) {
          continue;
        }
        const int x = x0 + j;
        Candidate& c = out[n++];
        c.x = static_cast<std::uint16_t>(x + m);
        c.y = static_cast<std::uint16_t>(y);
        c.score = static_cast<std::uint16_t>(mid[x] & kScoreMask);
        c.strong = static_cast<std::uint8_t>((mid[x] & kStrongBit) != 0);
        c.used = 0;
        c.slot = -1;
        c.owner = -1;
      }
    }
  }
  for (int y = std::max(m, lv.height - m); y <= lv.height; ++y) {
    row_begin[y] = static_cast<std::int32_t>(n);
  }
  lv.n_cand = n;
}

int OrbExtractor::selectLevel(int l, int budget, const CellMask* mask) {
  const Level& lv = levels_[static_cast<std::size_t>(l)];
  const int n_cells = lv.cells_x * lv.cells_y;
  const int m = config_.edge_margin;
  const Candidate* cand = lv.cand.data();
  const auto n_cand = static_cast<std::int32_t>(lv.n_cand);
  auto cell_of = [&](const Candidate& c) {
    return ((c.y - m) / lv.cell) * lv.cells_x + (c.x - m) / lv.cell;
  };
  auto blocked = [&](const Candidate& c) {
    if (c.used != 0) {
      return true;
    }
    if (mask == nullptr) {
      return false;
    }
    const Point2f p = toLevel0(l, static_cast<float>(c.x), static_cast<float>(c.y));
    const int cx = std::clamp(static_cast<int>(p.x) / mask->cell, 0, mask->cols - 1);
    const int cy = std::clamp(static_cast<int>(p.y) / mask->cell, 0, mask->rows - 1);
    return mask->blocked[cy * mask->cols + cx] != 0;
  };
  // Eligible corners per cell: a cell keeps its strong ones, or all when it has none.
  std::fill_n(cell_count_.begin(), n_cells, 0);
  std::fill_n(cell_strong_.begin(), n_cells, 0);
  for (std::int32_t i = 0; i < n_cand; ++i) {
    const Candidate& c = cand[i];
    if (blocked(c)) {
      continue;
    }
    const int k = cell_of(c);
    ++cell_count_[toIndex(k)];
    cell_strong_[toIndex(k)] += c.strong;
  }
  std::int32_t acc = 0;
  for (int k = 0; k < n_cells; ++k) {
    cell_begin_[toIndex(k)] = acc;
    acc += cell_strong_[toIndex(k)] > 0 ? cell_strong_[toIndex(k)] : cell_count_[toIndex(k)];
    cell_count_[toIndex(k)] = cell_begin_[toIndex(k)];  // fill cursor from here on
  }
  cell_begin_[toIndex(n_cells)] = acc;
  for (std::int32_t i = 0; i < n_cand; ++i) {
    const Candidate& c = cand[i];
    if (blocked(c)) {
      continue;
    }
    const int k = cell_of(c);
    if (cell_strong_[toIndex(k)] > 0 && c.strong == 0) {
      continue;
    }
    order_[toIndex(cell_count_[toIndex(k)]++)] = i;
  }
  auto cell_size = [&](int c) { return cell_begin_[toIndex(c + 1)] - cell_begin_[toIndex(c)]; };
  // Full rounds: ranks 0..full-1 of every cell fit in the budget.
  int full = 0;
  int taken = 0;
  int partial = 0;  // how many of round `full` are taken
  for (;;) {
    int in_round = 0;
    for (int c = 0; c < n_cells; ++c) {
      in_round += static_cast<int>(cell_size(c) > full);
    }
    if (in_round == 0) {
      break;
    }
    if (taken + in_round > budget) {
      partial = budget - taken;
      break;
    }
    taken += in_round;
    ++full;
  }
  // Only ranks 0..full (the partial round) are needed: sort those to the front of each cell.
  // Ties in score keep the row-major order (deterministic).
  auto better = [&](std::int32_t a, std::int32_t b) {
    return cand[a].score > cand[b].score || (cand[a].score == cand[b].score && a < b);
  };
  for (int c = 0; c < n_cells; ++c) {
    const auto first = order_.begin() + cell_begin_[toIndex(c)];
    const auto last = order_.begin() + cell_begin_[toIndex(c + 1)];
    const auto need = std::min<std::ptrdiff_t>(last - first, full + 1);
    std::partial_sort(first, first + need, last, better);
  }
  // The partial round: the strongest `partial` of the rank-`full` corners.
  std::int32_t cut = std::numeric_limits<std::int32_t>::max();  // corners of that round with a
                                                                // score >= cut are taken
  int ties_allowed = 0;
  if (partial > 0) {
    std::size_t k = 0;
    for (int c = 0; c < n_cells; ++c) {
      if (cell_size(c) > full) {
        round_[k++] = order_[toIndex(cell_begin_[toIndex(c)] + full)];
      }
    }
    auto nth = round_.begin() + (partial - 1);
    std::nth_element(round_.begin(), nth, round_.begin() + static_cast<std::ptrdiff_t>(k), better);
    cut = cand[*nth].score;
    // Corners strictly above the cut are all taken; the rest of the quota goes to ties.
    int above = 0;
    for (std::size_t i = 0; i < k; ++i) {
      above += static_cast<int>(cand[round_[i]].score > cut);
    }
    ties_allowed = partial - above;
  }
  int emitted = 0;
  for (int c = 0; c < n_cells; ++c) {
    const auto begin = static_cast<std::size_t>(cell_begin_[toIndex(c)]);
    const int size = cell_size(c);
    for (int r = 0; r < std::min(size, full); ++r) {
      emitted += static_cast<int>(emit(l, order_[begin + toIndex(r)]) >= 0);
    }
    if (partial > 0 && size > full) {
      const std::int32_t i = order_[begin + toIndex(full)];
      if (cand[i].score > cut) {
        emitted += static_cast<int>(emit(l, i) >= 0);
      } else if (cand[i].score == cut && ties_allowed > 0) {
        --ties_allowed;
        emitted += static_cast<int>(emit(l, i) >= 0);
      }
    }
  }
  return emitted;
}

const OrbExtractor::Described* OrbExtractor::describe(int l, std::int32_t i) {
  Level& lv = levels_[static_cast<std::size_t>(l)];
  Candidate& c = lv.cand[static_cast<std::size_t>(i)];
  if (c.slot >= 0) {
    return &pool_[static_cast<std::size_t>(c.slot)];
  }
  if (pool_count_ >= pool_.size()) {
    return nullptr;
  }
  c.slot = static_cast<std::int32_t>(pool_count_);
  Described& d = pool_[pool_count_++];
  d.angle = orientation(lv.view, c.x, c.y);
  if (config_.compute_descriptors) {
    d.descriptor = describe(lv.smooth.view(), c.x, c.y, d.angle);
  } else {
    d.descriptor = {};
  }
  return &d;
}

std::int32_t OrbExtractor::emit(int l, std::int32_t i) {
  if (count_ >= features_.size()) {
    return -1;
  }
  Level& lv = levels_[static_cast<std::size_t>(l)];
  Candidate& c = lv.cand[static_cast<std::size_t>(i)];
  if (c.used != 0) {
    return -1;
  }
  const Described* d = describe(l, i);
  if (d == nullptr) {
    return -1;
  }
  c.used = 1;
  Feature& f = features_[count_];
  const Point2f p0 = toLevel0(l, static_cast<float>(c.x), static_cast<float>(c.y));
  f.x = p0.x;
  f.y = p0.y;
  f.level = l;
  f.scale = lv.scale;
  f.response = static_cast<float>(c.score);
  f.angle = d->angle;
  f.descriptor = d->descriptor;
  return static_cast<std::int32_t>(count_++);
}

Result<void> OrbExtractor::detect(ImageView<const std::uint8_t> image) {
  if (levels_.empty()) {
    return usageError("orb extractor: extract() before configure()");
  }
  if (image.width() != width_ || image.height() != height_ || image.data() == nullptr) {
    return inputError("orb extractor: image is " + std::to_string(image.width()) + "x" +
                      std::to_string(image.height()) + ", configured for " +
                      std::to_string(width_) + "x" + std::to_string(height_));
  }
  count_ = 0;
  pool_count_ = 0;
  levels_[0].view = image;
  for (int l = 0; l < numLevels(); ++l) {
    if (l > 0) {
      resizeLevel(l);
    }
    if (config_.compute_descriptors) {
      smoothLevel(l);
    }
    computeScores(l);
    collectCandidates(l);
  }
  detected_ = true;
  return ok();
}

int OrbExtractor::select(int budget, const CellMask* mask) {
  if (!detected_ || budget <= 0) {
    return 0;
  }
  // The levels' shares of max_features scaled to `budget`; an unused share carries over.
  const std::size_t before = count_;
  const int n_levels = numLevels();
  int carry = 0;
  int assigned = 0;
  for (int l = 0; l < n_levels; ++l) {
    const Level& lv = levels_[static_cast<std::size_t>(l)];
    int share =
        l + 1 < n_levels
            ? static_cast<int>(static_cast<std::int64_t>(lv.target) * budget / config_.max_features)
            : budget - assigned;
    share = std::max(share, 0);
    assigned += share;
    const int level_budget = share + carry;
    carry = level_budget - selectLevel(l, level_budget, mask);
  }
  return static_cast<int>(count_ - before);
}

Result<std::span<const Feature>> OrbExtractor::extract(ImageView<const std::uint8_t> image) {
  if (auto d = detect(image); !d) {
    return tl::unexpected(d.error());
  }
  select(config_.max_features);
  return features();
}

float OrbExtractor::orientation(ImageView<const std::uint8_t> image, int x, int y) const {
  constexpr int kR = kOrientationRadius;
  // Rows of 32 pixels (u = -15..16) weighted by the disc tables (zero outside the disc), so
  // that the inner loops have a fixed trip count and vectorise; int32 sums cannot overflow
  // (|m10|, |m01| <= 31 * 240 * 255).
  const std::uint8_t* c = image.row(y) + x - kR;
  const std::ptrdiff_t stride = image.stride();
  std::int32_t m10 = 0;
  std::int32_t m01 = 0;
  for (std::size_t k = 0; k < kDiscRow; ++k) {  // centre row
    m10 += disc_u_[0][k] * c[k];
  }
  for (int v = 1; v <= kR; ++v) {
    const std::uint8_t* below = c + v * stride;
    const std::uint8_t* above = c - v * stride;
    const auto& wu = disc_u_[static_cast<std::size_t>(v)];
    const auto& w1 = disc_1_[static_cast<std::size_t>(v)];
    std::int32_t sum_v = 0;
    for (std::size_t k = 0; k < kDiscRow; ++k) {
      const int b = below[k];
      const int a = above[k];
      sum_v += w1[k] * (b - a);
      m10 += wu[k] * (a + b);
    }
    m01 += v * sum_v;
  }
  return std::atan2(static_cast<float>(m01), static_cast<float>(m10));
}

Descriptor OrbExtractor::describe(ImageView<const std::uint8_t> smoothed, int x, int y,
                                  float angle) const {
  const BriefPattern::Table& t = pattern_.steered(BriefPattern::binOf(angle));
  const std::uint8_t* c = smoothed.row(y) + x;
  const std::ptrdiff_t stride = smoothed.stride();
  Descriptor d{};
  for (std::size_t w = 0; w < 4; ++w) {
    std::uint64_t bits = 0;
    for (std::size_t b = 0; b < 64; ++b) {
      const BriefPattern::Offset& p = t[2 * (64 * w + b)];
      const BriefPattern::Offset& q = t[2 * (64 * w + b) + 1];
      const int a = c[p.dy * stride + p.dx];
      const int e = c[q.dy * stride + q.dx];
      bits |= static_cast<std::uint64_t>(a < e) << b;
    }
    d[w] = bits;
  }
  return d;
}

}  // namespace lumaslam::features
