#include "slam/direct/window.h"

#include <algorithm>
#include <bit>
#include <cmath>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

namespace lumaslam::direct {

namespace {

// First row of a keyframe slot's parameters in the window system.
Eigen::Index offset(int slot) {
  return static_cast<Eigen::Index>(slot) * kFrameDims;
}
constexpr double kLambdaMin = 1e-5;
constexpr double kHppFloor = 1e-8;
}  // namespace

double OptimizeStats::rmseAfter() const {
  return residuals > 0 ? std::sqrt(energy_after / (static_cast<double>(residuals) * kPatternSize))
                       : 0.0;
}

Result<void> Window::configure(const WindowConfig& config, const Pinhole& camera, int width,
                               int height) {
  if (config.max_keyframes < 2 || config.max_keyframes > kMaxWindow) {
    return usageError(fmt::format("window: max_keyframes must be in [2, {}] (got {})", kMaxWindow,
                                  config.max_keyframes));
  }
  if (config.max_points < 1 || config.huber <= 0.0F || config.outlier_energy <= 0.0F ||
      config.iterations < 1 || config.levels < 1) {
    return usageError(
        "window: max_points, huber, outlier_energy, iterations and levels must be positive");
  }
  config_ = config;
  camera_ = camera;
  width_ = width;
  height_ = height;
  for (auto& p : pyramids_) {
    p.allocate(width, height, config.levels);
  }
  const auto n = static_cast<std::size_t>(config.max_points);
  points_.assign(n, WindowPoint{});
  backup_idepth_.assign(n, 0.0F);
  hpp_.assign(n, 0.0);
  bp_.assign(n, 0.0);
  hfp_.assign(n, Eigen::Matrix<double, kWindowDims, 1>::Zero());
  touched_.assign(n, 0);
  point_energy_.assign(n, 0.0);
  backup_hpp_.assign(n, 0.0);
  backup_bp_.assign(n, 0.0);
  backup_hfp_.assign(n, Eigen::Matrix<double, kWindowDims, 1>::Zero());
  backup_touched_.assign(n, 0);
  reset();
  return {};
}

void Window::reset() {
  for (auto& f : frames_) {
    f = WindowKeyframeState{};
  }
  count_ = 0;
  newest_ = -1;
  fixed_slot_ = -1;
  ever_had_keyframe_ = false;
  num_points_ = 0;
  prior_active_ = false;
  prior_hessian_.setZero();
  prior_b_.setZero();
  prior_has_x0_.fill(false);
}

int Window::addKeyframe(std::int64_t id, const SE3d& T_cw, const AffineBrightness& affine) {
  if (count_ >= config_.max_keyframes) {
    return -1;
  }
  int slot = -1;
  for (int s = 0; s < kMaxWindow; ++s) {
    if (!frames_[static_cast<std::size_t>(s)].used) {
      slot = s;
      break;
    }
  }
  if (slot < 0) {
    return -1;
  }
  WindowKeyframeState& f = frames_[static_cast<std::size_t>(slot)];
  f.used = true;
  f.id = id;
  f.T_cw = T_cw;
  f.affine = affine;
  order_[static_cast<std::size_t>(count_++)] = slot;
  newest_ = slot;
  if (!ever_had_keyframe_) {
    fixed_slot_ = slot;  // the gauge
    ever_had_keyframe_ = true;
  }
  // Every existing point gets a residual into the new keyframe (dropped at the first
  // linearisation when it does not see it).
  for (std::size_t i = 0; i < num_points_; ++i) {
    points_[i].active[static_cast<std::size_t>(slot)] = 1;
  }
  prior_has_x0_[static_cast<std::size_t>(slot)] = false;
  return slot;
}

bool Window::addPoint(int slot, float u, float v, float idepth) {
  if (num_points_ >= points_.size() || !(idepth > 0.0F)) {
    return false;
  }
  const int r = kPatternRadius + 1;
  const ImageView<const Texel> img = pyramids_[static_cast<std::size_t>(slot)].level(0);
  const auto x = static_cast<int>(std::lround(u));
  const auto y = static_cast<int>(std::lround(v));
  if (x < r || y < r || x >= img.width() - r || y >= img.height() - r) {
    return false;
  }
  WindowPoint& p = points_[num_points_];
  p = WindowPoint{};
  p.host = static_cast<std::uint8_t>(slot);
  p.u = static_cast<float>(x);
  p.v = static_cast<float>(y);
  p.idepth = idepth;
  samplePattern(p);
  for (int s = 0; s < kMaxWindow; ++s) {
    p.active[static_cast<std::size_t>(s)] =
        (s != slot && frames_[static_cast<std::size_t>(s)].used) ? 1 : 0;
  }
  ++num_points_;
  return true;
}

int Window::pointsSeenIn(int slot, int target) const {
  int n = 0;
  for (std::size_t i = 0; i < num_points_; ++i) {
    if (points_[i].host == slot && points_[i].active[static_cast<std::size_t>(target)] != 0) {
      ++n;
    }
  }
  return n;
}

void Window::computePairs() {
  for (int h = 0; h < kMaxWindow; ++h) {
    const WindowKeyframeState& fh = frames_[static_cast<std::size_t>(h)];
    if (!fh.used) {
      continue;
    }
    const SE3d T_hw_inv = fh.T_cw.inverse();
    for (int t = 0; t < kMaxWindow; ++t) {
      const WindowKeyframeState& ft = frames_[static_cast<std::size_t>(t)];
      if (!ft.used || t == h) {
        continue;
      }
      Pair& p = pairs_[static_cast<std::size_t>(h)][static_cast<std::size_t>(t)];
      p.T_th = ft.T_cw * T_hw_inv;
      p.R = p.T_th.rotationMatrix().cast<float>();
      p.t = p.T_th.translation().cast<float>();
      const double ea = std::exp(ft.affine.a - fh.affine.a);
      p.exp_a = static_cast<float>(ea);
      p.b_h = static_cast<float>(fh.affine.b);
      p.b = static_cast<float>(ft.affine.b - ea * fh.affine.b);
      p.adj = p.T_th.adjoint();
      // Relative (xi_th, ar, br) -> the target's and the host's parameters.
      // Pixel projection of a host pixel (u, v, 1) at inverse depth rho:
      // K R K^-1 (u, v, 1) + rho K t (homogeneous).
      {
        Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
        K(0, 0) = camera_.fx;
        K(1, 1) = camera_.fy;
        K(0, 2) = camera_.cx;
        K(1, 2) = camera_.cy;
        p.K_rki = (K * p.T_th.rotationMatrix() * K.inverse()).cast<float>();
        p.Kt = (K * p.T_th.translation()).cast<float>();
      }
      p.A_t.setIdentity();
      p.A_t(7, 6) = -ea * fh.affine.b;
      p.A_h.setZero();
      p.A_h.topLeftCorner<6, 6>() = -p.adj;
      p.A_h(6, 6) = -1.0;
      p.A_h(7, 6) = ea * fh.affine.b;
      p.A_h(7, 7) = -ea;
    }
  }
}

Window::Linearization Window::linearize(bool build, bool drop, bool only_host, int host_slot) {
  Linearization lin;
  if (build) {
    H_.setZero();
    b_.setZero();
    for (auto& row : pair_hessian_) {
      for (auto& m : row) {
        m.setZero();
      }
    }
    for (auto& row : pair_b_) {
      for (auto& v : row) {
        v.setZero();
      }
    }
  }
  const float huber = config_.huber;
  const double penalty =
      static_cast<double>(kPatternSize) * static_cast<double>(config_.outlier_energy);
  using Mat8 = Eigen::Matrix<double, 8, 8>;
  using Vec8 = Eigen::Matrix<double, 8, 1>;
  for (std::size_t i = 0; i < num_points_; ++i) {
    if (only_host && points_[i].host != host_slot) {
      continue;
    }
    point_energy_[i] = 0.0;
    hpp_[i] = 0.0;
    bp_[i] = 0.0;
    touched_[i] = 0;
    if (build) {
      hfp_[i].setZero();
    }
  }
  // Target-major order: one keyframe image at a time is read (they do not all fit in cache;
  // point-major order made the texel loads the bottleneck).
  for (int t = 0; t < kMaxWindow; ++t) {
    if (!frames_[static_cast<std::size_t>(t)].used) {
      continue;
    }
    for (std::size_t i = 0; i < num_points_; ++i) {
      WindowPoint& p = points_[i];
      if ((only_host && p.host != host_slot) || p.active[static_cast<std::size_t>(t)] == 0) {
        continue;
      }
      const int h = p.host;
      double& hpp = hpp_[i];
      double& bp = bp_[i];
      std::uint8_t& touched = touched_[i];
      double& point_energy = point_energy_[i];
      const Pair& pair = pairs_[static_cast<std::size_t>(h)][static_cast<std::size_t>(t)];
      const ImageView<const Texel> img = pyramids_[static_cast<std::size_t>(t)].level(0);
      // Geometry at the pattern centre (DSO's approximation: the pattern's pixels share the
      // centre's projection Jacobian; only their image gradients differ), so per pixel only the
      // 2-D gradient terms are summed and the 8x8 system is formed once per residual.
      const Eigen::Vector3f xh(
          static_cast<float>((static_cast<double>(p.u) - camera_.cx) / camera_.fx),
          static_cast<float>((static_cast<double>(p.v) - camera_.cy) / camera_.fy), 1.0F);
      const Eigen::Vector3f X = pair.R * xh / p.idepth + pair.t;
      bool in_view = X.z() > 1e-6F;
      double e = 0.0;
      // Sums over the pattern: w g g^T, w g da, w g, w da^2, w da, w, w g r, w da r, w r.
      float s_gxx = 0.0F, s_gxy = 0.0F, s_gyy = 0.0F;
      float s_gxa = 0.0F, s_gya = 0.0F, s_gx = 0.0F, s_gy = 0.0F;
      float s_aa = 0.0F, s_a = 0.0F, s_w = 0.0F;
      float s_gxr = 0.0F, s_gyr = 0.0F, s_ar = 0.0F, s_r = 0.0F;
      const float fx = static_cast<float>(camera_.fx);
      const float fy = static_cast<float>(camera_.fy);
      const float w_img = static_cast<float>(img.width()) - 1.0F - kLookupMargin;
      const float h_img = static_cast<float>(img.height()) - 1.0F - kLookupMargin;
      for (int j = 0; j < kPatternSize && in_view; ++j) {
        const auto& o = kPattern[static_cast<std::size_t>(j)];
        const Eigen::Vector3f pj =
            pair.K_rki * Eigen::Vector3f(p.u + static_cast<float>(o[0]),
                                         p.v + static_cast<float>(o[1]), 1.0F) +
            pair.Kt * p.idepth;
        if (pj.z() <= 1e-6F) {
          in_view = false;
          break;
        }
        const float u = pj.x() / pj.z();
        const float v = pj.y() / pj.z();
        if (!(u >= kLookupMargin && v >= kLookupMargin && u < w_img && v < h_img)) {
          in_view = false;
          break;
        }
        const Texel s = sampleBilinear(img, u, v);
        const float hi = p.intensity[static_cast<std::size_t>(j)];
        const float r = s.i - (pair.exp_a * hi + pair.b);
        const float ar = std::abs(r);
        const float gw = p.weight[static_cast<std::size_t>(j)];
        e += static_cast<double>(gw) * static_cast<double>(huberEnergy(ar, huber));
        if (build) {
          const float w = gw * huberWeight(ar, huber);
          const float gx = s.dx * fx;  // d I / d(normalised x) scale folded in below
          const float gy = s.dy * fy;
          const float da = -pair.exp_a * hi;
          s_gxx += w * gx * gx;
          s_gxy += w * gx * gy;
          s_gyy += w * gy * gy;
          s_gxa += w * gx * da;
          s_gya += w * gy * da;
          s_gx += w * gx;
          s_gy += w * gy;
          s_aa += w * da * da;
          s_a += w * da;
          s_w += w;
          s_gxr += w * gx * r;
          s_gyr += w * gy * r;
          s_ar += w * da * r;
          s_r += w * r;
        }
      }
      Eigen::Matrix<float, 8, 8> Hr = Eigen::Matrix<float, 8, 8>::Zero();
      Eigen::Matrix<float, 8, 1> hr_rho = Eigen::Matrix<float, 8, 1>::Zero();
      Eigen::Matrix<float, 8, 1> br = Eigen::Matrix<float, 8, 1>::Zero();
      float h_rr = 0.0F;
      float b_r = 0.0F;
      if (build && in_view) {
        // d(normalised projection)/dX at the centre: rows (1/z, 0, -x/z^2), (0, 1/z, -y/z^2);
        // the gradients above carry fx, fy.
        const float iz = 1.0F / X.z();
        const float xn = X.x() * iz;
        const float yn = X.y() * iz;
        Eigen::Matrix<float, 2, 6> Jg;  // d(pixel/f)/d(xi) for left perturbation
        const Eigen::Vector3f ju(iz, 0.0F, -xn * iz);
        const Eigen::Vector3f jv(0.0F, iz, -yn * iz);
        Jg.block<1, 3>(0, 0) = ju.transpose();
        Jg.block<1, 3>(1, 0) = jv.transpose();
        Jg.block<1, 3>(0, 3) = X.cross(ju).transpose();
        Jg.block<1, 3>(1, 3) = X.cross(jv).transpose();
        const Eigen::Vector3f dx_drho = -(X - pair.t) / p.idepth;
        const Eigen::Vector2f Jr(ju.dot(dx_drho), jv.dot(dx_drho));
        Eigen::Matrix2f S;
        S << s_gxx, s_gxy, s_gxy, s_gyy;
        const Eigen::Vector2f S_ga(s_gxa, s_gya);
        const Eigen::Vector2f Sg(s_gx, s_gy);
        const Eigen::Vector2f S_gr(s_gxr, s_gyr);
        // J = [g^T Jg, da, -1] per pixel; rho: g^T Jr.
        Hr.topLeftCorner<6, 6>() = Jg.transpose() * S * Jg;
        Hr.block<6, 1>(0, 6) = Jg.transpose() * S_ga;
        Hr.block<6, 1>(0, 7) = -(Jg.transpose() * Sg);
        Hr(6, 6) = s_aa;
        Hr(6, 7) = -s_a;
        Hr(7, 7) = s_w;
        Hr.block<1, 6>(6, 0) = Hr.block<6, 1>(0, 6).transpose();
        Hr.block<1, 6>(7, 0) = Hr.block<6, 1>(0, 7).transpose();
        Hr(7, 6) = Hr(6, 7);
        br.head<6>() = Jg.transpose() * S_gr;
        br(6) = s_ar;
        br(7) = -s_r;
        const Eigen::Vector2f S_jr = S * Jr;
        hr_rho.head<6>() = Jg.transpose() * S_jr;
        hr_rho(6) = S_ga.dot(Jr);
        hr_rho(7) = -Sg.dot(Jr);
        h_rr = Jr.dot(S_jr);
        b_r = S_gr.dot(Jr);
      }
      if (!in_view) {
        if (drop) {
          p.active[static_cast<std::size_t>(t)] = 0;
        } else {
          point_energy += penalty;
        }
        continue;
      }
      if (drop && e > penalty) {
        p.active[static_cast<std::size_t>(t)] = 0;
        continue;
      }
      point_energy += e;
      ++lin.residuals;
      if (!build) {
        continue;
      }
      // The relative system of the pair is summed over its points and mapped onto the two
      // keyframes once per linearisation (the map depends on the pair only); the point's
      // coupling is mapped here.
      pair_hessian_[static_cast<std::size_t>(h)][static_cast<std::size_t>(t)] += Hr.cast<double>();
      pair_b_[static_cast<std::size_t>(h)][static_cast<std::size_t>(t)] += br.cast<double>();
      const Vec8 hd = hr_rho.cast<double>();
      const Eigen::Index ot = offset(t);
      const Eigen::Index oh = offset(h);
      hfp_[i].segment<8>(ot) += pair.A_t.transpose() * hd;
      hfp_[i].segment<8>(oh) += pair.A_h.transpose() * hd;
      hpp += static_cast<double>(h_rr);
      bp += static_cast<double>(b_r);
      touched |= static_cast<std::uint8_t>((1U << static_cast<unsigned>(t)) |
                                           (1U << static_cast<unsigned>(h)));
    }
  }
  for (std::size_t i = 0; i < num_points_; ++i) {
    if (only_host && points_[i].host != host_slot) {
      continue;
    }
    points_[i].energy = static_cast<float>(point_energy_[i]);
    lin.energy += point_energy_[i];
  }
  if (build) {
    for (int h = 0; h < kMaxWindow; ++h) {
      for (int t = 0; t < kMaxWindow; ++t) {
        if (h == t || !frames_[static_cast<std::size_t>(h)].used ||
            !frames_[static_cast<std::size_t>(t)].used) {
          continue;
        }
        const Pair& pair = pairs_[static_cast<std::size_t>(h)][static_cast<std::size_t>(t)];
        const Mat8& Hd = pair_hessian_[static_cast<std::size_t>(h)][static_cast<std::size_t>(t)];
        const Vec8& bd = pair_b_[static_cast<std::size_t>(h)][static_cast<std::size_t>(t)];
        const Eigen::Index ot = offset(t);
        const Eigen::Index oh = offset(h);
        const Mat8 HA_t = Hd * pair.A_t;
        const Mat8 HA_h = Hd * pair.A_h;
        H_.block<8, 8>(ot, ot) += pair.A_t.transpose() * HA_t;
        H_.block<8, 8>(oh, oh) += pair.A_h.transpose() * HA_h;
        const Mat8 H_th = pair.A_t.transpose() * HA_h;
        H_.block<8, 8>(ot, oh) += H_th;
        H_.block<8, 8>(oh, ot) += H_th.transpose();
        b_.segment<8>(ot) += pair.A_t.transpose() * bd;
        b_.segment<8>(oh) += pair.A_h.transpose() * bd;
      }
    }
  }
  lin.pixels = lin.residuals * kPatternSize;
  return lin;
}

Eigen::Matrix<double, kFrameDims, 1> Window::frameDelta(int slot) const {
  Eigen::Matrix<double, kFrameDims, 1> d = Eigen::Matrix<double, kFrameDims, 1>::Zero();
  const auto s = static_cast<std::size_t>(slot);
  if (!prior_has_x0_[s]) {
    return d;
  }
  const WindowKeyframeState& f = frames_[s];
  const WindowKeyframeState& x0 = prior_x0_[s];
  d.head<6>() = (f.T_cw * x0.T_cw.inverse()).log();
  d(6) = f.affine.a - x0.affine.a;
  d(7) = f.affine.b - x0.affine.b;
  return d;
}

double Window::priorEnergy() const {
  if (!prior_active_) {
    return 0.0;
  }
  const Eigen::Matrix<double, kWindowDims, 1> d = stackedDelta();
  return d.dot(prior_hessian_ * d) + 2.0 * prior_b_.dot(d);
}

OptimizeStats Window::optimize(int iterations) {
  OptimizeStats st;
  if (count_ < 2 || num_points_ == 0) {
    return st;
  }
  // Affine prior energy: weight per residual pixel, per keyframe, towards a = b = 0.
  auto affine_energy = [&](int pixels) {
    double e = 0.0;
    for (int s = 0; s < kMaxWindow; ++s) {
      const WindowKeyframeState& f = frames_[static_cast<std::size_t>(s)];
      if (f.used && !isFixed(s)) {
        e += pixels * (config_.affine_prior_a * f.affine.a * f.affine.a +
                       config_.affine_prior_b * f.affine.b * f.affine.b);
      }
    }
    return e;
  };
  computePairs();
  // The first linearisation drops outliers and residuals out of view.
  // Points left without residuals contributed nothing: compacting them away keeps the system.
  Linearization cur = linearize(true, true);
  removeDeadPoints(st);
  const int pixels = std::max(1, cur.pixels);
  double cur_total = cur.energy + affine_energy(pixels) + priorEnergy();
  st.energy_before = cur.energy;
  double lambda = 1e-3;
  for (int it = 0; it < iterations; ++it) {
    ++st.iterations;
    // Reduced system: frames, points eliminated (damped).
    A_ = H_;
    Eigen::Matrix<double, kWindowDims, 1> g = b_;
    for (std::size_t i = 0; i < num_points_; ++i) {
      eliminatePoint(i, hpp_[i] * (1.0 + lambda) + kHppFloor, A_, g);
    }
    if (prior_active_) {
      const Eigen::Matrix<double, kWindowDims, 1> d = stackedDelta();
      A_ += prior_hessian_;
      g += prior_b_ + prior_hessian_ * d;
    }
    for (int s = 0; s < kMaxWindow; ++s) {
      const WindowKeyframeState& f = frames_[static_cast<std::size_t>(s)];
      const Eigen::Index o = offset(s);
      if (!f.used || isFixed(s)) {
        A_.middleRows<kFrameDims>(o).setZero();
        A_.middleCols<kFrameDims>(o).setZero();
        A_.block<kFrameDims, kFrameDims>(o, o).setIdentity();
        g.segment<kFrameDims>(o).setZero();
        continue;
      }
      A_(o + 6, o + 6) += pixels * config_.affine_prior_a;
      A_(o + 7, o + 7) += pixels * config_.affine_prior_b;
      g(o + 6) += pixels * config_.affine_prior_a * f.affine.a;
      g(o + 7) += pixels * config_.affine_prior_b * f.affine.b;
      for (int d = 0; d < kFrameDims; ++d) {
        A_(o + d, o + d) = A_(o + d, o + d) * (1.0 + lambda) + 1e-9;
      }
    }
    ldlt_.compute(A_);
    delta_ = -ldlt_.solve(g);
    if (!delta_.allFinite()) {
      break;
    }
    // Apply, keeping a backup.
    backup_frames_ = frames_;
    for (std::size_t i = 0; i < num_points_; ++i) {
      backup_idepth_[i] = points_[i].idepth;
    }
    for (int s = 0; s < kMaxWindow; ++s) {
      WindowKeyframeState& f = frames_[static_cast<std::size_t>(s)];
      if (!f.used || isFixed(s)) {
        continue;
      }
      const auto seg = delta_.segment<kFrameDims>(offset(s));
      f.T_cw = SE3d::exp(seg.head<6>()) * f.T_cw;
      f.affine.a += seg(6);
      f.affine.b += seg(7);
    }
    for (std::size_t i = 0; i < num_points_; ++i) {
      const double hpp = hpp_[i] * (1.0 + lambda) + kHppFloor;
      const double d = -(bp_[i] + hfp_[i].dot(delta_)) / hpp;
      points_[i].idepth = std::max(config_.min_idepth,
                                   static_cast<float>(static_cast<double>(points_[i].idepth) + d));
    }
    // The trial point is linearised right away (most steps are accepted); a rejected step
    // restores the state and the system built at it.
    backupSystem();
    computePairs();
    const Linearization next = linearize(true, false);
    const double next_total = next.energy + affine_energy(pixels) + priorEnergy();
    spdlog::trace("window: it {} lambda {:.1e} energy {:.1f} -> {:.1f} |dx| {:.2e}", it, lambda,
                  cur_total, next_total, delta_.norm());
    if (next_total < cur_total) {
      ++st.accepted;
      // Converged when a step gains less than 0.2 % (measured: after the first one or two steps
      // the gains are ~0.1 % and the next steps are rejected).
      const bool small = cur_total - next_total < 2e-3 * cur_total;
      cur_total = next_total;
      cur = next;
      lambda = std::max(kLambdaMin, lambda * 0.5);
      if (small) {
        break;
      }
    } else {
      frames_ = backup_frames_;
      for (std::size_t i = 0; i < num_points_; ++i) {
        points_[i].idepth = backup_idepth_[i];
      }
      restoreSystem();
      computePairs();
      lambda *= 4.0;
      // A rejected step after accepted ones: at the noise floor of the model, stop.
      if (lambda > 1e4 || st.accepted > 0) {
        break;
      }
    }
  }
  // Final bookkeeping: drop what became outliers at the solution.
  computePairs();
  const Linearization fin = linearize(false, true);
  removeDeadPoints(st);
  st.energy_after = fin.energy;
  st.residuals = fin.residuals;
  return st;
}

void Window::eliminatePoint(std::size_t i, double hpp,
                            Eigen::Matrix<double, kWindowDims, kWindowDims>& H,
                            Eigen::Matrix<double, kWindowDims, 1>& b) const {
  // Only the blocks of the keyframes the point touches are non-zero in its coupling.
  const double inv = 1.0 / hpp;
  const auto& hf = hfp_[i];
  const unsigned mask = touched_[i];
  for (unsigned m1 = mask; m1 != 0U; m1 &= m1 - 1U) {
    const int s1 = std::countr_zero(m1);
    b.segment<8>(offset(s1)) -= hf.segment<8>(offset(s1)) * (bp_[i] * inv);
    for (unsigned m2 = mask; m2 != 0U; m2 &= m2 - 1U) {
      const int s2 = std::countr_zero(m2);
      H.block<8, 8>(offset(s1), offset(s2)).noalias() -=
          hf.segment<8>(offset(s1)) * (hf.segment<8>(offset(s2)).transpose() * inv);
    }
  }
}

Eigen::Matrix<double, kWindowDims, 1> Window::stackedDelta() const {
  Eigen::Matrix<double, kWindowDims, 1> d = Eigen::Matrix<double, kWindowDims, 1>::Zero();
  for (int s = 0; s < kMaxWindow; ++s) {
    if (frames_[static_cast<std::size_t>(s)].used) {
      d.segment<kFrameDims>(offset(s)) = frameDelta(s);
    }
  }
  return d;
}

void Window::backupSystem() {
  backup_hessian_ = H_;
  backup_b_ = b_;
  std::copy_n(hpp_.begin(), num_points_, backup_hpp_.begin());
  std::copy_n(bp_.begin(), num_points_, backup_bp_.begin());
  std::copy_n(hfp_.begin(), num_points_, backup_hfp_.begin());
  std::copy_n(touched_.begin(), num_points_, backup_touched_.begin());
}

void Window::restoreSystem() {
  H_ = backup_hessian_;
  b_ = backup_b_;
  std::copy_n(backup_hpp_.begin(), num_points_, hpp_.begin());
  std::copy_n(backup_bp_.begin(), num_points_, bp_.begin());
  std::copy_n(backup_hfp_.begin(), num_points_, hfp_.begin());
  std::copy_n(backup_touched_.begin(), num_points_, touched_.begin());
}

void Window::removeDeadPoints(OptimizeStats& stats) {
  std::size_t w = 0;
  for (std::size_t i = 0; i < num_points_; ++i) {
    const WindowPoint& p = points_[i];
    bool any = false;
    for (auto a : p.active) {
      any = any || a != 0;
    }
    if (!any || !(p.idepth > config_.min_idepth)) {
      ++stats.removed_points;
      continue;
    }
    if (w != i) {
      points_[w] = points_[i];
      hpp_[w] = hpp_[i];
      bp_[w] = bp_[i];
      hfp_[w] = hfp_[i];
      touched_[w] = touched_[i];
    }
    ++w;
  }
  num_points_ = w;
}

void Window::samplePattern(WindowPoint& p) const {
  const ImageView<const Texel> img = pyramids_[p.host].level(0);
  const auto x = static_cast<int>(p.u);
  const auto y = static_cast<int>(p.v);
  const float c2 = config_.gradient_weight_c * config_.gradient_weight_c;
  for (std::size_t j = 0; j < kPattern.size(); ++j) {
    const Texel& t = img(x + kPattern[j][0], y + kPattern[j][1]);
    p.intensity[j] = t.i;
    p.weight[j] = gradientWeight(t, c2);
  }
}

void Window::refreshHost(int slot) {
  for (std::size_t i = 0; i < num_points_; ++i) {
    if (points_[i].host == slot) {
      samplePattern(points_[i]);
    }
  }
}

void Window::forgetBrightness() {
  for (auto& f : frames_) {
    f.affine = {};
  }
  for (auto& x0 : prior_x0_) {
    x0.affine = {};
  }
  if (!prior_active_) {
    return;
  }
  // Schur complement of the 2 x kMaxWindow affine dimensions out of the prior:
  // H' = H_pp - H_pa H_aa^-1 H_ap, b' = b_p - H_pa H_aa^-1 b_a (the prior minimised over them).
  constexpr int kA = 2 * kMaxWindow;
  constexpr int kP = kWindowDims - kA;
  std::array<Eigen::Index, kP> ip{};
  std::array<Eigen::Index, kA> ia{};
  for (std::size_t s = 0; s < kMaxWindow; ++s) {
    const Eigen::Index o = offset(static_cast<int>(s));
    for (std::size_t d = 0; d < 6; ++d) {
      ip[6 * s + d] = o + static_cast<Eigen::Index>(d);
    }
    ia[2 * s] = o + 6;
    ia[2 * s + 1] = o + 7;
  }
  Eigen::Matrix<double, kP, kP> H_pp;
  Eigen::Matrix<double, kP, kA> H_pa;
  Eigen::Matrix<double, kA, kA> H_aa;
  Eigen::Matrix<double, kP, 1> b_p;
  Eigen::Matrix<double, kA, 1> b_a;
  for (std::size_t i = 0; i < ip.size(); ++i) {
    b_p(static_cast<Eigen::Index>(i)) = prior_b_(ip[i]);
    for (std::size_t j = 0; j < ip.size(); ++j) {
      H_pp(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) =
          prior_hessian_(ip[i], ip[j]);
    }
    for (std::size_t j = 0; j < ia.size(); ++j) {
      H_pa(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) =
          prior_hessian_(ip[i], ia[j]);
    }
  }
  for (std::size_t i = 0; i < ia.size(); ++i) {
    b_a(static_cast<Eigen::Index>(i)) = prior_b_(ia[i]);
    for (std::size_t j = 0; j < ia.size(); ++j) {
      H_aa(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) =
          prior_hessian_(ia[i], ia[j]);
    }
  }
  // Slots without prior information have zero rows here (and in H_pa): regularised, inert.
  H_aa.diagonal().array() += 1e-9 * std::max(1.0, H_aa.diagonal().cwiseAbs().maxCoeff());
  ldlt_a_.compute(H_aa);
  const Eigen::Matrix<double, kA, kP> X = ldlt_a_.solve(H_pa.transpose());
  const Eigen::Matrix<double, kP, kP> H_red = H_pp - H_pa * X;
  const Eigen::Matrix<double, kP, 1> b_red = b_p - X.transpose() * b_a;
  prior_hessian_.setZero();
  prior_b_.setZero();
  for (std::size_t i = 0; i < ip.size(); ++i) {
    prior_b_(ip[i]) = b_red(static_cast<Eigen::Index>(i));
    for (std::size_t j = 0; j < ip.size(); ++j) {
      prior_hessian_(ip[i], ip[j]) =
          0.5 * (H_red(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) +
                 H_red(static_cast<Eigen::Index>(j), static_cast<Eigen::Index>(i)));
    }
  }
}

int Window::projectInto(int slot, std::span<ReferencePoint> out) const {
  const WindowKeyframeState& fs = frames_[static_cast<std::size_t>(slot)];
  std::array<SE3d, kMaxWindow> T_sh;
  for (int h = 0; h < kMaxWindow; ++h) {
    if (frames_[static_cast<std::size_t>(h)].used) {
      T_sh[static_cast<std::size_t>(h)] =
          fs.T_cw * frames_[static_cast<std::size_t>(h)].T_cw.inverse();
    }
  }
  std::size_t n = 0;
  for (std::size_t i = 0; i < num_points_ && n < out.size(); ++i) {
    const WindowPoint& p = points_[i];
    const Eigen::Vector3d X = T_sh[static_cast<std::size_t>(p.host)] *
                              (camera_.unproject(p.u, p.v) / static_cast<double>(p.idepth));
    if (X.z() <= 1e-6) {
      continue;
    }
    const double u = camera_.fx * X.x() / X.z() + camera_.cx;
    const double v = camera_.fy * X.y() / X.z() + camera_.cy;
    if (!(u >= 0.0 && v >= 0.0 && u < width_ - 1.0 && v < height_ - 1.0)) {
      continue;
    }
    out[n++] = {static_cast<float>(u), static_cast<float>(v), static_cast<float>(1.0 / X.z())};
  }
  return static_cast<int>(n);
}

MapPoint Window::worldPoint(const WindowPoint& p) const {
  const Eigen::Vector3d X = frames_[static_cast<std::size_t>(p.host)].T_cw.inverse() *
                            (camera_.unproject(p.u, p.v) / static_cast<double>(p.idepth));
  return {static_cast<float>(X.x()), static_cast<float>(X.y()), static_cast<float>(X.z()),
          p.intensity[4]};
}

int Window::marginalize(int slot, std::span<MapPoint> map) {
  const auto ms = static_cast<std::size_t>(slot);
  if (slot < 0 || slot >= kMaxWindow || !frames_[ms].used) {
    return 0;
  }
  // 1. The points `slot` hosts, linearised with all their residuals, then eliminated.
  computePairs();
  linearize(true, false, true, slot);
  for (std::size_t i = 0; i < num_points_; ++i) {
    if (points_[i].host != slot || hpp_[i] <= kHppFloor) {
      continue;
    }
    eliminatePoint(i, hpp_[i], H_, b_);
  }
  // 2. Re-expressed at the prior's linearisation points (set now for keyframes new to it).
  for (int s = 0; s < kMaxWindow; ++s) {
    const auto ss = static_cast<std::size_t>(s);
    if (frames_[ss].used && !prior_has_x0_[ss]) {
      prior_x0_[ss] = frames_[ss];
      prior_has_x0_[ss] = true;
    }
  }
  b_ -= H_ * stackedDelta();
  // 3. Plus the prior so far; 4. eliminate the keyframe (a fixed keyframe is conditioned on).
  H_ += prior_hessian_;
  b_ += prior_b_;
  const Eigen::Index o = offset(slot);
  if (!isFixed(slot)) {
    Eigen::Matrix<double, kFrameDims, kFrameDims> H_mm = H_.block<kFrameDims, kFrameDims>(o, o);
    const double reg = 1e-9 * std::max(1.0, H_mm.diagonal().cwiseAbs().maxCoeff());
    H_mm.diagonal().array() += reg;
    ldlt_m_.compute(H_mm);
    const Eigen::Matrix<double, kWindowDims, kFrameDims> H_km = H_.middleCols<kFrameDims>(o);
    const Eigen::Matrix<double, kFrameDims, kWindowDims> X = ldlt_m_.solve(H_km.transpose());
    const Eigen::Matrix<double, kFrameDims, 1> y = ldlt_m_.solve(b_.segment<kFrameDims>(o));
    H_.noalias() -= H_km * X;
    b_.noalias() -= H_km * y;
  }
  H_.middleRows<kFrameDims>(o).setZero();
  H_.middleCols<kFrameDims>(o).setZero();
  b_.segment<kFrameDims>(o).setZero();
  prior_hessian_ = 0.5 * (H_ + H_.transpose());
  prior_b_ = b_;
  prior_active_ = true;
  prior_has_x0_[ms] = false;

  // 5. The points leave for the map; residuals of others into `slot` are dropped.
  int written = 0;
  std::size_t w = 0;
  for (std::size_t i = 0; i < num_points_; ++i) {
    WindowPoint& p = points_[i];
    p.active[ms] = 0;
    if (p.host == slot) {
      if (static_cast<std::size_t>(written) < map.size()) {
        map[static_cast<std::size_t>(written++)] = worldPoint(p);
      }
      continue;
    }
    if (w != i) {
      points_[w] = points_[i];
    }
    ++w;
  }
  num_points_ = w;
  OptimizeStats unused;
  removeDeadPoints(unused);

  // 6. The slot is free.
  frames_[ms].used = false;
  int k = 0;
  for (int i = 0; i < count_; ++i) {
    if (order_[static_cast<std::size_t>(i)] != slot) {
      order_[static_cast<std::size_t>(k++)] = order_[static_cast<std::size_t>(i)];
    }
  }
  count_ = k;
  newest_ = count_ > 0 ? order_[static_cast<std::size_t>(count_ - 1)] : -1;
  if (fixed_slot_ == slot) {
    fixed_slot_ = -1;
  }
  return written;
}

}  // namespace lumaslam::direct
