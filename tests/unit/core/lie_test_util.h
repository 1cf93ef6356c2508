#pragma once
// Shared helpers for the Lie group property tests: per-group traits to build tangent vectors
// from (upsilon, omega, sigma), a fixed-seed sampler and central-difference Jacobians.

#include <cmath>
#include <numbers>
#include <random>
#include <type_traits>
#include <vector>

#include <Eigen/Core>

#include "core/se3.h"
#include "core/sim3.h"
#include "core/so3.h"

namespace lumaslam::test {

template <typename G>
struct LieTraits;

template <typename S>
struct LieTraits<SO3<S>> {
  template <typename T>
  using Group = SO3<T>;
  static typename SO3<S>::Tangent make(const Eigen::Vector3d& /*upsilon*/,
                                       const Eigen::Vector3d& omega, double /*sigma*/) {
    return omega.cast<S>();
  }
};

template <typename S>
struct LieTraits<SE3<S>> {
  template <typename T>
  using Group = SE3<T>;
  static typename SE3<S>::Tangent make(const Eigen::Vector3d& upsilon, const Eigen::Vector3d& omega,
                                       double /*sigma*/) {
    typename SE3<S>::Tangent xi;
    xi << upsilon.cast<S>(), omega.cast<S>();
    return xi;
  }
};

template <typename S>
struct LieTraits<Sim3<S>> {
  template <typename T>
  using Group = Sim3<T>;
  static typename Sim3<S>::Tangent make(const Eigen::Vector3d& upsilon,
                                        const Eigen::Vector3d& omega, double sigma) {
    typename Sim3<S>::Tangent xi;
    xi << upsilon.cast<S>(), omega.cast<S>(), static_cast<S>(sigma);
    return xi;
  }
};

// Rotation angles every property is checked at: zero, tiny (where the closed forms would
// divide 0/0 or cancel), around the Taylor switch points, generic, and just below pi.
inline std::vector<double> testAngles() {
  return {0.0,
          1e-6,
          1e-4,
          0.049,
          0.051,
          0.29,
          0.31,
          0.49,
          0.51,
          1.0,
          2.0,
          2.8,
          std::numbers::pi - 1e-3,
          std::numbers::pi - 1e-6};
}

// Tangent samples for group G from a fixed seed: every angle above, each with random axis,
// translation (norm ~1) and log-scale (|sigma| <= 1, also tiny).
template <typename G>
std::vector<typename G::Tangent> sampleTangents(double max_angle = std::numbers::pi,
                                                int per_angle = 3, unsigned seed = 42) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  std::vector<typename G::Tangent> out;
  int i = 0;
  for (const double angle : testAngles()) {
    if (angle > max_angle) {
      continue;
    }
    for (int k = 0; k < per_angle; ++k, ++i) {
      Eigen::Vector3d axis(normal(rng), normal(rng), normal(rng));
      axis.normalize();
      const Eigen::Vector3d upsilon(normal(rng), normal(rng), normal(rng));
      const double sigma = (i % 4 == 0) ? 1e-6 * uniform(rng) : uniform(rng);
      out.push_back(LieTraits<G>::make(upsilon, angle * axis, sigma));
    }
  }
  return out;
}

// Central differences of f: R^C -> R^R at x (double precision).
template <int R, int C, typename F>
Eigen::Matrix<double, R, C> numericJacobian(const F& f, const Eigen::Matrix<double, C, 1>& x,
                                            double h = 1e-6) {
  Eigen::Matrix<double, R, C> J;
  for (int i = 0; i < C; ++i) {
    Eigen::Matrix<double, C, 1> d = Eigen::Matrix<double, C, 1>::Zero();
    d[i] = h;
    J.col(i) = (f(x + d) - f(x - d)) / (2.0 * h);
  }
  return J;
}

// Largest absolute difference, for tolerances that do not depend on Eigen's isApprox norm.
template <typename A, typename B>
double maxAbsDiff(const A& a, const B& b) {
  return (a.template cast<double>() - b.template cast<double>()).cwiseAbs().maxCoeff();
}

// Norm in double, so that float results mix with double tolerances without promotion warnings.
template <typename A>
double dnorm(const A& a) {
  return a.template cast<double>().norm();
}

// Tolerance of results that went through a handful of Scalar operations.
template <typename S>
constexpr double kTol = std::is_same_v<S, float> ? 2e-5 : 1e-11;

}  // namespace lumaslam::test
