// Windowed and brute-force descriptor matching (matcher.h).
#include "slam/features/matcher.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>

namespace lumaslam::features {

Result<void> validate(const MatchConfig& c) {
  if (c.max_distance < 0 || c.max_distance > 256) {
    return usageError("match config: max_distance must be in [0, 256], got " +
                      std::to_string(c.max_distance));
  }
  if (!(c.ratio > 0.0F)) {
    return usageError("match config: ratio must be > 0");
  }
  return ok();
}

int rotationBin(float angle_a, float angle_b) {
  constexpr double kTwoPi = 2.0 * std::numbers::pi;
  double d = static_cast<double>(angle_b) - static_cast<double>(angle_a);
  d -= kTwoPi * std::floor(d / kTwoPi);
  auto bin = static_cast<int>(d * Matcher::kRotationBins / kTwoPi);
  return std::clamp(bin, 0, Matcher::kRotationBins - 1);
}

std::array<bool, Matcher::kRotationBins> rotationBinsToKeep(
    const std::array<std::int32_t, Matcher::kRotationBins>& hist) {
  constexpr int kBins = Matcher::kRotationBins;
  std::array<int, 3> top = {-1, -1, -1};
  for (int b = 0; b < kBins; ++b) {
    const std::int32_t v = hist[static_cast<std::size_t>(b)];
    if (top[0] < 0 || v > hist[static_cast<std::size_t>(top[0])]) {
      top = {b, top[0], top[1]};
    } else if (top[1] < 0 || v > hist[static_cast<std::size_t>(top[1])]) {
      top = {top[0], b, top[1]};
    } else if (top[2] < 0 || v > hist[static_cast<std::size_t>(top[2])]) {
      top[2] = b;
    }
  }
  std::array<bool, kBins> keep{};
  const std::int32_t first = hist[static_cast<std::size_t>(top[0])];
  for (std::size_t k = 0; k < 3; ++k) {
    const std::int32_t v = hist[static_cast<std::size_t>(top[k])];
    if (v > 0 && (k == 0 || 10 * v >= first)) {
      keep[static_cast<std::size_t>(top[k])] = true;
    }
  }
  return keep;
}

Result<void> Matcher::configure(int width, int height, int capacity, int grid_cell) {
  if (width <= 0 || height <= 0 || capacity <= 0 || grid_cell <= 0) {
    return usageError("matcher: width, height, capacity and grid cell must be positive");
  }
  width_ = width;
  height_ = height;
  capacity_ = capacity;
  cell_ = grid_cell;
  cells_x_ = (width + grid_cell - 1) / grid_cell;
  cells_y_ = (height + grid_cell - 1) / grid_cell;
  const auto cells = static_cast<std::size_t>(cells_x_) * static_cast<std::size_t>(cells_y_);
  cell_begin_.assign(cells + 1, 0);
  cell_fill_.assign(cells, 0);
  const auto cap = static_cast<std::size_t>(capacity);
  sorted_.assign(cap, 0);
  owner_.assign(cap, -1);
  claims_.assign(cap, {});
  matches_.assign(cap, {});
  claim_count_ = 0;
  count_ = 0;
  return ok();
}

void Matcher::buildGrid(std::span<const Feature> train) {
  std::fill(cell_fill_.begin(), cell_fill_.end(), 0);
  auto cell_of = [&](const Feature& f) {
    const int cx = std::clamp(static_cast<int>(f.x) / cell_, 0, cells_x_ - 1);
    const int cy = std::clamp(static_cast<int>(f.y) / cell_, 0, cells_y_ - 1);
    return static_cast<std::size_t>(cy) * static_cast<std::size_t>(cells_x_) +
           static_cast<std::size_t>(cx);
  };
  for (const Feature& f : train) {
    ++cell_fill_[cell_of(f)];
  }
  std::int32_t acc = 0;
  for (std::size_t c = 0; c < cell_fill_.size(); ++c) {
    cell_begin_[c] = acc;
    acc += cell_fill_[c];
    cell_fill_[c] = cell_begin_[c];
  }
  cell_begin_[cell_fill_.size()] = acc;
  for (std::size_t i = 0; i < train.size(); ++i) {
    sorted_[static_cast<std::size_t>(cell_fill_[cell_of(train[i])]++)] =
        static_cast<std::int32_t>(i);
  }
}

void Matcher::claim(int query, int train, int distance) {
  std::int32_t& o = owner_[static_cast<std::size_t>(train)];
  if (o >= 0) {
    Match& prev = claims_[static_cast<std::size_t>(o)];
    ++stats_.rejected_one_to_one;
    if (distance < prev.distance) {
      prev.query = query;
      prev.distance = distance;
    }
    return;
  }
  o = static_cast<std::int32_t>(claim_count_);
  claims_[claim_count_++] = {query, train, distance};
}

void Matcher::finish(std::span<const Feature> query, std::span<const Feature> train,
                     const MatchConfig& config) {
  // Reset ownership for the next call (only the entries used).
  for (std::size_t i = 0; i < claim_count_; ++i) {
    owner_[static_cast<std::size_t>(claims_[i].train)] = -1;
  }
  count_ = 0;
  if (!config.check_rotation) {
    std::copy_n(claims_.begin(), claim_count_, matches_.begin());
    count_ = claim_count_;
    return;
  }
  hist_.fill(0);
  for (std::size_t i = 0; i < claim_count_; ++i) {
    const Match& m = claims_[i];
    ++hist_[static_cast<std::size_t>(rotationBin(query[static_cast<std::size_t>(m.query)].angle,
                                                 train[static_cast<std::size_t>(m.train)].angle))];
  }
  const std::array<bool, kRotationBins> keep = rotationBinsToKeep(hist_);
  for (std::size_t i = 0; i < claim_count_; ++i) {
    const Match& m = claims_[i];
    const int b = rotationBin(query[static_cast<std::size_t>(m.query)].angle,
                              train[static_cast<std::size_t>(m.train)].angle);
    if (keep[static_cast<std::size_t>(b)]) {
      matches_[count_++] = m;
    } else {
      ++stats_.rejected_rotation;
    }
  }
}

std::span<const Match> Matcher::matchWindowed(std::span<const Feature> query,
                                              std::span<const Feature> train, float radius,
                                              const MatchConfig& config,
                                              std::span<const Point2f> predicted) {
  stats_ = {};
  claim_count_ = 0;
  count_ = 0;
  const auto cap = static_cast<std::size_t>(capacity_);
  if (train.size() > cap || query.size() > cap) {  // a bug in the caller: match what fits
    train = train.first(std::min(train.size(), cap));
    query = query.first(std::min(query.size(), cap));
  }
  const bool use_pred = predicted.size() == query.size();
  buildGrid(train);
  for (std::size_t qi = 0; qi < query.size(); ++qi) {
    const Feature& q = query[qi];
    const float px = use_pred ? predicted[qi].x : q.x;
    const float py = use_pred ? predicted[qi].y : q.y;
    const float r = config.scale_radius_by_level ? radius * q.scale : radius;
    const float r2 = r * r;
    const int cx0 = std::max(0, static_cast<int>(std::floor((px - r) / static_cast<float>(cell_))));
    const int cx1 =
        std::min(cells_x_ - 1, static_cast<int>(std::floor((px + r) / static_cast<float>(cell_))));
    const int cy0 = std::max(0, static_cast<int>(std::floor((py - r) / static_cast<float>(cell_))));
    const int cy1 =
        std::min(cells_y_ - 1, static_cast<int>(std::floor((py + r) / static_cast<float>(cell_))));
    int best = std::numeric_limits<int>::max();
    int second = std::numeric_limits<int>::max();
    int best_idx = -1;
    for (int cy = cy0; cy <= cy1; ++cy) {
      for (int cx = cx0; cx <= cx1; ++cx) {
        const std::size_t c = static_cast<std::size_t>(cy) * static_cast<std::size_t>(cells_x_) +
                              static_cast<std::size_t>(cx);
        for (std::int32_t k = cell_begin_[c]; k < cell_begin_[c + 1]; ++k) {
          const std::int32_t ti = sorted_[static_cast<std::size_t>(k)];
          const Feature& t = train[static_cast<std::size_t>(ti)];
          if (config.max_level_difference >= 0 &&
              std::abs(t.level - q.level) > config.max_level_difference) {
            continue;
          }
          const float dx = t.x - px;
          const float dy = t.y - py;
          if (dx * dx + dy * dy > r2) {
            continue;
          }
          const int d = hammingDistance(q.descriptor, t.descriptor);
          if (d < best) {
            second = best;
            best = d;
            best_idx = ti;
          } else if (d < second) {
            second = d;
          }
        }
      }
    }
    if (best_idx < 0) {
      continue;
    }
    ++stats_.candidates;
    if (best > config.max_distance) {
      ++stats_.rejected_distance;
      continue;
    }
    if (second != std::numeric_limits<int>::max() &&
        static_cast<float>(best) >= config.ratio * static_cast<float>(second)) {
      ++stats_.rejected_ratio;
      continue;
    }
    if (config.one_to_one) {
      claim(static_cast<int>(qi), best_idx, best);
    } else {
      claims_[claim_count_++] = {static_cast<std::int32_t>(qi), best_idx, best};
    }
  }
  finish(query, train, config);
  return matches();
}

std::span<const Match> Matcher::matchAll(std::span<const Feature> query,
                                         std::span<const Feature> train,
                                         const MatchConfig& config) {
  stats_ = {};
  claim_count_ = 0;
  count_ = 0;
  const auto cap = static_cast<std::size_t>(capacity_);
  train = train.first(std::min(train.size(), cap));
  query = query.first(std::min(query.size(), cap));
  for (std::size_t qi = 0; qi < query.size(); ++qi) {
    int best = std::numeric_limits<int>::max();
    int second = std::numeric_limits<int>::max();
    int best_idx = -1;
    for (std::size_t ti = 0; ti < train.size(); ++ti) {
      const int d = hammingDistance(query[qi].descriptor, train[ti].descriptor);
      if (d < best) {
        second = best;
        best = d;
        best_idx = static_cast<int>(ti);
      } else if (d < second) {
        second = d;
      }
    }
    if (best_idx < 0) {
      continue;
    }
    ++stats_.candidates;
    if (best > config.max_distance) {
      ++stats_.rejected_distance;
      continue;
    }
    if (second != std::numeric_limits<int>::max() &&
        static_cast<float>(best) >= config.ratio * static_cast<float>(second)) {
      ++stats_.rejected_ratio;
      continue;
    }
    if (config.one_to_one) {
      claim(static_cast<int>(qi), best_idx, best);
    } else {
      claims_[claim_count_++] = {static_cast<std::int32_t>(qi), best_idx, best};
    }
  }
  finish(query, train, config);
  return matches();
}

}  // namespace lumaslam::features
