// Frame-to-frame feature tracks (feature_tracker.h).
#include "slam/features/feature_tracker.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>

namespace lumaslam::features {

Result<void> validate(const TrackerConfig& c) {
  if (auto v = validate(c.orb); !v) {
    return v;
  }
  if (auto v = validate(c.match); !v) {
    return v;
  }
  if (!(c.search_radius > 0.0F) || !(c.guided_radius > 0.0F) || c.search_radius > 255.0F ||
      c.guided_radius > 255.0F || c.probe_tracks < 0 || c.max_tracks < 1 || c.new_track_cell < 1 ||
      c.max_tracks_per_cell < 1 || c.max_tracks_per_cell > 65535) {
    return usageError(
        "tracker config: search_radius and guided_radius must be in (0, 255], probe_tracks >= 0, "
        "max_tracks, new_track_cell and max_tracks_per_cell positive");
  }
  return ok();
}

Result<void> FeatureTracker::configure(int width, int height, const TrackerConfig& config) {
  if (auto v = validate(config); !v) {
    return v;
  }
  // Features of one frame: the continued tracks' plus up to max_features new ones.
  if (auto v = extractor_.configure(width, height, config.orb,
                                    config.max_tracks + config.orb.max_features);
      !v) {
    return v;
  }
  config_ = config;
  const auto n_tracks = static_cast<std::size_t>(config.max_tracks);
  tracks_.assign(n_tracks, {});
  next_.assign(n_tracks, {});
  claims_.assign(n_tracks, {});
  probed_.assign(n_tracks, 0);
  dx_.assign(n_tracks, 0.0F);
  dy_.assign(n_tracks, 0.0F);
  order_.assign(static_cast<std::size_t>(config.max_tracks) +
                    static_cast<std::size_t>(config.orb.max_features),
                0);
  cells_x_ = (width + config.new_track_cell - 1) / config.new_track_cell;
  cells_y_ = (height + config.new_track_cell - 1) / config.new_track_cell;
  const auto cells = static_cast<std::size_t>(cells_x_) * static_cast<std::size_t>(cells_y_);
  occupancy_.assign(cells, 0);
  blocked_.assign(cells, 0);
  count_ = 0;
  motion_x_ = 0.0F;
  motion_y_ = 0.0F;
  stats_ = {};
  return ok();
}

void FeatureTracker::reset() {
  count_ = 0;
  motion_x_ = 0.0F;
  motion_y_ = 0.0F;
}

std::size_t FeatureTracker::cellOf(float x, float y) const {
  const int cx = std::clamp(static_cast<int>(x) / config_.new_track_cell, 0, cells_x_ - 1);
  const int cy = std::clamp(static_cast<int>(y) / config_.new_track_cell, 0, cells_y_ - 1);
  return static_cast<std::size_t>(cy) * static_cast<std::size_t>(cells_x_) +
         static_cast<std::size_t>(cx);
}

FeatureTracker::Claim FeatureTracker::search(std::size_t i, int level, float px, float py,
                                             float radius) {
  using Candidate = OrbExtractor::Candidate;
  const Point2f c = extractor_.fromLevel0(level, px, py);
  const std::span<const Candidate> cands = extractor_.candidates(level);
  const int h = extractor_.levelHeight(level);
  const int y0 = std::max(0, static_cast<int>(std::ceil(c.y - radius)));
  const int y1 = std::min(h - 1, static_cast<int>(std::floor(c.y + radius)));
  const float r2 = radius * radius;
  const Descriptor& ref = tracks_[i].descriptor;
  int best = std::numeric_limits<int>::max();
  int second = std::numeric_limits<int>::max();
  std::int32_t best_idx = -1;
  for (int y = y0; y <= y1; ++y) {
    const float dy = static_cast<float>(y) - c.y;
    const float rem = r2 - dy * dy;
    if (rem < 0.0F) {
      continue;
    }
    const float half = std::sqrt(rem);
    const float x_lo = c.x - half;
    const float x_hi = c.x + half;
    const auto row_end = cands.begin() + extractor_.rowBegin(level, y + 1);
    auto it =
        std::lower_bound(cands.begin() + extractor_.rowBegin(level, y), row_end, x_lo,
                         [](const Candidate& a, float v) { return static_cast<float>(a.x) < v; });
    for (; it != row_end && static_cast<float>(it->x) <= x_hi; ++it) {
      const auto idx = static_cast<std::int32_t>(it - cands.begin());
      const OrbExtractor::Described* d = extractor_.describe(level, idx);
      if (d == nullptr) {
        continue;
      }
      const int dist = hammingDistance(ref, d->descriptor);
      if (dist < best) {
        second = best;
        best = dist;
        best_idx = idx;
      } else if (dist < second) {
        second = dist;
      }
    }
  }
  Claim out;
  out.distance = best;
  if (best_idx < 0) {
    out.distance = -1;  // nothing in reach
    return out;
  }
  if (best > config_.match.max_distance) {
    out.distance = -2;
    return out;
  }
  if (second != std::numeric_limits<int>::max() &&
      static_cast<float>(best) >= config_.match.ratio * static_cast<float>(second)) {
    out.distance = -3;
    return out;
  }
  out.level = level;
  out.candidate = best_idx;
  return out;
}

void FeatureTracker::searchTrack(std::size_t i, float px, float py, float radius) {
  const int level = tracks_[i].level;
  Claim c = search(i, level, px, py, radius);
  const int why = c.distance;
  if (c.level < 0 && config_.search_adjacent_levels) {
    for (const int l : {level - 1, level + 1}) {
      if (l < 0 || l >= extractor_.numLevels()) {
        continue;
      }
      const Claim a = search(i, l, px, py, radius);
      if (a.level >= 0 && (c.level < 0 || a.distance < c.distance)) {
        c = a;
      }
    }
  }
  if (c.level < 0) {
    stats_.rejected_distance += static_cast<int>(why == -2);
    stats_.rejected_ratio += static_cast<int>(why == -3);
    return;
  }
  claim(i, c);
}

void FeatureTracker::claim(std::size_t i, const Claim& c) {
  OrbExtractor::Candidate& cand =
      extractor_.mutableCandidates(c.level)[static_cast<std::size_t>(c.candidate)];
  if (cand.owner >= 0) {
    ++stats_.rejected_one_to_one;
    Claim& other = claims_[static_cast<std::size_t>(cand.owner)];
    if (c.distance >= other.distance) {
      return;
    }
    other = {};
  }
  cand.owner = static_cast<std::int32_t>(i);
  claims_[i] = c;
}

Result<std::span<const Track>> FeatureTracker::track(ImageView<const std::uint8_t> image) {
  if (auto d = extractor_.detect(image); !d) {
    return tl::unexpected(d.error());
  }
  stats_ = {};
  for (int l = 0; l < extractor_.numLevels(); ++l) {
    stats_.candidates += static_cast<int>(extractor_.candidates(l).size());
  }
  const float mx = config_.predict_motion ? motion_x_ : 0.0F;
  const float my = config_.predict_motion ? motion_y_ : 0.0F;

  // Stage 1: the probe, wide windows around last position + the previous frame's motion.
  std::fill_n(claims_.begin(), count_, Claim{});
  std::fill_n(probed_.begin(), count_, 0);
  const std::size_t n_probe = std::min(count_, static_cast<std::size_t>(config_.probe_tracks));
  std::size_t n_disp = 0;
  if (n_probe > 0) {
    const std::size_t stride = count_ / n_probe;
    for (std::size_t k = 0; k < n_probe; ++k) {
      const std::size_t i = k * stride;
      probed_[i] = 1;
      searchTrack(i, tracks_[i].x + mx, tracks_[i].y + my, config_.search_radius);
    }
    for (std::size_t k = 0; k < n_probe; ++k) {
      const std::size_t i = k * stride;
      const Claim& c = claims_[i];
      if (c.level < 0) {
        continue;
      }
      const OrbExtractor::Candidate& cand =
          extractor_.candidates(c.level)[static_cast<std::size_t>(c.candidate)];
      const Point2f p = extractor_.toLevel0(c.level, cand.x, cand.y);
      dx_[n_disp] = p.x - tracks_[i].x;
      dy_[n_disp] = p.y - tracks_[i].y;
      ++n_disp;
    }
  }
  // Stage 2: every other track, narrow windows around the probe's motion.
  float gx = mx;
  float gy = my;
  if (config_.predict_motion && n_disp >= 8) {
    const auto mid = static_cast<std::ptrdiff_t>(n_disp / 2);
    const auto end = static_cast<std::ptrdiff_t>(n_disp);
    std::nth_element(dx_.begin(), dx_.begin() + mid, dx_.begin() + end);
    std::nth_element(dy_.begin(), dy_.begin() + mid, dy_.begin() + end);
    gx = dx_[static_cast<std::size_t>(mid)];
    gy = dy_[static_cast<std::size_t>(mid)];
  }
  stats_.predicted_dx = gx;
  stats_.predicted_dy = gy;
  for (std::size_t i = 0; i < count_; ++i) {
    if (probed_[i] == 0) {
      searchTrack(i, tracks_[i].x + gx, tracks_[i].y + gy, config_.guided_radius);
    }
  }

  // Rotation consistency over all claims.
  std::array<bool, Matcher::kRotationBins> keep{};
  keep.fill(true);
  auto bin_of = [&](std::size_t i) {  // claimed candidates are described
    const Claim& c = claims_[i];
    return rotationBin(tracks_[i].angle, extractor_.describe(c.level, c.candidate)->angle);
  };
  if (config_.match.check_rotation) {
    std::array<std::int32_t, Matcher::kRotationBins> hist{};
    for (std::size_t i = 0; i < count_; ++i) {
      if (claims_[i].level >= 0) {
        ++hist[static_cast<std::size_t>(bin_of(i))];
      }
    }
    keep = rotationBinsToKeep(hist);
  }

  // Continue the claimed tracks.
  std::fill(occupancy_.begin(), occupancy_.end(), 0);
  std::size_t n = 0;
  for (std::size_t i = 0; i < count_; ++i) {
    const Claim& c = claims_[i];
    if (c.level < 0) {
      continue;
    }
    if (config_.match.check_rotation && !keep[static_cast<std::size_t>(bin_of(i))]) {
      ++stats_.rejected_rotation;
      continue;
    }
    const std::int32_t fi = extractor_.emit(c.level, c.candidate);
    if (fi < 0) {
      continue;
    }
    const Feature& f = extractor_.features()[static_cast<std::size_t>(fi)];
    const Track& old = tracks_[i];
    Track& t = next_[n];
    t = old;
    t.age = old.age + 1;
    t.x = f.x;
    t.y = f.y;
    t.angle = f.angle;
    t.level = f.level;
    t.feature = fi;
    if (config_.refresh_descriptor) {
      t.descriptor = f.descriptor;
    }
    dx_[n] = f.x - old.x;
    dy_[n] = f.y - old.y;
    ++occupancy_[cellOf(f.x, f.y)];
    ++n;
  }
  stats_.tracked = static_cast<int>(n);
  stats_.lost = static_cast<int>(count_ - n);

  // Motion prediction for the next frame: the median displacement (robust to outliers).
  if (config_.predict_motion && n >= 8) {
    const auto mid = static_cast<std::ptrdiff_t>(n / 2);
    std::nth_element(dx_.begin(), dx_.begin() + mid, dx_.begin() + static_cast<std::ptrdiff_t>(n));
    std::nth_element(dy_.begin(), dy_.begin() + mid, dy_.begin() + static_cast<std::ptrdiff_t>(n));
    motion_x_ = dx_[static_cast<std::size_t>(mid)];
    motion_y_ = dy_[static_cast<std::size_t>(mid)];
  } else {
    motion_x_ = 0.0F;
    motion_y_ = 0.0F;
  }

  // New tracks: fill the budget outside the full cells, strongest first, into cells with room.
  const auto max_tracks = static_cast<std::size_t>(config_.max_tracks);
  const auto first = static_cast<std::int32_t>(extractor_.features().size());
  if (n < max_tracks) {
    for (std::size_t k = 0; k < occupancy_.size(); ++k) {
      blocked_[k] = static_cast<std::uint8_t>(occupancy_[k] >= config_.max_tracks_per_cell);
    }
    const CellMask mask{blocked_.data(), config_.new_track_cell, cells_x_, cells_y_};
    extractor_.select(std::min(config_.orb.max_features, static_cast<int>(max_tracks - n)), &mask);
  }
  const std::span<const Feature> feats = extractor_.features();
  std::size_t n_free = 0;
  for (auto i = first; i < static_cast<std::int32_t>(feats.size()); ++i) {
    order_[n_free++] = i;
  }
  std::sort(order_.begin(), order_.begin() + static_cast<std::ptrdiff_t>(n_free),
            [&](std::int32_t a, std::int32_t b) {
              const float ra = feats[static_cast<std::size_t>(a)].response;
              const float rb = feats[static_cast<std::size_t>(b)].response;
              return ra > rb || (ra == rb && a < b);
            });
  for (std::size_t k = 0; k < n_free && n < max_tracks; ++k) {
    const std::int32_t fi = order_[k];
    const Feature& f = feats[static_cast<std::size_t>(fi)];
    std::uint16_t& occ = occupancy_[cellOf(f.x, f.y)];
    if (occ >= config_.max_tracks_per_cell) {
      continue;
    }
    ++occ;
    Track& t = next_[n++];
    t.track_id = next_id_++;
    if (next_id_ == 0) {
      overflowed_ = true;
    }
    t.age = 1;
    t.x = f.x;
    t.y = f.y;
    t.angle = f.angle;
    t.level = f.level;
    t.feature = fi;
    t.descriptor = f.descriptor;
    ++stats_.added;
  }
  stats_.features = static_cast<int>(feats.size());
  stats_.described = extractor_.described();
  std::swap(tracks_, next_);
  count_ = n;
  return tracks();
}

}  // namespace lumaslam::features
