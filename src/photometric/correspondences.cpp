#include "photometric/correspondences.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

#include <Eigen/Cholesky>
#include <Eigen/Core>

namespace lumaslam::photometric {
namespace {

enum State : std::uint8_t { StateOk, StateBorder, StateDisplacement, StateDirection };

constexpr int kMaxRadius = 8;  // patch and window radius cap (the sample buffer's size)
constexpr int kMaxSamples = (2 * kMaxRadius + 1) * (2 * kMaxRadius + 1);

// The patch [x - r, x + r] x [y - r, y + r] with its bilinear support inside the image.
bool patchInside(float x, float y, int r, ImageView<const std::uint8_t> img) {
  if (!std::isfinite(x) || !std::isfinite(y)) {
    return false;
  }
  const auto fr = static_cast<float>(r);
  return x - fr >= 0.0F && y - fr >= 0.0F && x + fr < static_cast<float>(img.width() - 1) &&
         y + fr < static_cast<float>(img.height() - 1);
}

float bilinear(ImageView<const std::uint8_t> img, float x, float y) {
  const int x0 = static_cast<int>(x);
  const int y0 = static_cast<int>(y);
  const float wx = x - static_cast<float>(x0);
  const float wy = y - static_cast<float>(y0);
  const std::uint8_t* r0 = img.row(y0) + x0;
  const std::uint8_t* r1 = img.row(y0 + 1) + x0;
  const float top = static_cast<float>(r0[0]) + wx * static_cast<float>(r0[1] - r0[0]);
  const float bottom = static_cast<float>(r1[0]) + wx * static_cast<float>(r1[1] - r1[0]);
  return top + wy * (bottom - top);
}

// Where frame 1's offset (dx, dy) from its keypoint lands in frame 2: x2 + A (dx, dy). A is the
// identity unless the refinement fits a similarity (refine_similarity).
struct Frame2Warp {
  float x = 0.0F;
  float y = 0.0F;
  float a11 = 1.0F;
  float a12 = 0.0F;
  float a21 = 0.0F;
  float a22 = 1.0F;

  [[nodiscard]] float u(float dx, float dy) const { return x + (a11 * dx + a12 * dy); }
  [[nodiscard]] float v(float dx, float dy) const { return y + (a21 * dx + a22 * dy); }
  // How far (in pixels per pixel of frame 1) the window reaches in frame 2.
  [[nodiscard]] float reach() const {
    return std::max(std::abs(a11) + std::abs(a12), std::abs(a21) + std::abs(a22));
  }
};

// Any pixel of the patch's bilinear support black or saturated.
bool clipped(ImageView<const std::uint8_t> img, float x, float y, int r, int lo, int hi) {
  const int x0 = static_cast<int>(x) - r;
  const int y0 = static_cast<int>(y) - r;
  for (int yy = y0; yy <= y0 + 2 * r + 1; ++yy) {
    const std::uint8_t* row = img.row(yy);
    for (int xx = x0; xx <= x0 + 2 * r + 1; ++xx) {
      if (row[xx] <= lo || row[xx] >= hi) {
        return true;
      }
    }
  }
  return false;
}

// Lucas-Kanade refinement of frame 2's window: minimises sum (a T(u) + b - I2(w(u)))^2 over
// u in [-R, R]^2, T the frame-1 patch at (x1, y1), w(u) = x2 + u (a shift) or, with
// Similarity, x2 + A u with A = [[1 + p, -q], [q, 1 + p]] (scale and rotation about the
// keypoint: a feature that moves far radially between two frames ~1 s apart often also changes
// scale, as the camera approached it, and a window matched by a shift alone then pairs pixels
// that are not the same point away from its centre). False when it leaves the image, does not
// converge, moves too far, keeps a large residual, or (Similarity) scales beyond [1/2, 2].
template <bool Similarity>
bool refineWindow(ImageView<const std::uint8_t> img1, ImageView<const std::uint8_t> img2, float x1,
                  float y1, Frame2Warp& w, const CorrespondenceOptions& o, int margin) {
  constexpr int kParams = Similarity ? 6 : 4;  // shift x, shift y, [p, q,] a, b
  using Mat = Eigen::Matrix<double, kParams, kParams>;
  using Vec = Eigen::Matrix<double, kParams, 1>;
  constexpr double kMaxScale = 2.0;
  const int rr = std::max(o.refine_radius, 1);
  const float x2_0 = w.x;
  const float y2_0 = w.y;
  double p = 0.0;
  double q = 0.0;
  double a = 1.0;
  double b = 0.0;
  double rms = 0.0;
  const auto inside = [&](float x, float y, double reach) {
    const auto lim = Similarity ? static_cast<float>(rr * reach + margin + 2)
                                : static_cast<float>(rr + margin + 1);
    return x - lim >= 0.0F && y - lim >= 0.0F && x + lim < static_cast<float>(img2.width() - 1) &&
           y + lim < static_cast<float>(img2.height() - 1);
  };
  if (!inside(x1, y1, 1.0) || !inside(w.x, w.y, kMaxScale)) {
    return false;
  }
  for (int it = 0; it < std::max(o.refine_iterations, 1); ++it) {
    Mat H = Mat::Zero();
    Vec g = Vec::Zero();
    double ss = 0.0;
    const auto c = static_cast<float>(1.0 + p);
    const auto sn = static_cast<float>(q);
    for (int dy = -rr; dy <= rr; ++dy) {
      for (int dx = -rr; dx <= rr; ++dx) {
        const auto fx = static_cast<float>(dx);
        const auto fy = static_cast<float>(dy);
        const double t = static_cast<double>(bilinear(img1, x1 + fx, y1 + fy));
        const float px = Similarity ? w.x + (c * fx - sn * fy) : w.x + fx;
        const float py = Similarity ? w.y + (sn * fx + c * fy) : w.y + fy;
        const double i2 = static_cast<double>(bilinear(img2, px, py));
        const double gx = 0.5 * static_cast<double>(bilinear(img2, px + 1.0F, py) -
                                                    bilinear(img2, px - 1.0F, py));
        const double gy = 0.5 * static_cast<double>(bilinear(img2, px, py + 1.0F) -
                                                    bilinear(img2, px, py - 1.0F));
        const double r = a * t + b - i2;
        Vec j;  // d r / d(parameters)
        if constexpr (Similarity) {
          j << -gx, -gy, -(gx * dx + gy * dy), -(gy * dx - gx * dy), t, 1.0;
        } else {
          j << -gx, -gy, t, 1.0;
        }
        H.noalias() += j * j.transpose();
        g.noalias() += j * r;
        ss += r * r;
      }
    }
    const auto side = static_cast<double>((2 * rr + 1) * (2 * rr + 1));
    rms = std::sqrt(ss / side);
    H.diagonal().array() += 1e-6;
    const Vec step = H.ldlt().solve(-g);
    if (!step.allFinite()) {
      return false;
    }
    w.x += static_cast<float>(step[0]);
    w.y += static_cast<float>(step[1]);
    double moved = std::abs(step[0]) + std::abs(step[1]);
    if constexpr (Similarity) {
      p += step[2];
      q += step[3];
      moved += rr * (std::abs(step[2]) + std::abs(step[3]));  // in pixels at the window's edge
      const double scale = std::hypot(1.0 + p, q);
      if (!(scale >= 1.0 / kMaxScale && scale <= kMaxScale)) {
        return false;
      }
    }
    a += step[kParams - 2];
    b += step[kParams - 1];
    if (!inside(w.x, w.y, kMaxScale) ||
        std::hypot(w.x - x2_0, w.y - y2_0) > static_cast<float>(o.refine_max_shift)) {
      return false;
    }
    if (moved < 1e-3) {
      break;
    }
  }
  w.a11 = static_cast<float>(1.0 + p);
  w.a12 = static_cast<float>(-q);
  w.a21 = static_cast<float>(q);
  w.a22 = static_cast<float>(1.0 + p);
  return rms <= o.refine_max_residual;
}

// Central-difference gradient magnitude (squared) at a sub-pixel position.
float gradient2(ImageView<const std::uint8_t> img, float x, float y) {
  const float gx = 0.5F * (bilinear(img, x + 1.0F, y) - bilinear(img, x - 1.0F, y));
  const float gy = 0.5F * (bilinear(img, x, y + 1.0F) - bilinear(img, x, y - 1.0F));
  return gx * gx + gy * gy;
}

// The bilinear support of (x, y) has a black or saturated pixel.
bool supportClipped(ImageView<const std::uint8_t> img, float x, float y, int lo, int hi) {
  const int x0 = static_cast<int>(x);
  const int y0 = static_cast<int>(y);
  for (int yy = y0; yy <= y0 + 1; ++yy) {
    const std::uint8_t* row = img.row(yy) + x0;
    if (row[0] <= lo || row[0] >= hi || row[1] <= lo || row[1] >= hi) {
      return true;
    }
  }
  return false;
}

// The positions of offset (dx, dy) from frame 1's keypoint in both frames.
struct SamplePoints {
  float x1, y1, x2, y2;
};
SamplePoints samplePoints(const KeypointMatch& m, const Frame2Warp& w, int dx, int dy) {
  const auto fx = static_cast<float>(dx);
  const auto fy = static_cast<float>(dy);
  return {m.x1 + fx, m.y1 + fy, w.u(fx, fy), w.v(fx, fy)};
}

// The sample at offset (dx, dy) from both keypoints (bilinear values, radii).
PixelPair sampleAt(ImageView<const std::uint8_t> img1, ImageView<const std::uint8_t> img2,
                   const KeypointMatch& m, const Frame2Warp& w, int dx, int dy,
                   const RadiusMap& radius) {
  const auto [x1, y1, x2, y2] = samplePoints(m, w, dx, dy);
  return PixelPair{bilinear(img1, x1, y1), bilinear(img2, x2, y2),
                   static_cast<float>(radius(x1, y1)), static_cast<float>(radius(x2, y2))};
}

// Flat sampling: the flattest unclipped pixels of the (2 window + 1)^2 window around the match
// (the larger of the two images' gradients ranks a pixel) into out; returns how many, 0 when
// fewer than flat_min_samples qualify (or, averaging, lie in the median's region). The caller
// checked that the window plus its gradient and bilinear support is inside both images.
std::size_t sampleFlat(ImageView<const std::uint8_t> img1, ImageView<const std::uint8_t> img2,
                       const KeypointMatch& m, const Frame2Warp& w, int window,
                       const CorrespondenceOptions& o, const RadiusMap& radius,
                       std::array<PixelPair, kMaxSamples>& out) {
  struct Candidate {
    float grad2;
    std::int16_t dx;
    std::int16_t dy;
  };
  std::array<Candidate, kMaxSamples> cand{};
  std::size_t n = 0;
  const auto limit = static_cast<float>(o.flat_max_gradient * o.flat_max_gradient);
  for (int dy = -window; dy <= window; ++dy) {
    for (int dx = -window; dx <= window; ++dx) {
      const auto [x1, y1, x2, y2] = samplePoints(m, w, dx, dy);
      const float g = std::max(gradient2(img1, x1, y1), gradient2(img2, x2, y2));
      if (g > limit || supportClipped(img1, x1, y1, o.black_level, o.saturation_level) ||
          supportClipped(img2, x2, y2, o.black_level, o.saturation_level)) {
        continue;
      }
      cand[n++] = {g, static_cast<std::int16_t>(dx), static_cast<std::int16_t>(dy)};
    }
  }
  const std::size_t keep = std::min(n, static_cast<std::size_t>(std::max(o.flat_samples, 1)));
  const auto by_gradient = [](const Candidate& a, const Candidate& b) {
    return a.grad2 < b.grad2 ||
           (a.grad2 == b.grad2 && (a.dy < b.dy || (a.dy == b.dy && a.dx < b.dx)));
  };
  std::partial_sort(cand.begin(), cand.begin() + static_cast<std::ptrdiff_t>(keep),
                    cand.begin() + static_cast<std::ptrdiff_t>(n), by_gradient);
  const auto min_samples = static_cast<std::size_t>(std::max(o.flat_min_samples, 1));
  if (keep < min_samples) {
    return 0;
  }
  for (std::size_t j = 0; j < keep; ++j) {
    out[j] = sampleAt(img1, img2, m, w, cand[j].dx, cand[j].dy, radius);
  }
  if (!o.flat_average) {
    return keep;
  }
  // One sample: the mean of the pixels of the median's flat region.
  std::array<float, kMaxSamples> m1{};
  for (std::size_t j = 0; j < keep; ++j) {
    m1[j] = out[j].m1;
  }
  const auto mid = static_cast<std::ptrdiff_t>(keep / 2);
  std::nth_element(m1.begin(), m1.begin() + mid, m1.begin() + static_cast<std::ptrdiff_t>(keep));
  const double median = static_cast<double>(m1[static_cast<std::size_t>(mid)]);
  double s[4] = {0.0, 0.0, 0.0, 0.0};
  std::size_t used = 0;
  for (std::size_t j = 0; j < keep; ++j) {
    if (std::abs(static_cast<double>(out[j].m1) - median) <= o.flat_spread) {
      s[0] += static_cast<double>(out[j].m1);
      s[1] += static_cast<double>(out[j].m2);
      s[2] += static_cast<double>(out[j].r1);
      s[3] += static_cast<double>(out[j].r2);
      ++used;
    }
  }
  if (used < min_samples) {
    return 0;
  }
  const auto inv = 1.0 / static_cast<double>(used);
  out[0] = PixelPair{static_cast<float>(s[0] * inv), static_cast<float>(s[1] * inv),
                     static_cast<float>(s[2] * inv), static_cast<float>(s[3] * inv)};
  return 1;
}

}  // namespace

CorrespondenceStats& CorrespondenceStats::operator+=(const CorrespondenceStats& o) {
  input += o.input;
  border += o.border;
  displacement_outliers += o.displacement_outliers;
  direction_outliers += o.direction_outliers;
  black_or_saturated += o.black_or_saturated;
  order_contradictions += o.order_contradictions;
  refine_failures += o.refine_failures;
  not_flat += o.not_flat;
  out_of_capacity += o.out_of_capacity;
  accepted += o.accepted;
  pairs_written += o.pairs_written;
  return *this;
}

void CorrespondenceWorkspace::reserve(std::size_t max_matches,
                                      const CorrespondenceOptions& options) {
  state.reserve(max_matches);
  displacement.reserve(max_matches);
  angle.reserve(max_matches);
  const auto blocks = static_cast<std::size_t>(std::max(options.blocks_x, 1)) *
                      static_cast<std::size_t>(std::max(options.blocks_y, 1));
  histogram.reserve(blocks * (static_cast<std::size_t>(std::max(options.angle_bins, 4)) + 1));
  modal.reserve(blocks);
}

std::size_t samplesPerMatch(const CorrespondenceOptions& options) {
  if (options.sample == SampleMode::Flat) {
    return options.flat_average
               ? 1
               : static_cast<std::size_t>(std::clamp(options.flat_samples, 1, kMaxSamples));
  }
  const auto side =
      2 * static_cast<std::size_t>(std::clamp(options.patch_radius, 0, kMaxRadius)) + 1;
  return side * side;
}

CorrespondenceStats filterCorrespondences(std::span<const KeypointMatch> matches,
                                          ImageView<const std::uint8_t> image1,
                                          ImageView<const std::uint8_t> image2, double k,
                                          std::span<PixelPair> out,
                                          const CorrespondenceOptions& options,
                                          CorrespondenceWorkspace* workspace) {
  CorrespondenceStats stats;
  stats.input = matches.size();
  const std::size_t n = matches.size();
  if (n == 0 || image1.empty() || image2.empty()) {
    stats.border = n;
    return stats;
  }
  CorrespondenceWorkspace local;
  CorrespondenceWorkspace& ws = workspace != nullptr ? *workspace : local;
  ws.state.assign(n, StateOk);
  ws.displacement.resize(n);
  ws.angle.resize(n);
  const int r = std::clamp(options.patch_radius, 0, kMaxRadius);

  // 1. Border; displacement statistics over the rest.
  double sum = 0.0;
  double sum2 = 0.0;
  std::size_t inside = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const KeypointMatch& m = matches[i];
    if (!patchInside(m.x1, m.y1, r, image1) || !patchInside(m.x2, m.y2, r, image2)) {
      ws.state[i] = StateBorder;
      ++stats.border;
      continue;
    }
    const float dx = m.x2 - m.x1;
    const float dy = m.y2 - m.y1;
    ws.displacement[i] = std::hypot(dx, dy);
    ws.angle[i] = std::atan2(dy, dx);
    sum += static_cast<double>(ws.displacement[i]);
    sum2 += static_cast<double>(ws.displacement[i]) * static_cast<double>(ws.displacement[i]);
    ++inside;
  }
  // 2. Displacement outliers (needs a few matches for a meaningful sigma).
  if (inside >= 3) {
    const double mean = sum / static_cast<double>(inside);
    const double var = std::max(sum2 / static_cast<double>(inside) - mean * mean, 0.0);
    const double limit = mean + options.sigma_factor * std::sqrt(var);
    for (std::size_t i = 0; i < n; ++i) {
      if (ws.state[i] == StateOk && static_cast<double>(ws.displacement[i]) > limit) {
        ws.state[i] = StateDisplacement;
        ++stats.displacement_outliers;
      }
    }
  }
  // 3. Modal direction per block.
  const int bx = std::max(options.blocks_x, 1);
  const int by = std::max(options.blocks_y, 1);
  const int bins = std::max(options.angle_bins, 4);
  const auto block_of = [&](const KeypointMatch& m) {
    const int ix = std::clamp(
        static_cast<int>(m.x1 * static_cast<float>(bx) / static_cast<float>(image1.width())), 0,
        bx - 1);
    const int iy = std::clamp(
        static_cast<int>(m.y1 * static_cast<float>(by) / static_cast<float>(image1.height())), 0,
        by - 1);
    return static_cast<std::size_t>(iy) * static_cast<std::size_t>(bx) +
           static_cast<std::size_t>(ix);
  };
  const double bin_width = 2.0 * std::numbers::pi / bins;
  const auto bin_of = [&](float angle) {
    const int b = static_cast<int>((static_cast<double>(angle) + std::numbers::pi) / bin_width);
    return static_cast<std::size_t>(std::clamp(b, 0, bins - 1));
  };
  const auto nbins = static_cast<std::size_t>(bins);
  ws.histogram.assign(static_cast<std::size_t>(bx * by) * (nbins + 1), 0);
  const auto moving = [&](std::size_t i) {
    return ws.state[i] == StateOk &&
           static_cast<double>(ws.displacement[i]) >= options.min_motion_px;
  };
  for (std::size_t i = 0; i < n; ++i) {
    if (moving(i)) {
      const std::size_t base = block_of(matches[i]) * (nbins + 1);
      ++ws.histogram[base + bin_of(ws.angle[i])];
      ++ws.histogram[base + nbins];  // moving matches in the block
    }
  }
  const double tolerance = options.angle_tolerance_deg * std::numbers::pi / 180.0;
  // Modal direction per block: centre of the best 3-bin window (NaN: too few moving matches).
  std::vector<double>& modal = ws.modal;
  modal.assign(static_cast<std::size_t>(bx) * static_cast<std::size_t>(by), std::nan(""));
  for (std::size_t blk = 0; blk < modal.size(); ++blk) {
    const std::size_t* h = ws.histogram.data() + blk * (nbins + 1);
    if (h[nbins] < options.min_block_matches) {
      continue;
    }
    std::size_t best = 0;
    std::size_t best_count = 0;
    for (std::size_t b = 0; b < nbins; ++b) {
      const std::size_t c = h[(b + nbins - 1) % nbins] + h[b] + h[(b + 1) % nbins];
      if (c > best_count) {
        best_count = c;
        best = b;
      }
    }
    modal[blk] = (static_cast<double>(best) + 0.5) * bin_width - std::numbers::pi;
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (!moving(i)) {
      continue;
    }
    const double mode = modal[block_of(matches[i])];
    if (std::isnan(mode)) {
      continue;
    }
    double diff = std::abs(static_cast<double>(ws.angle[i]) - mode);
    diff = std::min(diff, 2.0 * std::numbers::pi - diff);
    if (diff > tolerance) {
      ws.state[i] = StateDirection;
      ++stats.direction_outliers;
    }
  }
  // 4.-6. Samples.
  const RadiusMap radius(image1.width(), image1.height());
  const bool order_test =
      std::isfinite(k) && k > 0.0 && std::abs(k - 1.0) > options.order_min_ratio_step;
  const bool flat = options.sample == SampleMode::Flat;
  const int window = std::clamp(options.refine_radius, 1, kMaxRadius);
  std::array<PixelPair, kMaxSamples> buffer{};
  std::size_t written = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (ws.state[i] != StateOk) {
      continue;
    }
    KeypointMatch m = matches[i];
    // Clipping first at the tracker's position (a saturated patch has nothing to align).
    if (clipped(image1, m.x1, m.y1, r, options.black_level, options.saturation_level) ||
        clipped(image2, m.x2, m.y2, r, options.black_level, options.saturation_level)) {
      ++stats.black_or_saturated;
      continue;
    }
    Frame2Warp warp{m.x2, m.y2};
    if (options.refine) {
      const bool refined = options.refine_similarity
                               ? refineWindow<true>(image1, image2, m.x1, m.y1, warp, options, r)
                               : refineWindow<false>(image1, image2, m.x1, m.y1, warp, options, r);
      if (!refined) {
        ++stats.refine_failures;
        continue;
      }
      m.x2 = warp.x;
      m.y2 = warp.y;
    }
    std::size_t count = 0;
    if (flat) {
      const int reach2 = static_cast<int>(std::ceil(static_cast<float>(window) * warp.reach()));
      if (!patchInside(m.x1, m.y1, window + 2, image1) ||
          !patchInside(m.x2, m.y2, std::max(window, reach2) + 2, image2)) {
        ++stats.border;
        continue;
      }
      count = sampleFlat(image1, image2, m, warp, window, options, radius, buffer);
      if (count == 0) {
        ++stats.not_flat;
        continue;
      }
    } else {
      if (clipped(image1, m.x1, m.y1, r, options.black_level, options.saturation_level) ||
          clipped(image2, m.x2, m.y2, r, options.black_level, options.saturation_level)) {
        ++stats.black_or_saturated;
        continue;
      }
      for (int dy = -r; dy <= r; ++dy) {
        for (int dx = -r; dx <= r; ++dx) {
          buffer[count++] = sampleAt(image1, image2, m, warp, dx, dy, radius);
        }
      }
    }
    if (order_test &&
        std::abs(radius(m.x1, m.y1) - radius(m.x2, m.y2)) <= options.order_max_radial_change) {
      double s1 = 0.0;
      double s2 = 0.0;
      for (std::size_t j = 0; j < count; ++j) {
        s1 += static_cast<double>(buffer[j].m1);
        s2 += static_cast<double>(buffer[j].m2);
      }
      const double diff = (s1 - s2) / static_cast<double>(count);
      if ((k > 1.0 && diff < -options.order_noise) || (k < 1.0 && diff > options.order_noise)) {
        ++stats.order_contradictions;
        continue;
      }
    }
    if (written + count > out.size()) {
      ++stats.out_of_capacity;
      continue;
    }
    std::copy_n(buffer.begin(), count, out.begin() + static_cast<std::ptrdiff_t>(written));
    written += count;
    ++stats.accepted;
  }
  stats.pairs_written = written;
  return stats;
}

}  // namespace lumaslam::photometric
