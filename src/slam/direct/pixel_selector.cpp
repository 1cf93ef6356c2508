#include "slam/direct/pixel_selector.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

namespace lumaslam::direct {

namespace {
constexpr int kHistBins = 50;  // |grad| histogram up to 50 grey levels / px (clamped above)
constexpr int kMinCell = 2;

// Index of (row, col) in a row-major grid `stride` wide.
std::size_t at(int row, int stride, int col) {
  return static_cast<std::size_t>(row) * static_cast<std::size_t>(stride) +
         static_cast<std::size_t>(col);
}
}  // namespace

Result<void> PixelSelector::configure(int width, int height, const SelectorConfig& config) {
  if (width < 16 || height < 16) {
    return usageError(fmt::format("point selection: image {}x{} too small", width, height));
  }
  if (config.target < 1 || config.block < 4 || config.passes < 1 || config.border < 2 ||
      config.coarse_factor <= 0.0F || config.coarse_factor > 1.0F) {
    return usageError(
        "point selection: target >= 1, block >= 4, passes >= 1, border >= 2, "
        "coarse_factor in (0, 1] expected");
  }
  config_ = config;
  width_ = width;
  height_ = height;
  blocks_x_ = (width + config.block - 1) / config.block;
  blocks_y_ = (height + config.block - 1) / config.block;
  grad_.resize(width, height);
  threshold_.assign(at(blocks_y_, blocks_x_, 0), 0.0F);
  scratch_.assign(threshold_.size(), 0.0F);
  hist_.assign(kHistBins + 1, 0U);
  taken_.assign(at(height / kMinCell + 1, width / kMinCell + 1, 0), 0U);
  return {};
}

void PixelSelector::computeGradients(const ImageView<const float>& image) {
  const ImageView<float> g = grad_.view();
  for (int y = 0; y < height_; ++y) {
    float* out = g.row(y);
    if (y == 0 || y == height_ - 1) {
      std::fill(out, out + width_, 0.0F);
      continue;
    }
    const float* r = image.row(y);
    const float* up = image.row(y - 1);
    const float* down = image.row(y + 1);
    out[0] = 0.0F;
    out[width_ - 1] = 0.0F;
    for (int x = 1; x < width_ - 1; ++x) {
      const float dx = 0.5F * (r[x + 1] - r[x - 1]);
      const float dy = 0.5F * (down[x] - up[x]);
      out[x] = std::sqrt(dx * dx + dy * dy);
    }
  }
}

void PixelSelector::computeThresholds() {
  const int b = config_.block;
  for (int by = 0; by < blocks_y_; ++by) {
    for (int bx = 0; bx < blocks_x_; ++bx) {
      std::fill(hist_.begin(), hist_.end(), 0U);
      std::uint32_t n = 0;
      for (int y = by * b; y < std::min(height_, (by + 1) * b); ++y) {
        const float* g = grad_.view().row(y);
        for (int x = bx * b; x < std::min(width_, (bx + 1) * b); ++x) {
          ++hist_[static_cast<std::size_t>(std::min(kHistBins, static_cast<int>(g[x])))];
          ++n;
        }
      }
      // Median bin (its upper edge, in grey levels / px).
      std::uint32_t acc = 0;
      int median = kHistBins;
      for (int i = 0; i <= kHistBins; ++i) {
        acc += hist_[static_cast<std::size_t>(i)];
        if (2 * acc >= n) {
          median = i + 1;
          break;
        }
      }
      scratch_[at(by, blocks_x_, bx)] = static_cast<float>(median) + config_.gradient_offset;
    }
  }
  for (int by = 0; by < blocks_y_; ++by) {
    for (int bx = 0; bx < blocks_x_; ++bx) {
      float sum = 0.0F;
      int n = 0;
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const int x = bx + dx;
          const int y = by + dy;
          if (x >= 0 && y >= 0 && x < blocks_x_ && y < blocks_y_) {
            sum += scratch_[at(y, blocks_x_, x)];
            ++n;
          }
        }
      }
      threshold_[at(by, blocks_x_, bx)] = sum / static_cast<float>(n);
    }
  }
}

int PixelSelector::selectWithCell(int pot, std::span<const float> corners_xy,
                                  std::span<Candidate> out, SelectionStats& stats) {
  const int cells_x = (width_ + pot - 1) / pot;
  const int cells_y = (height_ + pot - 1) / pot;
  std::fill(taken_.begin(), taken_.begin() + static_cast<std::ptrdiff_t>(at(cells_y, cells_x, 0)),
            0U);
  const int lo = config_.border;
  const int hi_x = width_ - config_.border;
  const int hi_y = height_ - config_.border;
  const float cf = config_.coarse_factor;
  std::size_t n = 0;
  stats = {};
  stats.cell = pot;

  for (std::size_t c = 0; c + 1 < corners_xy.size() && n < out.size(); c += 2) {
    const float x = corners_xy[c];
    const float y = corners_xy[c + 1];
    const int ix = static_cast<int>(std::lround(x));
    const int iy = static_cast<int>(std::lround(y));
    if (ix < lo || iy < lo || ix >= hi_x || iy >= hi_y) {
      continue;
    }
    std::uint8_t& t = taken_[at(iy / pot, cells_x, ix / pot)];
    if (t != 0U) {
      continue;
    }
    t = 1U;
    out[n++] = {x, y, grad_.view()(ix, iy), CandidateKind::Corner,
                static_cast<std::int32_t>(c / 2)};
    ++stats.corners;
  }

  struct Best {
    float g = 0.0F;
    int x = -1;
    int y = -1;
  };
  const auto emit = [&](const Best& b, CandidateKind kind) {
    if (b.x >= 0 && n < out.size()) {
      out[n++] = {static_cast<float>(b.x), static_cast<float>(b.y), b.g, kind, -1};
      if (kind == CandidateKind::GradientCoarse) {
        ++stats.coarse;
      }
    }
  };
  // Super cells of 4 pot, split into 2x2 mid cells of 2 pot, each into 2x2 fine cells of pot.
  const int super = 4 * pot;
  for (int sy = 0; sy < height_; sy += super) {
    for (int sx = 0; sx < width_; sx += super) {
      Best best_super;
      bool super_has = false;
      for (int my = sy; my < std::min(height_, sy + super); my += 2 * pot) {
        for (int mx = sx; mx < std::min(width_, sx + super); mx += 2 * pot) {
          Best best_mid;
          bool mid_has = false;
          for (int cy = my; cy < std::min(height_, my + 2 * pot); cy += pot) {
            for (int cx = mx; cx < std::min(width_, mx + 2 * pot); cx += pot) {
              const std::size_t cell = at(cy / pot, cells_x, cx / pot);
              const bool corner_here = taken_[cell] != 0U;
              mid_has = mid_has || corner_here;
              Best best_fine;
              for (int y = std::max(cy, lo); y < std::min({cy + pot, hi_y}); ++y) {
                const float* g = grad_.view().row(y);
                const float* thr_row = threshold_.data() +
                                       static_cast<std::ptrdiff_t>((y / config_.block) * blocks_x_);
                for (int x = std::max(cx, lo); x < std::min(cx + pot, hi_x); ++x) {
                  const float thr = thr_row[x / config_.block];
                  const float v = g[x];
                  if (v > thr && v > best_fine.g) {
                    best_fine = {v, x, y};
                  }
                  if (v > thr * cf && v > best_mid.g) {
                    best_mid = {v, x, y};
                  }
                  if (v > thr * cf * cf && v > best_super.g) {
                    best_super = {v, x, y};
                  }
                }
              }
              if (!corner_here && best_fine.x >= 0) {
                emit(best_fine, CandidateKind::Gradient);
                taken_[cell] = 1U;
                mid_has = true;
              }
            }
          }
          if (!mid_has && best_mid.x >= 0) {
            emit(best_mid, CandidateKind::GradientCoarse);
            mid_has = true;
          }
          super_has = super_has || mid_has;
        }
      }
      if (!super_has) {
        emit(best_super, CandidateKind::GradientCoarse);
      }
    }
  }
  stats.selected = static_cast<int>(n);
  return static_cast<int>(n);
}

int PixelSelector::select(const ImageView<const float>& image, std::span<const float> corners_xy,
                          std::span<Candidate> out, SelectionStats* stats) {
  computeGradients(image);
  computeThresholds();
  const int target = std::min(config_.target, static_cast<int>(out.size()));
  // Start from the cell that would hold `target` points if every cell had one; most cells of
  // a textured image do, so the first pass lands close.
  int pot = std::max(
      kMinCell,
      static_cast<int>(std::lround(std::sqrt(static_cast<double>(width_) * height_ / target))));
  SelectionStats s;
  int n = 0;
  for (int pass = 0; pass < config_.passes; ++pass) {
    n = selectWithCell(pot, corners_xy, out, s);
    s.passes = pass + 1;
    const double ratio = static_cast<double>(n) / target;
    if (ratio > 0.8 && ratio < 1.25) {
      break;
    }
    int next = static_cast<int>(std::lround(pot * std::sqrt(std::max(ratio, 1e-3))));
    if (next == pot) {
      next += ratio > 1.0 ? 1 : -1;
    }
    next = std::max(kMinCell, next);
    if (next == pot || pass + 1 == config_.passes) {
      break;
    }
    pot = next;
  }
  // Too many after the last pass: keep an evenly spaced subset (order is spatial).
  if (n > target) {
    int kept = 0;
    for (int i = 0; i < n; ++i) {
      if ((static_cast<std::int64_t>(i) * target) / n !=
          (static_cast<std::int64_t>(i + 1) * target) / n) {
        out[static_cast<std::size_t>(kept++)] = out[static_cast<std::size_t>(i)];
      }
    }
    n = kept;
    s.selected = n;
    s.corners = 0;
    s.coarse = 0;
    for (int i = 0; i < n; ++i) {
      s.corners += out[static_cast<std::size_t>(i)].kind == CandidateKind::Corner ? 1 : 0;
      s.coarse += out[static_cast<std::size_t>(i)].kind == CandidateKind::GradientCoarse ? 1 : 0;
    }
  }
  if (stats != nullptr) {
    *stats = s;
  }
  return n;
}

}  // namespace lumaslam::direct
