#include "sim/path.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <numbers>

#include "sim/rng.h"

namespace lumaslam::sim {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

// Periodic uniform cubic B-spline through control values c (n >= 4) at phase s in [0, n).
template <typename T>
T bspline(const std::vector<T>& c, double s) {
  const auto n = static_cast<long>(c.size());
  const double fl = std::floor(s);
  const double u = s - fl;
  const long i = static_cast<long>(fl);
  auto at = [&](long k) { return c[static_cast<std::size_t>(((k % n) + n) % n)]; };
  const double u2 = u * u;
  const double u3 = u2 * u;
  const double b0 = (1 - u) * (1 - u) * (1 - u) / 6.0;
  const double b1 = (3 * u3 - 6 * u2 + 4) / 6.0;
  const double b2 = (-3 * u3 + 3 * u2 + 3 * u + 1) / 6.0;
  const double b3 = u3 / 6.0;
  return at(i - 1) * b0 + at(i) * b1 + at(i + 1) * b2 + at(i + 2) * b3;
}

// Camera-to-world rotation for a view direction (yaw about world z from +x, pitch up) and a
// roll about the view axis. Camera axes: x right, y down, z forward.
Eigen::Matrix3d lookRotation(double yaw, double pitch, double roll) {
  const Eigen::Vector3d fwd(std::cos(pitch) * std::cos(yaw), std::cos(pitch) * std::sin(yaw),
                            std::sin(pitch));
  const Eigen::Vector3d up(0, 0, 1);
  const Eigen::Vector3d right = fwd.cross(up).normalized();
  const Eigen::Vector3d down = fwd.cross(right);
  Eigen::Matrix3d r;
  r.col(0) = right;
  r.col(1) = down;
  r.col(2) = fwd;
  return r * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

}  // namespace

CameraPath::CameraPath(const MotionConfig& config, std::uint64_t seed) : config_(config) {
  Rng rng(seed, 0x9A7E);
  const auto& r = config_.region;
  const Eigen::Vector3d centre(0.5 * (r[0] + r[1]), 0.5 * (r[2] + r[3]), 0.5 * (r[4] + r[5]));
  const Eigen::Vector3d half(0.5 * (r[1] - r[0]), 0.5 * (r[3] - r[2]), 0.5 * (r[5] - r[4]));
  const int n = std::max(config_.control_points, 4);
  // Both kinds walk a closed, wobbly loop of control points around the region centre, which
  // keeps the speed far more even than points scattered at random: Circuit close to the region's
  // border, Wander at random radii inside it.
  const bool circuit = config_.kind == MotionConfig::Kind::Circuit;
  const double phase0 = rng.uniform(0, 2 * kPi);
  circuit_phase0_ = phase0;
  // Wander: as many laps as the requested speed needs in this region (each lap different).
  int laps = 1;
  if (!circuit) {
    const double lap_m = 2 * kPi * std::sqrt(0.5 * (half.x() * half.x() + half.y() * half.y())) *
                         0.65;  // mean radius factor of the wobbly loop
    laps =
        std::max(1, static_cast<int>(std::lround(config_.mean_speed * config_.duration_s / lap_m)));
  }
  const int points = n * laps;
  for (int i = 0; i < points; ++i) {
    const double a =
        phase0 + 2 * kPi * laps * (i + (circuit ? 0.0 : rng.uniform(-0.25, 0.25))) / points;
    const double rx = half.x() * (circuit ? rng.uniform(0.8, 1.0) : rng.uniform(0.35, 1.0));
    const double ry = half.y() * (circuit ? rng.uniform(0.8, 1.0) : rng.uniform(0.35, 1.0));
    pos_ctrl_.emplace_back(centre.x() + rx * std::cos(a), centre.y() + ry * std::sin(a),
                           centre.z() + half.z() * rng.uniform(-1, 1));
    ang_ctrl_.emplace_back(config_.yaw_range_deg * kDeg * rng.uniform(-1, 1),
                           config_.pitch_range_deg * kDeg * rng.uniform(-1, 1),
                           config_.roll_range_deg * kDeg * rng.uniform(-1, 1));
  }
  const double T = config_.duration_s;
  for (std::size_t k = 0; k < shake_.size(); ++k) {
    for (const double hz : {1.3, 2.3, 3.7}) {
      const double cycles = std::max(1.0, std::round(hz * T * rng.uniform(0.8, 1.2)));
      const double amp = k < 3 ? config_.shake_deg * kDeg : config_.shake_m;
      shake_[k].push_back({cycles, rng.uniform(0, 2 * kPi), amp * rng.uniform(0.5, 1.0)});
    }
  }

  // Wander: scale the control polygon to the requested mean speed, within the region. Circuit:
  // only shrink it (a short sequence walks a smaller loop rather than running).
  computeStats();
  const bool wander = config_.kind == MotionConfig::Kind::Wander;
  if (stats_.mean_speed > 0 && (wander || stats_.mean_speed > config_.mean_speed)) {
    double k = config_.mean_speed / stats_.mean_speed;
    for (const auto& p : pos_ctrl_) {
      for (int a = 0; a < 3; ++a) {
        const double dev = std::abs(p[a] - centre[a]);
        if (dev > 1e-9) {
          k = std::min(k, half[a] / dev);
        }
      }
    }
    for (auto& p : pos_ctrl_) {
      p = centre + k * (p - centre);
    }
  }
  // Orientation: scale deviations down until the peak angular rate is within the limit.
  for (int iter = 0; iter < 8; ++iter) {
    computeStats();
    if (stats_.max_angular_rate_deg <= config_.max_angular_rate_deg) {
      break;
    }
    ang_scale_ *= 0.95 * config_.max_angular_rate_deg / stats_.max_angular_rate_deg;
  }
  computeStats();
}

Eigen::Vector3d CameraPath::angles(double t) const {
  const double T = config_.duration_s;
  const double s = t / T * static_cast<double>(ang_ctrl_.size());
  Eigen::Vector3d a = ang_scale_ * bspline(ang_ctrl_, s);
  if (config_.kind == MotionConfig::Kind::Circuit) {
    // Heading of the loop (one turn) with the view turned outwards (to the right).
    a.x() += circuit_phase0_ + 2 * kPi * t / T + 0.5 * kPi - config_.circuit_look_out_deg * kDeg;
  } else {
    a.x() += config_.yaw_centre_deg * kDeg;
  }
  for (int k = 0; k < 3; ++k) {
    for (const Harmonic& h : shake_[static_cast<std::size_t>(k)]) {
      a[k] += h.amp * std::sin(2 * kPi * h.cycles * t / T + h.phase);
    }
  }
  return a;
}

Eigen::Vector3d CameraPath::position(double t) const {
  const double T = config_.duration_s;
  Eigen::Vector3d p = bspline(pos_ctrl_, t / T * static_cast<double>(pos_ctrl_.size()));
  for (int k = 0; k < 3; ++k) {
    for (const Harmonic& h : shake_[static_cast<std::size_t>(k) + 3]) {
      p[k] += h.amp * std::sin(2 * kPi * h.cycles * t / T + h.phase);
    }
  }
  return p;
}

SE3d CameraPath::pose(double t) const {
  const Eigen::Vector3d a = angles(t);
  return {Eigen::Matrix3d(lookRotation(a.x(), a.y(), a.z())), position(t)};
}

void CameraPath::computeStats() {
  const double T = config_.duration_s;
  const int steps = std::max(200, static_cast<int>(T * 200));
  const double dt = T / steps;
  PathStats s;
  SE3d prev = pose(0.0);
  double ang_sum = 0;
  for (int i = 1; i <= steps; ++i) {
    const SE3d cur = pose(i * dt);
    const double dist = (cur.translation() - prev.translation()).norm();
    const double ang = (prev.so3().inverse() * cur.so3()).log().norm() / kDeg;
    s.length_m += dist;
    s.max_speed = std::max(s.max_speed, dist / dt);
    s.max_angular_rate_deg = std::max(s.max_angular_rate_deg, ang / dt);
    ang_sum += ang;
    prev = cur;
  }
  s.mean_speed = s.length_m / T;
  s.mean_angular_rate_deg = ang_sum / T;
  stats_ = s;
}

std::vector<std::array<float, 3>> CameraPath::samples(double dt) const {
  std::vector<std::array<float, 3>> out;
  const auto n = static_cast<long>(std::ceil(config_.duration_s / dt));
  for (long i = 0; i < n; ++i) {
    const Eigen::Vector3d p = position(static_cast<double>(i) * dt);
    out.push_back(
        {static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z())});
  }
  return out;
}

nlohmann::json CameraPath::describe() const {
  nlohmann::json j;
  j["kind"] = config_.kind == MotionConfig::Kind::Circuit ? "circuit" : "wander";
  j["duration_s"] = config_.duration_s;
  j["control_points"] = nlohmann::json::array();
  for (const auto& p : pos_ctrl_) {
    j["control_points"].push_back({p.x(), p.y(), p.z()});
  }
  j["requested_mean_speed"] = config_.mean_speed;
  j["max_angular_rate_limit_deg"] = config_.max_angular_rate_deg;
  j["orientation_scale"] = ang_scale_;
  j["stats"] = {{"length_m", stats_.length_m},
                {"mean_speed", stats_.mean_speed},
                {"max_speed", stats_.max_speed},
                {"mean_angular_rate_deg", stats_.mean_angular_rate_deg},
                {"max_angular_rate_deg", stats_.max_angular_rate_deg}};
  return j;
}

}  // namespace lumaslam::sim
