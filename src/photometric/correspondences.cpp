#include "photometric/correspondences.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <Eigen/Cholesky>
#include <Eigen/Core>

namespace lumaslam::photometric {
namespace {

enum State : std::uint8_t { StateOk, StateBorder, StateDisplacement, StateDirection };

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

// Lucas-Kanade refinement of (x2, y2): minimises sum (a T(u) + b - I2(x2 + u))^2 over the
// window u in [-R, R]^2, T the frame-1 patch at (x1, y1). False when it leaves the image, does not
// converge, moves too far or keeps a large residual.
bool refinePosition(ImageView<const std::uint8_t> img1, ImageView<const std::uint8_t> img2,
                    float x1, float y1, float& x2, float& y2, const CorrespondenceOptions& o,
                    int margin) {
  const int rr = std::max(o.refine_radius, 1);
  const float x2_0 = x2;
  const float y2_0 = y2;
  double a = 1.0;
  double b = 0.0;
  double rms = 0.0;
  const auto inside = [&](float x, float y) {
    const auto lim = static_cast<float>(rr + margin + 1);
    return x - lim >= 0.0F && y - lim >= 0.0F && x + lim < static_cast<float>(img2.width() - 1) &&
           y + lim < static_cast<float>(img2.height() - 1);
  };
  if (!inside(x1, y1) || !inside(x2, y2)) {
    return false;
  }
  for (int it = 0; it < std::max(o.refine_iterations, 1); ++it) {
    Eigen::Matrix4d H = Eigen::Matrix4d::Zero();
    Eigen::Vector4d g = Eigen::Vector4d::Zero();
    double ss = 0.0;
    for (int dy = -rr; dy <= rr; ++dy) {
      for (int dx = -rr; dx <= rr; ++dx) {
        const auto fx = static_cast<float>(dx);
        const auto fy = static_cast<float>(dy);
        const double t = static_cast<double>(bilinear(img1, x1 + fx, y1 + fy));
        const float px = x2 + fx;
        const float py = y2 + fy;
        const double i2 = static_cast<double>(bilinear(img2, px, py));
        const double gx = 0.5 * static_cast<double>(bilinear(img2, px + 1.0F, py) -
                                                    bilinear(img2, px - 1.0F, py));
        const double gy = 0.5 * static_cast<double>(bilinear(img2, px, py + 1.0F) -
                                                    bilinear(img2, px, py - 1.0F));
        const double r = a * t + b - i2;
        // d r / d(shift x, shift y, a, b)
        const Eigen::Vector4d j(-gx, -gy, t, 1.0);
        H.noalias() += j * j.transpose();
        g.noalias() += j * r;
        ss += r * r;
      }
    }
    const auto side = static_cast<double>((2 * rr + 1) * (2 * rr + 1));
    rms = std::sqrt(ss / side);
    H.diagonal().array() += 1e-6;
    const Eigen::Vector4d step = H.ldlt().solve(-g);
    if (!step.allFinite()) {
      return false;
    }
    x2 += static_cast<float>(step[0]);
    y2 += static_cast<float>(step[1]);
    a += step[2];
    b += step[3];
    if (!inside(x2, y2) ||
        std::hypot(x2 - x2_0, y2 - y2_0) > static_cast<float>(o.refine_max_shift)) {
      return false;
    }
    if (std::abs(step[0]) + std::abs(step[1]) < 1e-3) {
      break;
    }
  }
  return rms <= o.refine_max_residual;
}

}  // namespace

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
  const int r = std::max(options.patch_radius, 0);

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
  // 4.-6. Patches.
  const RadiusMap radius(image1.width(), image1.height());
  const auto side = 2 * static_cast<std::size_t>(r) + 1;
  const std::size_t patch = side * side;
  const bool order_test =
      std::isfinite(k) && k > 0.0 && std::abs(k - 1.0) > options.order_min_ratio_step;
  std::size_t written = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (ws.state[i] != StateOk) {
      continue;
    }
    KeypointMatch m = matches[i];
    // Clipping first at the tracker's position (a saturated patch has nothing to align), then
    // again at the refined one.
    if (clipped(image1, m.x1, m.y1, r, options.black_level, options.saturation_level) ||
        clipped(image2, m.x2, m.y2, r, options.black_level, options.saturation_level)) {
      ++stats.black_or_saturated;
      continue;
    }
    if (options.refine && !refinePosition(image1, image2, m.x1, m.y1, m.x2, m.y2, options, r)) {
      ++stats.refine_failures;
      continue;
    }
    if (clipped(image1, m.x1, m.y1, r, options.black_level, options.saturation_level) ||
        clipped(image2, m.x2, m.y2, r, options.black_level, options.saturation_level)) {
      ++stats.black_or_saturated;
      continue;
    }
    if (order_test) {
      const double rc1 = radius(m.x1, m.y1);
      const double rc2 = radius(m.x2, m.y2);
      if (std::abs(rc1 - rc2) <= options.order_max_radial_change) {
        double s1 = 0.0;
        double s2 = 0.0;
        for (int dy = -r; dy <= r; ++dy) {
          for (int dx = -r; dx <= r; ++dx) {
            s1 += static_cast<double>(
                bilinear(image1, m.x1 + static_cast<float>(dx), m.y1 + static_cast<float>(dy)));
            s2 += static_cast<double>(
                bilinear(image2, m.x2 + static_cast<float>(dx), m.y2 + static_cast<float>(dy)));
          }
        }
        const double diff = (s1 - s2) / static_cast<double>(patch);
        if ((k > 1.0 && diff < -options.order_noise) || (k < 1.0 && diff > options.order_noise)) {
          ++stats.order_contradictions;
          continue;
        }
      }
    }
    if (written + patch > out.size()) {
      ++stats.out_of_capacity;
      continue;
    }
    for (int dy = -r; dy <= r; ++dy) {
      for (int dx = -r; dx <= r; ++dx) {
        const float px1 = m.x1 + static_cast<float>(dx);
        const float py1 = m.y1 + static_cast<float>(dy);
        const float px2 = m.x2 + static_cast<float>(dx);
        const float py2 = m.y2 + static_cast<float>(dy);
        out[written++] =
            PixelPair{bilinear(image1, px1, py1), bilinear(image2, px2, py2),
                      static_cast<float>(radius(px1, py1)), static_cast<float>(radius(px2, py2))};
      }
    }
    ++stats.accepted;
  }
  stats.pairs_written = written;
  return stats;
}

}  // namespace lumaslam::photometric
