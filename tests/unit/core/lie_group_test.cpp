// Property tests shared by SO3, SE3 and Sim3 in float and double (the Sophus habit: one
// harness, every group). Numeric references are always computed in double from the same
// (already rounded) inputs, so a float failure means the float formulas lost accuracy.

#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

#include "lie_test_util.h"

namespace lumaslam {
namespace {

using test::dnorm;
using test::kTol;
using test::maxAbsDiff;
using test::numericJacobian;
using test::sampleTangents;

template <typename G>
class LieGroupTest : public ::testing::Test {};

using GroupTypes = ::testing::Types<SO3f, SO3d, SE3f, SE3d, Sim3f, Sim3d>;
TYPED_TEST_SUITE(LieGroupTest, GroupTypes);

template <typename G>
using DoubleOf = typename test::LieTraits<G>::template Group<double>;

// Group elements compared through their 4x4 / 3x3 matrices, scaled by the translation size.
template <typename G>
double groupDistance(const G& a, const G& b) {
  return maxAbsDiff(a.matrix(), b.matrix());
}

template <typename G>
G randomElement(const typename G::Tangent& xi) {
  return G::exp(xi);
}

TYPED_TEST(LieGroupTest, LogOfExpIsIdentity) {
  using G = TypeParam;
  using S = typename G::Scalar;
  // In float an angle within 1e-6 of pi may round past pi and come back as -omega; that case
  // is covered by ExpOfLogIsIdentity, which does not depend on the sign.
  const double max_angle = std::is_same_v<S, float> ? std::numbers::pi - 1e-4 : std::numbers::pi;
  for (const auto& xi : sampleTangents<G>(max_angle)) {
    const auto back = G::exp(xi).log();
    // Near pi, d(log)/d(R) grows like 1/sin(theta/2)... it stays ~1; translation gets Jl^-1,
    // whose norm is ~pi^2/8 there, so allow a few times the base tolerance.
    EXPECT_LT(maxAbsDiff(back, xi), 20 * kTol<S> * (1.0 + dnorm(xi))) << xi.transpose();
  }
}

TYPED_TEST(LieGroupTest, ExpOfLogIsIdentity) {
  using G = TypeParam;
  using S = typename G::Scalar;
  const auto samples = sampleTangents<G>();
  for (std::size_t i = 0; i + 1 < samples.size(); ++i) {
    // Products of two exps are not exps of "nice" tangents: this covers general elements.
    const G T = G::exp(samples[i]) * G::exp(samples[i + 1]);
    EXPECT_LT(groupDistance(G::exp(T.log()), T), 20 * kTol<S> * (1.0 + dnorm(T.matrix())));
  }
}

TYPED_TEST(LieGroupTest, InverseComposesToIdentity) {
  using G = TypeParam;
  using S = typename G::Scalar;
  for (const auto& xi : sampleTangents<G>()) {
    const G T = G::exp(xi);
    const double scale = 1.0 + dnorm(T.matrix()) * dnorm(T.inverse().matrix());
    EXPECT_LT(groupDistance(T * T.inverse(), G()), kTol<S> * scale);
    EXPECT_LT(groupDistance(T.inverse() * T, G()), kTol<S> * scale);
    EXPECT_LT(maxAbsDiff(T.inverse().matrix(), T.matrix().inverse()), kTol<S> * scale);
  }
}

TYPED_TEST(LieGroupTest, CompositionIsAssociativeAndMatchesMatrices) {
  using G = TypeParam;
  using S = typename G::Scalar;
  const auto samples = sampleTangents<G>();
  for (std::size_t i = 0; i + 2 < samples.size(); ++i) {
    const G A = G::exp(samples[i]);
    const G B = G::exp(samples[i + 1]);
    const G C = G::exp(samples[i + 2]);
    const double scale = 1.0 + dnorm(A.matrix()) * dnorm(B.matrix()) * dnorm(C.matrix());
    EXPECT_LT(groupDistance((A * B) * C, A * (B * C)), kTol<S> * scale);
    EXPECT_LT(maxAbsDiff((A * B).matrix(), A.matrix() * B.matrix()), kTol<S> * scale);
  }
}

TYPED_TEST(LieGroupTest, ActionOnPointsMatchesMatrix) {
  using G = TypeParam;
  using S = typename G::Scalar;
  using Point = Eigen::Matrix<S, 3, 1>;
  const auto samples = sampleTangents<G>();
  for (std::size_t i = 0; i + 1 < samples.size(); ++i) {
    const G A = G::exp(samples[i]);
    const G B = G::exp(samples[i + 1]);
    const Point p(S(0.3), S(-1.2), S(2.5));
    const auto M = A.matrix();
    Point expected;
    if constexpr (G::kDoF == 3) {
      expected = M * p;
    } else {
      expected = (M * p.homogeneous()).template head<3>();
    }
    const double scale = 1.0 + dnorm(M) * dnorm(B.matrix()) * dnorm(p);
    EXPECT_LT(maxAbsDiff(A * p, expected), kTol<S> * scale);
    EXPECT_LT(maxAbsDiff((A * B) * p, A * (B * p)), kTol<S> * scale);
  }
}

TYPED_TEST(LieGroupTest, HatVeeRoundTrip) {
  using G = TypeParam;
  using S = typename G::Scalar;
  for (const auto& xi : sampleTangents<G>()) {
    // Sim3's sigma comes back as trace/3, so allow rounding.
    EXPECT_LT(maxAbsDiff(G::vee(G::hat(xi)), xi), kTol<S>);
  }
}

TYPED_TEST(LieGroupTest, AdjointMapsTangentsByConjugation) {
  using G = TypeParam;
  using S = typename G::Scalar;
  const auto samples = sampleTangents<G>();
  for (std::size_t i = 0; i + 1 < samples.size(); ++i) {
    const G T = G::exp(samples[i]);
    const auto& xi = samples[i + 1];
    const auto M = T.matrix();
    const auto conj = G::vee(M * G::hat(xi) * T.inverse().matrix());
    const double scale = 1.0 + dnorm(M) * dnorm(T.inverse().matrix()) * dnorm(xi);
    EXPECT_LT(maxAbsDiff(T.adjoint() * xi, conj), kTol<S> * scale);
  }
}

TYPED_TEST(LieGroupTest, ExpOfAdjointIsConjugatedExp) {
  using G = TypeParam;
  using S = typename G::Scalar;
  const auto samples = sampleTangents<G>(2.8);
  for (std::size_t i = 0; i + 1 < samples.size(); ++i) {
    const G T = G::exp(samples[i]);
    const auto& xi = samples[i + 1];
    const G lhs = G::exp(T.adjoint() * xi);
    const G rhs = T * G::exp(xi) * T.inverse();
    const double scale = 1.0 + dnorm(T.matrix()) * dnorm(T.inverse().matrix()) * (1 + dnorm(xi));
    EXPECT_LT(groupDistance(lhs, rhs), 10 * kTol<S> * scale);
  }
}

// Jacobian tolerance: the numeric reference is good to ~1e-9 in double; float formulas are held
// to 1e-4 relative. A wrong Jacobian term is O(theta) or O(theta^2) wrong, i.e. >= 1e-2 at the
// generic angles (LeftJacobianCheckRejectsWrongFormula shows the harness catches that).
template <typename S>
constexpr double kJacTol = std::is_same_v<S, float> ? 1e-4 : 1e-7;

TYPED_TEST(LieGroupTest, LeftJacobianMatchesNumeric) {
  using G = TypeParam;
  using S = typename G::Scalar;
  using Gd = DoubleOf<G>;
  using Td = typename Gd::Tangent;
  for (const auto& xi : sampleTangents<G>()) {
    const Td xd = xi.template cast<double>();
    const Gd base_inv = Gd::exp(xd).inverse();
    const auto f = [&](const Td& x) -> Td { return (Gd::exp(x) * base_inv).log(); };
    const auto J_num = numericJacobian<G::kDoF, G::kDoF>(f, xd);
    const auto J = G::leftJacobian(xi);
    EXPECT_LT(maxAbsDiff(J, J_num), kJacTol<S> * (1.0 + dnorm(J_num))) << xi.transpose();
  }
}

TYPED_TEST(LieGroupTest, RightJacobianMatchesNumeric) {
  using G = TypeParam;
  using S = typename G::Scalar;
  using Gd = DoubleOf<G>;
  using Td = typename Gd::Tangent;
  for (const auto& xi : sampleTangents<G>()) {
    const Td xd = xi.template cast<double>();
    const Gd base_inv = Gd::exp(xd).inverse();
    const auto f = [&](const Td& x) -> Td { return (base_inv * Gd::exp(x)).log(); };
    const auto J_num = numericJacobian<G::kDoF, G::kDoF>(f, xd);
    const auto J = G::rightJacobian(xi);
    EXPECT_LT(maxAbsDiff(J, J_num), kJacTol<S> * (1.0 + dnorm(J_num))) << xi.transpose();
  }
}

TYPED_TEST(LieGroupTest, LeftAndRightJacobiansAreRelated) {
  using G = TypeParam;
  using S = typename G::Scalar;
  for (const auto& xi : sampleTangents<G>()) {
    const auto Jl = G::leftJacobian(xi);
    const auto tol = 10 * kTol<S> * (1.0 + dnorm(Jl));
    EXPECT_LT(maxAbsDiff(Jl, G::rightJacobian(-xi)), tol);
    // Jl = Adj(exp(xi)) Jr: independent of how either is implemented.
    const auto A = G::exp(xi).adjoint();
    EXPECT_LT(maxAbsDiff(Jl, A * G::rightJacobian(xi)), tol * (1.0 + dnorm(A)));
  }
}

TYPED_TEST(LieGroupTest, JacobianInversesAreInverses) {
  using G = TypeParam;
  using S = typename G::Scalar;
  using M = Eigen::Matrix<S, G::kDoF, G::kDoF>;
  // Jl^-1 grows without bound towards 2 pi, and at pi - 1e-6 its norm is still moderate.
  for (const auto& xi : sampleTangents<G>()) {
    const M Jl = G::leftJacobian(xi);
    const M Jl_inv = G::leftJacobianInverse(xi);
    const M Jr = G::rightJacobian(xi);
    const M Jr_inv = G::rightJacobianInverse(xi);
    const double scale = 1.0 + dnorm(Jl) * dnorm(Jl_inv);
    EXPECT_LT(maxAbsDiff(Jl * Jl_inv, M::Identity()), 10 * kTol<S> * scale) << xi.transpose();
    EXPECT_LT(maxAbsDiff(Jr * Jr_inv, M::Identity()), 10 * kTol<S> * scale) << xi.transpose();
  }
}

TYPED_TEST(LieGroupTest, ActionJacobiansMatchNumeric) {
  using G = TypeParam;
  using S = typename G::Scalar;
  using Gd = DoubleOf<G>;
  using Td = typename Gd::Tangent;
  const Eigen::Matrix<S, 3, 1> p(S(0.7), S(-0.4), S(1.9));
  const Eigen::Vector3d pd(static_cast<double>(p.x()), static_cast<double>(p.y()),
                           static_cast<double>(p.z()));
  for (const auto& xi : sampleTangents<G>()) {
    const G T = G::exp(xi);
    const Gd T_d = T.template cast<double>();
    const auto left = [&](const Td& d) -> Eigen::Vector3d { return Gd::exp(d) * (T_d * pd); };
    const auto right = [&](const Td& d) -> Eigen::Vector3d { return T_d * (Gd::exp(d) * pd); };
    const Td zero = Td::Zero();
    const auto J_left = numericJacobian<3, G::kDoF>(left, zero);
    const auto J_right = numericJacobian<3, G::kDoF>(right, zero);
    EXPECT_LT(maxAbsDiff(T.actionJacobianLeft(p), J_left), kJacTol<S> * (1.0 + dnorm(J_left)));
    if constexpr (G::kDoF > 3) {
      EXPECT_LT(maxAbsDiff(T.actionJacobianRight(p), J_right), kJacTol<S> * (1.0 + dnorm(J_right)));
    }
  }
}

TYPED_TEST(LieGroupTest, FloatMatchesDoubleNearZero) {
  using G = TypeParam;
  using S = typename G::Scalar;
  using Gd = DoubleOf<G>;
  // The small-angle branches must give full Scalar precision, not just "no NaN".
  for (const double angle : {1e-7, 1e-5, 1e-3}) {
    for (const auto& xi0 : sampleTangents<G>(1.0, 1, 7)) {
      const double n = dnorm(xi0.template segment<3>(G::kDoF == 3 ? 0 : 3));
      if (n < 0.5) {
        continue;
      }
      auto xi = xi0;
      if constexpr (G::kDoF == 3) {
        xi *= static_cast<S>(angle / n);
      } else {
        xi.template segment<3>(3) *= static_cast<S>(angle / n);
      }
      const auto xd = xi.template cast<double>();
      const double tol =
          4 * static_cast<double>(std::numeric_limits<S>::epsilon()) * (1.0 + dnorm(xd));
      EXPECT_LT(maxAbsDiff(G::exp(xi).matrix(), Gd::exp(xd).matrix()), tol);
      EXPECT_LT(maxAbsDiff(G::exp(xi).log(), xd), 4 * tol);
      EXPECT_LT(maxAbsDiff(G::leftJacobian(xi), Gd::leftJacobian(xd)), 4 * tol);
      EXPECT_LT(maxAbsDiff(G::leftJacobianInverse(xi), Gd::leftJacobianInverse(xd)), 4 * tol);
    }
  }
}

TYPED_TEST(LieGroupTest, CastRoundTrip) {
  using G = TypeParam;
  using S = typename G::Scalar;
  for (const auto& xi : sampleTangents<G>()) {
    const G T = G::exp(xi);
    const G back = T.template cast<double>().template cast<S>();
    EXPECT_LT(groupDistance(back, T), kTol<S>);
  }
}

// The harness must be able to fail: a plausible but wrong left Jacobian (first order only,
// I + ad/2) has to exceed the tolerance at a generic angle.
TEST(LieGroupHarness, LeftJacobianCheckRejectsWrongFormula) {
  Eigen::Matrix<double, 6, 1> xi;
  xi << 0.3, -0.2, 0.5, 0.4, -0.6, 0.2;
  const auto f = [&](const Eigen::Matrix<double, 6, 1>& x) -> Eigen::Matrix<double, 6, 1> {
    return (SE3d::exp(x) * SE3d::exp(xi).inverse()).log();
  };
  const auto J_num = numericJacobian<6, 6>(f, xi);
  const Eigen::Matrix<double, 6, 6> wrong =
      Eigen::Matrix<double, 6, 6>::Identity() + 0.5 * SE3d::ad(xi);
  EXPECT_GT(maxAbsDiff(wrong, J_num), 100 * kJacTol<float> * (1.0 + dnorm(J_num)));
  EXPECT_LT(maxAbsDiff(SE3d::leftJacobian(xi), J_num), kJacTol<double> * (1.0 + dnorm(J_num)));
}

TEST(LieGroupHarness, LogNearPiKeepsAngle) {
  // A rotation of exactly pi about z, given as a matrix: log must return angle pi, not NaN.
  Eigen::Matrix3d R = Eigen::Vector3d(-1, -1, 1).asDiagonal();
  const Eigen::Vector3d w = SO3d(R).log();
  EXPECT_NEAR(dnorm(w), std::numbers::pi, 1e-12);
  EXPECT_NEAR(std::abs(w.z()), std::numbers::pi, 1e-12);
  const SE3d T(R, Eigen::Vector3d(1, 2, 3));
  EXPECT_LT(maxAbsDiff(SE3d::exp(T.log()).matrix(), T.matrix()), 1e-12);
}

TEST(LieGroupHarness, SE3ExpHasKnownValue) {
  // Pure translation and a quarter turn about z, checked against hand-computed values.
  Eigen::Matrix<double, 6, 1> xi;
  xi << 1, 2, 3, 0, 0, 0;
  EXPECT_LT(maxAbsDiff(SE3d::exp(xi).translation(), Eigen::Vector3d(1, 2, 3)), 1e-15);
  xi << 0, 0, 0, 0, 0, std::numbers::pi / 2;
  const Eigen::Vector3d x = SE3d::exp(xi) * Eigen::Vector3d(1, 0, 0);
  EXPECT_LT(maxAbsDiff(x, Eigen::Vector3d(0, 1, 0)), 1e-15);
  // Screw motion: translation along the rotation axis is unchanged by Jl.
  xi << 0, 0, 2, 0, 0, 1.0;
  EXPECT_LT(maxAbsDiff(SE3d::exp(xi).translation(), Eigen::Vector3d(0, 0, 2)), 1e-15);
}

TEST(LieGroupHarness, Sim3ScaleAndInverse) {
  Eigen::Matrix<double, 7, 1> xi;
  xi << 0, 0, 0, 0, 0, 0, std::log(2.0);
  const Sim3d S = Sim3d::exp(xi);
  EXPECT_NEAR(S.scale(), 2.0, 1e-15);
  EXPECT_LT(maxAbsDiff(S * Eigen::Vector3d(1, 2, 3), Eigen::Vector3d(2, 4, 6)), 1e-15);
  EXPECT_NEAR(S.inverse().scale(), 0.5, 1e-15);
}

}  // namespace
}  // namespace lumaslam
