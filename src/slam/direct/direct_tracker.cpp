#include "slam/direct/direct_tracker.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Cholesky>
#include <fmt/format.h>

namespace lumaslam::direct {

namespace {
constexpr std::size_t kMaxHypotheses = 64;
constexpr int kCutoffDoublings = 3;
constexpr double kOutlierFractionToWiden = 0.6;
}  // namespace

Result<void> DirectTracker::configure(const DirectTrackerConfig& config, const Pinhole& camera,
                                      int width, int height) {
  if (config.levels < 1 || config.max_points < 1 || config.huber <= 0.0F ||
      config.outlier_cutoff <= 0.0F || config.refine_hypotheses < 1) {
    return usageError(
        "direct tracker: levels, max_points, huber, outlier_cutoff, "
        "refine_hypotheses must be positive");
  }
  if (camera.fx <= 0.0 || camera.fy <= 0.0) {
    return usageError(fmt::format("direct tracker: focal lengths must be positive (got {}, {})",
                                  camera.fx, camera.fy));
  }
  config_ = config;
  PyramidF32 shape;
  shape.allocate(width, height, config.levels);
  num_levels_ = shape.levels();
  while (num_levels_ > 1 &&
         shape.level(num_levels_ - 1).width() * shape.level(num_levels_ - 1).height() <
             config.min_coarsest_pixels) {
    --num_levels_;
  }
  for (int l = 0; l < num_levels_; ++l) {
    Level& lv = levels_[static_cast<std::size_t>(l)];
    lv.width = shape.level(l).width();
    lv.height = shape.level(l).height();
    lv.k = camera.atLevel(l);
    const auto cells = static_cast<std::size_t>(lv.width) * static_cast<std::size_t>(lv.height);
    lv.points.assign(std::min(cells, static_cast<std::size_t>(config.max_points)), LevelPoint{});
    lv.count = 0;
    lv.sum.assign(cells, 0.0F);
    lv.n.assign(cells, 0.0F);
  }
  ranking_.reserve(kMaxHypotheses);
  return {};
}

void DirectTracker::setReference(const GradientPyramid& ref,
                                 std::span<const ReferencePoint> points) {
  const std::size_t n_in = std::min(points.size(), static_cast<std::size_t>(config_.max_points));
  const float c2 = config_.gradient_weight_c * config_.gradient_weight_c;
  for (int l = 0; l < num_levels_; ++l) {
    Level& lv = levels_[static_cast<std::size_t>(l)];
    std::fill(lv.sum.begin(), lv.sum.end(), 0.0F);
    std::fill(lv.n.begin(), lv.n.end(), 0.0F);
    lv.count = 0;
    const ImageView<const Texel> img = ref.level(l);
    const int r = kPatternRadius + 1;
    for (std::size_t i = 0; i < n_in; ++i) {
      const ReferencePoint& p = points[i];
      if (!(p.idepth > 0.0F)) {
        continue;
      }
      const auto x = static_cast<int>(std::lround(Pinhole::toLevel(p.u, l)));
      const auto y = static_cast<int>(std::lround(Pinhole::toLevel(p.v, l)));
      if (x < r || y < r || x >= lv.width - r || y >= lv.height - r) {
        continue;
      }
      const std::size_t cell = static_cast<std::size_t>(y) * lv.width + x;
      lv.sum[cell] += p.idepth;
      lv.n[cell] += 1.0F;
    }
    // Collect in raster order (deterministic).
    for (int y = r; y < lv.height - r && lv.count < lv.points.size(); ++y) {
      for (int x = r; x < lv.width - r && lv.count < lv.points.size(); ++x) {
        const std::size_t cell = static_cast<std::size_t>(y) * lv.width + x;
        if (lv.n[cell] <= 0.0F) {
          continue;
        }
        LevelPoint& lp = lv.points[lv.count++];
        lp.u = static_cast<float>(x);
        lp.v = static_cast<float>(y);
        lp.idepth = lv.sum[cell] / lv.n[cell];
        for (int j = 0; j < kPatternSize; ++j) {
          const Texel& t = img(x + kPattern[static_cast<std::size_t>(j)][0],
                               y + kPattern[static_cast<std::size_t>(j)][1]);
          lp.host[static_cast<std::size_t>(j)] = t.i;
          lp.weight[static_cast<std::size_t>(j)] = gradientWeight(t, c2);
        }
      }
    }
  }
}

DirectTracker::Evaluation DirectTracker::evaluate(int level, const GradientPyramid& target,
                                                  const SE3d& T, const AffineBrightness& ab,
                                                  const AffinePrior& prior, float cutoff,
                                                  bool jacobians) const {
  const Level& lv = levels_[static_cast<std::size_t>(level)];
  const ImageView<const Texel> img = target.level(level);
  const Eigen::Matrix3f R = T.rotationMatrix().cast<float>();
  const Eigen::Vector3f t = T.translation().cast<float>();
  const auto exp_a = static_cast<float>(std::exp(ab.a));
  const auto b = static_cast<float>(ab.b);
  const float huber = config_.huber;
  Evaluation e;
  e.H.setZero();
  e.g.setZero();
  PixelResidual pr;
  Eigen::Matrix<float, 8, 1> J;
  for (std::size_t i = 0; i < lv.count; ++i) {
    const LevelPoint& p = lv.points[i];
    Eigen::Matrix<float, 8, 8> Hp = Eigen::Matrix<float, 8, 8>::Zero();
    Eigen::Matrix<float, 8, 1> gp = Eigen::Matrix<float, 8, 1>::Zero();
    bool in_view = true;
    double energy = 0.0;
    int inl = 0;
    int outl = 0;
    double inl_sq = 0.0;
    const int j_begin = config_.full_pattern ? 0 : kPatternCentre;
    const int j_end = config_.full_pattern ? kPatternSize : kPatternCentre + 1;
    for (int j = j_begin; j < j_end && in_view; ++j) {
      const auto& o = kPattern[static_cast<std::size_t>(j)];
      in_view = evaluatePixel(
          lv.k, R, t, p.u + static_cast<float>(o[0]), p.v + static_cast<float>(o[1]), p.idepth,
          p.host[static_cast<std::size_t>(j)], exp_a, b, img, kLookupMargin, pr, jacobians);
      if (!in_view) {
        break;
      }
      const float ar = std::abs(pr.r);
      if (ar > cutoff) {
        energy += static_cast<double>(cutoff * cutoff);
        ++outl;
        continue;
      }
      ++inl;
      const auto r2 = static_cast<double>(pr.r * pr.r);
      inl_sq += r2;
      const float gw = p.weight[static_cast<std::size_t>(j)];
      const float w = huberWeight(ar, huber) * gw;
      energy += static_cast<double>(gw) * static_cast<double>(huberEnergy(pr.r, huber));
      if (jacobians) {
        J.head<6>() = pr.d_xi;
        J(6) = pr.d_a;
        J(7) = pr.d_b;
        Hp.noalias() += (w * J) * J.transpose();
        gp += (w * pr.r) * J;
      }
    }
    if (!in_view) {
      continue;  // a point partly outside the image does not count at all
    }
    ++e.points_in_view;
    e.energy += energy;
    e.inliers += inl;
    e.outliers += outl;
    e.residuals += j_end - j_begin;
    e.inlier_sq += inl_sq;
    if (jacobians) {
      e.H += Hp.cast<double>();
      e.g += gp.cast<double>();
    }
  }
  // Brightness prior, scaled with the number of residuals so that it means the same at every
  // level: weight * n * (a - a0)^2.
  const double n = std::max(1, e.residuals);
  const double da = ab.a - prior.mean.a;
  const double db = ab.b - prior.mean.b;
  e.energy += n * (prior.weight_a * da * da + prior.weight_b * db * db);
  if (jacobians) {
    e.H(6, 6) += n * prior.weight_a;
    e.H(7, 7) += n * prior.weight_b;
    e.g(6) += n * prior.weight_a * da;
    e.g(7) += n * prior.weight_b * db;
  }
  return e;
}

DirectTracker::Evaluation DirectTracker::optimizeLevel(int level, const GradientPyramid& target,
                                                       SE3d& T, AffineBrightness& ab,
                                                       const AffinePrior& prior, float& cutoff,
                                                       int& iterations) const {
  Evaluation cur = evaluate(level, target, T, ab, prior, cutoff, true);
  for (int k = 0; k < kCutoffDoublings; ++k) {
    const int counted = cur.inliers + cur.outliers;
    if (counted == 0 || cur.outliers <= kOutlierFractionToWiden * counted) {
      break;
    }
    cutoff *= 2.0F;
    cur = evaluate(level, target, T, ab, prior, cutoff, true);
  }
  double lambda = 0.01;
  const int max_it = config_.iterations[static_cast<std::size_t>(level)];
  for (int it = 0; it < max_it; ++it) {
    ++iterations;
    if (cur.residuals == 0) {
      break;
    }
    Eigen::Matrix<double, 8, 8> A = cur.H;
    for (int d = 0; d < 8; ++d) {
      A(d, d) *= 1.0 + lambda;
      A(d, d) += 1e-9;
    }
    const Eigen::Matrix<double, 8, 1> delta = -A.ldlt().solve(cur.g);
    if (!delta.allFinite()) {
      break;
    }
    const SE3d T_new = SE3d::exp(delta.head<6>()) * T;
    const AffineBrightness ab_new{ab.a + delta(6), ab.b + delta(7)};
    const Evaluation next = evaluate(level, target, T_new, ab_new, prior, cutoff, true);
    // Compare energies over the same set of points: a step that pushes points out of view
    // lowers the sum without fitting better, so compare the mean per point in view.
    const double cur_mean = cur.energy / std::max(1, cur.points_in_view);
    const double next_mean = next.energy / std::max(1, next.points_in_view);
    if (next.points_in_view > 0 && next_mean < cur_mean) {
      T = T_new;
      ab = ab_new;
      cur = next;
      lambda = std::max(1e-6, lambda * 0.5);
      // Converged: the step moves the pose by less than ~10 um / 10 urad and the brightness by
      // less than 1e-4, or the energy per point fell by less than 0.1 %.
      if ((delta.head<6>().norm() < 1e-5 && std::abs(delta(6)) < 1e-4 &&
           std::abs(delta(7)) < 1e-2) ||
          cur_mean - next_mean < 1e-3 * cur_mean) {
        break;
      }
    } else {
      lambda *= 4.0;
      if (lambda > 1e6) {
        break;
      }
    }
  }
  return cur;
}

TrackResult DirectTracker::refine(const GradientPyramid& target, const SE3d& guess,
                                  const AffineBrightness& ab_guess,
                                  const AffinePrior& prior) const {
  TrackResult res;
  SE3d T = guess;
  AffineBrightness ab = ab_guess;
  for (int l = num_levels_ - 1; l >= 0; --l) {
    float cutoff = config_.outlier_cutoff;
    optimizeLevel(l, target, T, ab, prior, cutoff, res.iterations);
  }
  res.T_target_ref = T;
  res.affine = ab;
  // The verdict is taken at the configured cutoff whatever the levels widened it to: a pose
  // that only fits with a doubled cutoff is not a good one.
  const Evaluation verdict =
      evaluate(0, target, T, ab, prior, config_.outlier_cutoff, /*jacobians=*/false);
  res.points_used = verdict.points_in_view;
  const int counted = verdict.inliers + verdict.outliers;
  res.inlier_fraction =
      counted > 0 ? static_cast<float>(verdict.inliers) / static_cast<float>(counted) : 0.0F;
  res.rmse = verdict.inliers > 0 ? std::sqrt(verdict.inlier_sq / verdict.inliers) : 1e9;
  res.ok = res.points_used >= config_.min_points &&
           res.rmse <= static_cast<double>(config_.lost_rmse) &&
           res.inlier_fraction >= config_.min_inlier_fraction;
  return res;
}

AffineBrightness DirectTracker::estimateAffine(const GradientPyramid& target, const SE3d& T) const {
  const int level = num_levels_ - 1;
  const Level& lv = levels_[static_cast<std::size_t>(level)];
  const ImageView<const Texel> img = target.level(level);
  const Eigen::Matrix3f R = T.rotationMatrix().cast<float>();
  const Eigen::Vector3f t = T.translation().cast<float>();
  double sum_t = 0.0;
  double sum_h = 0.0;
  PixelResidual pr;
  for (std::size_t i = 0; i < lv.count; ++i) {
    const LevelPoint& p = lv.points[i];
    if (evaluatePixel(lv.k, R, t, p.u, p.v, p.idepth, p.host[kPatternCentre], 1.0F, 0.0F, img,
                      kLookupMargin, pr, false)) {
      const double h = p.host[kPatternCentre];
      sum_h += h;
      sum_t += static_cast<double>(pr.r) + h;  // r = I_t - I_h with a = b = 0
    }
  }
  if (!(sum_h > 0.0) || !(sum_t > 0.0)) {
    return {};
  }
  return {std::log(sum_t / sum_h), 0.0};
}

TrackResult DirectTracker::track(const GradientPyramid& target, std::span<const SE3d> guesses,
                                 const AffineBrightness& affine_guess, const AffinePrior& prior) {
  TrackResult best;
  if (guesses.empty() || num_levels_ == 0) {
    return best;
  }
  // Rank the guesses by their energy per point in view at the coarsest level after a few
  // iterations there.
  ranking_.clear();
  const int top = num_levels_ - 1;
  // One guess: nothing to rank.
  if (guesses.size() == 1) {
    ranking_.emplace_back(0.0, 0);
  }
  for (std::size_t i = 0; guesses.size() > 1 && i < guesses.size() && i < kMaxHypotheses; ++i) {
    SE3d T = guesses[i];
    AffineBrightness ab = affine_guess;
    float cutoff = config_.outlier_cutoff;
    int it = 0;
    const Evaluation e = optimizeLevel(top, target, T, ab, prior, cutoff, it);
    const double score =
        e.points_in_view > 0 ? e.energy / e.points_in_view : std::numeric_limits<double>::max();
    ranking_.emplace_back(score, static_cast<int>(i));
  }
  // Pairs compare by score, then index: deterministic without stable_sort (which allocates).
  std::sort(ranking_.begin(), ranking_.end());
  const int tries = std::min(config_.refine_hypotheses, static_cast<int>(ranking_.size()));
  for (int k = 0; k < tries; ++k) {
    const int idx = ranking_[static_cast<std::size_t>(k)].second;
    TrackResult r = refine(target, guesses[static_cast<std::size_t>(idx)], affine_guess, prior);
    r.hypothesis = idx;
    if (k == 0 || (r.ok && (!best.ok || r.rmse < best.rmse))) {
      best = r;
    }
    if (best.ok) {
      break;
    }
  }
  return best;
}

TrackResult DirectTracker::trackBest(const GradientPyramid& target, std::span<const SE3d> guesses,
                                     const AffineBrightness& affine_guess,
                                     const AffinePrior& prior) {
  TrackResult best;
  for (std::size_t i = 0; i < guesses.size() && i < kMaxHypotheses && num_levels_ > 0; ++i) {
    TrackResult r = refine(target, guesses[i], affine_guess, prior);
    r.hypothesis = static_cast<int>(i);
    if (i == 0 || (r.ok && (!best.ok || r.rmse < best.rmse))) {
      best = r;
    }
  }
  return best;
}

}  // namespace lumaslam::direct
