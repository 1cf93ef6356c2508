#pragma once
// Helpers for the eval tests: smooth synthetic trajectories, rigid/similarity perturbations, a
// temporary directory.

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "../io/test_util.h"
#include "core/sim3.h"
#include "io/trajectory.h"

namespace lumaslam::eval::test {

// A smooth hand-held-like trajectory: n poses every dt_ns from t0_ns, a 3-D Lissajous path of a
// few metres with a slowly turning orientation.
inline io::Trajectory smoothTrajectory(int n, std::int64_t dt_ns = 40'000'000,
                                       std::int64_t t0_ns = 1'000'000'000) {
  io::Trajectory poses;
  for (int i = 0; i < n; ++i) {
    const double s = static_cast<double>(i) * static_cast<double>(dt_ns) * 1e-9;  // seconds
    io::StampedPose p;
    p.t_ns = t0_ns + static_cast<std::int64_t>(i) * dt_ns;
    p.t = Eigen::Vector3d(2.0 * std::sin(0.31 * s), 1.5 * std::sin(0.53 * s + 0.4),
                          0.4 * std::cos(0.23 * s));
    p.q = Eigen::AngleAxisd(0.7 * std::sin(0.2 * s), Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(0.3 * std::sin(0.37 * s), Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(0.2 * std::cos(0.41 * s), Eigen::Vector3d::UnitX());
    poses.push_back(p);
  }
  return poses;
}

// S applied to every pose: T_world'_cam = S T_world_cam (rotation and position; the scale
// multiplies positions only).
inline io::Trajectory transformed(const io::Trajectory& in, const Sim3d& S) {
  io::Trajectory out = in;
  for (auto& p : out) {
    p.t = S * p.t;
    p.q = (S.unitQuaternion() * p.q).normalized();
  }
  return out;
}

// The io tests' temporary directory and file helpers.
using io::test::sharedData;
using io::test::TempDir;
using io::test::writeText;

}  // namespace lumaslam::eval::test
