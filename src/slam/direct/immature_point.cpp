#include "slam/direct/immature_point.h"

#include <algorithm>
#include <cmath>

namespace lumaslam::direct {

namespace {

constexpr int kMaxSteps = 1024;
constexpr double kBorder = static_cast<double>(kPatternRadius) + 2.0;

}  // namespace

bool ImmaturePoint::init(const GradientPyramid& host, float u, float v, float gradient_weight_c) {
  const ImageView<const Texel> img = host.level(0);
  const auto x = static_cast<int>(std::lround(u));
  const auto y = static_cast<int>(std::lround(v));
  const int r = kPatternRadius + 1;
  if (x < r || y < r || x >= img.width() - r || y >= img.height() - r) {
    return false;
  }
  u_ = static_cast<float>(x);
  v_ = static_cast<float>(y);
  resample(host, gradient_weight_c);
  idepth_min_ = 0.0F;
  idepth_max_ = std::numeric_limits<float>::infinity();
  quality_ = 0.0F;
  last_pixel_interval_ = std::numeric_limits<float>::infinity();
  last_status_ = TraceStatus::Skipped;
  return true;
}

void ImmaturePoint::resample(const GradientPyramid& host, float gradient_weight_c) {
  const ImageView<const Texel> img = host.level(0);
  const auto x = static_cast<int>(u_);
  const auto y = static_cast<int>(v_);
  const float c2 = gradient_weight_c * gradient_weight_c;
  for (std::size_t j = 0; j < kPatternSize; ++j) {
    const Texel& t = img(x + kPattern[j][0], y + kPattern[j][1]);
    host_[j] = t.i;
    weight_[j] = gradientWeight(t, c2);
    grad_[j] = {t.dx, t.dy};
  }
}

TraceStatus ImmaturePoint::trace(const GradientPyramid& target, const Pinhole& camera,
                                 const SE3d& T_target_host, const AffineBrightness& affine,
                                 const TraceConfig& config) {
  const ImageView<const Texel> img = target.level(0);
  const Eigen::Vector3d xh = camera.unproject(u_, v_);
  const Eigen::Vector3d A = T_target_host.rotationMatrix() * xh;  // direction at infinity
  const Eigen::Vector3d& t = T_target_host.translation();
  const auto project = [&](double rho, Eigen::Vector2d& p) {
    const Eigen::Vector3d X = A + rho * t;
    if (X.z() <= 1e-9) {
      return false;
    }
    p = {camera.fx * X.x() / X.z() + camera.cx, camera.fy * X.y() / X.z() + camera.cy};
    return true;
  };
  const auto finish = [&](TraceStatus s) {
    last_status_ = s;
    return s;
  };

  // 1. The segment.
  const double rho_far = idepth_min_;
  Eigen::Vector2d p_far;
  if (!project(rho_far, p_far)) {
    return finish(TraceStatus::OutOfBounds);
  }
  Eigen::Vector2d p_near;
  const double rho_near = bounded() ? idepth_max_ : config.max_idepth_start;
  if (!project(rho_near, p_near)) {
    // The near end is behind the camera: walk it back until it is in front.
    double r = rho_near;
    bool ok = false;
    for (int k = 0; k < 20 && !ok; ++k) {
      r = 0.5 * (r + rho_far);
      ok = project(r, p_near);
    }
    if (!ok) {
      return finish(TraceStatus::OutOfBounds);
    }
  }
  Eigen::Vector2d seg = p_near - p_far;
  double length = seg.norm();
  if (length < static_cast<double>(config.min_search_px)) {
    if (bounded()) {
      last_pixel_interval_ = static_cast<float>(length);
    }
    return finish(TraceStatus::Skipped);
  }
  const Eigen::Vector2d dir = seg / length;
  if (!bounded()) {
    length = std::min(length, static_cast<double>(config.max_search_px));
  }
  // Clip the segment [0, length] to the image (minus the pattern border).
  double s0 = 0.0;
  double s1 = length;
  const double lo = kBorder;
  const double hi[2] = {static_cast<double>(img.width()) - 1.0 - kBorder,
                        static_cast<double>(img.height()) - 1.0 - kBorder};
  for (int a = 0; a < 2; ++a) {
    const double p0 = p_far(a);
    const double d = dir(a);
    if (std::abs(d) < 1e-12) {
      if (p0 < lo || p0 > hi[a]) {
        return finish(TraceStatus::OutOfBounds);
      }
      continue;
    }
    double ta = (lo - p0) / d;
    double tb = (hi[a] - p0) / d;
    if (ta > tb) {
      std::swap(ta, tb);
    }
    s0 = std::max(s0, ta);
    s1 = std::min(s1, tb);
  }
  if (s1 < s0) {
    return finish(TraceStatus::OutOfBounds);
  }

  // 2. Discrete search.
  const auto exp_a = static_cast<float>(std::exp(affine.a));
  const auto b = static_cast<float>(affine.b);
  std::array<float, kPatternSize> pred{};
  for (std::size_t j = 0; j < kPatternSize; ++j) {
    pred[j] = exp_a * host_[j] + b;
  }
  const auto energy_at = [&](double s) {
    const auto px = static_cast<float>(p_far.x() + s * dir.x());
    const auto py = static_cast<float>(p_far.y() + s * dir.y());
    float e = 0.0F;
    for (std::size_t j = 0; j < kPatternSize; ++j) {
      const Texel v = sampleBilinear(img, px + static_cast<float>(kPattern[j][0]),
                                     py + static_cast<float>(kPattern[j][1]));
      e += weight_[j] * huberEnergy(v.i - pred[j], config.huber);
    }
    return e;
  };
  const double span = s1 - s0;
  const int steps = std::clamp(static_cast<int>(span) + 1, 1, kMaxSteps);
  const double step = steps > 1 ? span / (steps - 1) : 0.0;
  std::array<float, kMaxSteps> energies;  // NOLINT(cppcoreguidelines-pro-type-member-init)
  energies[0] = energy_at(s0);
  int best = 0;
  for (int k = 1; k < steps; ++k) {
    energies[static_cast<std::size_t>(k)] = energy_at(s0 + k * step);
    if (energies[static_cast<std::size_t>(k)] < energies[static_cast<std::size_t>(best)]) {
      best = k;
    }
  }
  float second = std::numeric_limits<float>::max();
  const int exclude = step > 0.0 ? static_cast<int>(std::ceil(2.0 / step)) : steps;
  for (int k = 0; k < steps; ++k) {
    if (std::abs(k - best) > exclude) {
      second = std::min(second, energies[static_cast<std::size_t>(k)]);
    }
  }
  double s_best = s0 + best * step;
  float e_best = energies[static_cast<std::size_t>(best)];

  // 3. Gauss-Newton along the line.
  for (int it = 0; it < config.gn_iterations; ++it) {
    const auto px = static_cast<float>(p_far.x() + s_best * dir.x());
    const auto py = static_cast<float>(p_far.y() + s_best * dir.y());
    float H = 0.0F;
    float g = 0.0F;
    for (std::size_t j = 0; j < kPatternSize; ++j) {
      const Texel v = sampleBilinear(img, px + static_cast<float>(kPattern[j][0]),
                                     py + static_cast<float>(kPattern[j][1]));
      const float r = v.i - pred[j];
      const float w = weight_[j] * huberWeight(std::abs(r), config.huber);
      const float dr = v.dx * static_cast<float>(dir.x()) + v.dy * static_cast<float>(dir.y());
      H += w * dr * dr;
      g += w * r * dr;
    }
    if (H <= 1e-6F) {
      break;
    }
    const double delta = std::clamp(static_cast<double>(-g / H), -0.5, 0.5);
    const double s_new = std::clamp(s_best + delta, s0, s1);
    const float e_new = energy_at(s_new);
    if (e_new >= e_best) {
      break;
    }
    s_best = s_new;
    e_best = e_new;
  }
  last_energy_ = e_best;
  // A segment too short for a second minimum (>= 2 px away) cannot measure the ambiguity: the
  // quality of the earlier, wider search stands.
  if (second < std::numeric_limits<float>::max()) {
    quality_ = second / std::max(e_best, 1e-6F);
  }
  if (e_best > config.max_energy * static_cast<float>(kPatternSize)) {
    return finish(TraceStatus::Outlier);
  }

  // 4. Uncertainty along the line from the gradient's direction (host gradients: the pattern's
  // own structure decides how well a position along the line is defined).
  float ga = 0.0F;
  float gb = 0.0F;
  for (std::size_t j = 0; j < kPatternSize; ++j) {
    const float along =
        grad_[j][0] * static_cast<float>(dir.x()) + grad_[j][1] * static_cast<float>(dir.y());
    const float across =
        -grad_[j][0] * static_cast<float>(dir.y()) + grad_[j][1] * static_cast<float>(dir.x());
    ga += along * along;
    gb += across * across;
  }
  const float err = ga > 1e-6F ? 0.2F + 0.2F * (ga + gb) / ga : std::numeric_limits<float>::max();
  last_pixel_error_ = err;
  if (err > config.max_pixel_error) {
    last_pixel_interval_ =
        bounded() ? static_cast<float>(length) : std::numeric_limits<float>::infinity();
    return finish(TraceStatus::BadCondition);
  }

  // Inverse depth of a position s along the line: solve the projection for rho on the axis the
  // line moves along most.
  const int axis = std::abs(dir.x()) >= std::abs(dir.y()) ? 0 : 1;
  const double f = axis == 0 ? camera.fx : camera.fy;
  const double c = axis == 0 ? camera.cx : camera.cy;
  const auto rho_at = [&](double s) {
    const double pn = (p_far(axis) + s * dir(axis) - c) / f;  // normalised coordinate
    const double den = t(axis) - pn * t.z();
    return std::abs(den) < 1e-12 ? -1.0 : (pn * A.z() - A(axis)) / den;
  };
  double r0 = rho_at(s_best - static_cast<double>(err));
  double r1 = rho_at(s_best + static_cast<double>(err));
  if (r0 > r1) {
    std::swap(r0, r1);
  }
  if (r1 <= 0.0) {
    return finish(TraceStatus::Outlier);
  }
  idepth_min_ = static_cast<float>(std::max(0.0, r0));
  idepth_max_ = static_cast<float>(r1);
  last_pixel_interval_ = 2.0F * err;
  return finish(TraceStatus::Good);
}

}  // namespace lumaslam::direct
