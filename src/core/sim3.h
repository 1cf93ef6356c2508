#pragma once
// Sim(3): similarity transforms S = (s, R, t), acting on points as S * p = s R p + t; used for
// monocular loop closure, where scale drifts. Hand-written on Eigen (no Sophus); see so3.h.
//
// Tangent order xi = (upsilon, omega, sigma), sigma = log(s):
//   hat(xi) = [sigma I + hat(omega)  upsilon; 0 0].
// exp uses the closed form of W = integral_0^1 exp(tau (sigma I + hat(omega))) dtau (t = W
// upsilon), with a moment series when omega is small. The left/right Jacobians of exp are NOT
// closed form: they are phi1(+-ad(xi)) with phi1(X) = sum_k X^k/(k+1)!, evaluated by scaling and
// squaring (Taylor on X/2^s, then phi1(2X) = (I + exp(X)) phi1(X)/2), which converges for every xi;
// their inverses are a 7x7 LU solve. These are slower than SE3's and are meant for loop closure,
// not per-point use.
//
// Thread-safety: value types, reentrant.

#include <cmath>
#include <limits>

#include <Eigen/Core>
#include <Eigen/LU>

#include "core/se3.h"
#include "core/so3.h"

namespace lumaslam {

namespace lie_detail {

// m_n(sigma) = integral_0^1 tau^n exp(sigma tau) dtau for n = 0..N-1.
template <typename Scalar, int N>
Eigen::Matrix<Scalar, N, 1> expMoments(Scalar sigma) {
  Eigen::Matrix<Scalar, N, 1> m;
  if (std::abs(sigma) < Scalar(2)) {
    // Power series sum_k sigma^k / (k! (n+k+1)); the forward recursion below would amplify
    // rounding by n/|sigma| per step here.
    for (int n = 0; n < N; ++n) {
      Scalar term = Scalar(1);  // sigma^k / k!
      Scalar sum = Scalar(0);
      for (int k = 0; k < 40; ++k) {
        const Scalar add = term / static_cast<Scalar>(n + k + 1);
        sum += add;
        if (std::abs(add) < std::numeric_limits<Scalar>::epsilon() * Scalar(0.01) * sum) {
          break;
        }
        term *= sigma / static_cast<Scalar>(k + 1);
      }
      m[n] = sum;
    }
  } else {
    const Scalar es = std::exp(sigma);
    m[0] = std::expm1(sigma) / sigma;
    for (int n = 1; n < N; ++n) {
      m[n] = (es - static_cast<Scalar>(n) * m[n - 1]) / sigma;
    }
  }
  return m;
}

// W(omega, sigma) = a I + b hat(omega) + c hat(omega)^2.
template <typename Scalar>
Eigen::Matrix<Scalar, 3, 3> sim3W(const Eigen::Matrix<Scalar, 3, 1>& omega, Scalar sigma) {
  const Scalar theta_sq = omega.squaredNorm();
  const Scalar theta = std::sqrt(theta_sq);
  Scalar a;
  Scalar b;
  Scalar c;
  if (theta < kTaylorAngle<Scalar>) {
    // sin/cos expanded in theta under the integral: b = sum (-1)^j t^2j m_{2j+1}/(2j+1)!, etc.
    const auto m = expMoments<Scalar, 9>(sigma);
    const Scalar t2 = theta_sq;
    const Scalar t4 = t2 * t2;
    const Scalar t6 = t4 * t2;
    a = m[0];
    b = m[1] - t2 * m[3] / Scalar(6) + t4 * m[5] / Scalar(120) - t6 * m[7] / Scalar(5040);
    c = m[2] / Scalar(2) - t2 * m[4] / Scalar(24) + t4 * m[6] / Scalar(720) -
        t6 * m[8] / Scalar(40320);
  } else {
    const Scalar es = std::exp(sigma);
    a = (std::abs(sigma) < std::numeric_limits<Scalar>::min()) ? Scalar(1)
                                                               : std::expm1(sigma) / sigma;
    const Scalar s = std::sin(theta);
    const Scalar co = std::cos(theta);
    const Scalar den = sigma * sigma + theta_sq;
    const Scalar int_sin = (es * (sigma * s - theta * co) + theta) / den;
    const Scalar int_cos = (es * (sigma * co + theta * s) - sigma) / den;
    b = int_sin / theta;
    c = (a - int_cos) / theta_sq;
  }
  const Eigen::Matrix<Scalar, 3, 3> K = SO3<Scalar>::hat(omega);
  return a * Eigen::Matrix<Scalar, 3, 3>::Identity() + b * K + c * K * K;
}

// phi1(X) = sum_k X^k/(k+1)! by scaling and squaring.
template <typename Scalar, int N>
Eigen::Matrix<Scalar, N, N> phi1(const Eigen::Matrix<Scalar, N, N>& X) {
  using Matrix = Eigen::Matrix<Scalar, N, N>;
  Scalar norm = X.cwiseAbs().rowwise().sum().maxCoeff();
  int squarings = 0;
  while (norm > Scalar(0.5) && squarings < 40) {
    norm *= Scalar(0.5);
    ++squarings;
  }
  const Matrix Y = X * std::ldexp(Scalar(1), -squarings);
  // |Y| <= 1/2: 0.5^k/(k+1)! is below double epsilon at k = 14, float epsilon at k = 8.
  constexpr int kTerms = std::is_same_v<Scalar, float> ? 8 : 14;
  Matrix term = Matrix::Identity();
  Matrix E = Matrix::Identity();
  Matrix P = Matrix::Identity();
  for (int k = 1; k <= kTerms; ++k) {
    term = (term * Y) / static_cast<Scalar>(k);
    E += term;
    P += term / static_cast<Scalar>(k + 1);
  }
  for (int i = 0; i < squarings; ++i) {
    P = Scalar(0.5) * (Matrix::Identity() + E) * P;
    E = E * E;
  }
  return P;
}

}  // namespace lie_detail

template <typename ScalarT>
class Sim3 {
 public:
  using Scalar = ScalarT;
  static constexpr int kDoF = 7;
  using Tangent = Eigen::Matrix<Scalar, 7, 1>;
  using Point = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  using Matrix4 = Eigen::Matrix<Scalar, 4, 4>;
  using Matrix7 = Eigen::Matrix<Scalar, 7, 7>;
  using Adjoint = Matrix7;
  using Quaternion = Eigen::Quaternion<Scalar>;
  using ActionJacobian = Eigen::Matrix<Scalar, 3, 7>;

  Sim3() : t_(Point::Zero()) {}
  // scale must be > 0 (asserted by nothing: callers construct from estimates they checked).
  Sim3(Scalar scale, const SO3<Scalar>& R, const Point& t) : scale_(scale), R_(R), t_(t) {}
  Sim3(Scalar scale, const Matrix3& R, const Point& t) : scale_(scale), R_(R), t_(t) {}
  Sim3(Scalar scale, const Quaternion& q, const Point& t) : scale_(scale), R_(q), t_(t) {}
  explicit Sim3(const SE3<Scalar>& T) : R_(T.so3()), t_(T.translation()) {}

  static Sim3 exp(const Tangent& xi) {
    const Point omega = xi.template segment<3>(3);
    const Scalar sigma = xi[6];
    return Sim3(std::exp(sigma), SO3<Scalar>::exp(omega),
                lie_detail::sim3W(omega, sigma) * xi.template head<3>());
  }
  // (upsilon, omega, sigma) with |omega| <= pi.
  [[nodiscard]] Tangent log() const {
    Tangent xi;
    const Point omega = R_.log();
    const Scalar sigma = std::log(scale_);
    // W = a I + b K + c K^2 is invertible for |omega| < 2 pi; a 3x3 inverse is closed form.
    xi.template head<3>() = lie_detail::sim3W(omega, sigma).inverse() * t_;
    xi.template segment<3>(3) = omega;
    xi[6] = sigma;
    return xi;
  }

  [[nodiscard]] Sim3 inverse() const {
    const SO3<Scalar> R_inv = R_.inverse();
    const Scalar s_inv = Scalar(1) / scale_;
    return Sim3(s_inv, R_inv, -s_inv * (R_inv * t_));
  }
  Sim3 operator*(const Sim3& o) const {
    return Sim3(scale_ * o.scale_, R_ * o.R_, scale_ * (R_ * o.t_) + t_);
  }
  Sim3& operator*=(const Sim3& o) { return *this = *this * o; }
  Point operator*(const Point& p) const { return scale_ * (R_ * p) + t_; }

  [[nodiscard]] Matrix4 matrix() const {
    Matrix4 S = Matrix4::Identity();
    S.template topLeftCorner<3, 3>() = scale_ * R_.matrix();
    S.template topRightCorner<3, 1>() = t_;
    return S;
  }
  [[nodiscard]] Matrix3 rotationMatrix() const { return R_.matrix(); }
  [[nodiscard]] const SO3<Scalar>& so3() const { return R_; }
  [[nodiscard]] const Quaternion& unitQuaternion() const { return R_.unitQuaternion(); }
  [[nodiscard]] Scalar scale() const { return scale_; }
  [[nodiscard]] const Point& translation() const { return t_; }
  Point& translation() { return t_; }
  // The rigid part (R, t), dropping the scale.
  [[nodiscard]] SE3<Scalar> toSE3() const { return SE3<Scalar>(R_, t_); }

  // Adj(S) = [sR hat(t)R -t; 0 R 0; 0 0 1].
  [[nodiscard]] Adjoint adjoint() const {
    const Matrix3 R = R_.matrix();
    Adjoint A = Adjoint::Zero();
    A.template block<3, 3>(0, 0) = scale_ * R;
    A.template block<3, 3>(0, 3) = SO3<Scalar>::hat(t_) * R;
    A.template block<3, 1>(0, 6) = -t_;
    A.template block<3, 3>(3, 3) = R;
    A(6, 6) = Scalar(1);
    return A;
  }

  template <typename NewScalar>
  [[nodiscard]] Sim3<NewScalar> cast() const {
    return Sim3<NewScalar>(static_cast<NewScalar>(scale_), R_.template cast<NewScalar>(),
                           t_.template cast<NewScalar>());
  }

  static Matrix4 hat(const Tangent& xi) {
    Matrix4 X = Matrix4::Zero();
    X.template topLeftCorner<3, 3>() =
        SO3<Scalar>::hat(xi.template segment<3>(3)) + xi[6] * Matrix3::Identity();
    X.template topRightCorner<3, 1>() = xi.template head<3>();
    return X;
  }
  static Tangent vee(const Matrix4& X) {
    Tangent xi;
    const Matrix3 M = X.template topLeftCorner<3, 3>();
    xi.template head<3>() = X.template topRightCorner<3, 1>();
    xi.template segment<3>(3) = SO3<Scalar>::vee(Scalar(0.5) * (M - M.transpose()));
    xi[6] = M.trace() / Scalar(3);
    return xi;
  }
  // ad(a) b = vee([hat(a), hat(b)]).
  static Matrix7 ad(const Tangent& xi) {
    const Point upsilon = xi.template head<3>();
    const Matrix3 W = SO3<Scalar>::hat(xi.template segment<3>(3));
    Matrix7 A = Matrix7::Zero();
    A.template block<3, 3>(0, 0) = W + xi[6] * Matrix3::Identity();
    A.template block<3, 3>(0, 3) = SO3<Scalar>::hat(upsilon);
    A.template block<3, 1>(0, 6) = -upsilon;
    A.template block<3, 3>(3, 3) = W;
    return A;
  }

  static Matrix7 leftJacobian(const Tangent& xi) { return lie_detail::phi1<Scalar, 7>(ad(xi)); }
  static Matrix7 rightJacobian(const Tangent& xi) { return lie_detail::phi1<Scalar, 7>(-ad(xi)); }
  static Matrix7 leftJacobianInverse(const Tangent& xi) { return leftJacobian(xi).inverse(); }
  static Matrix7 rightJacobianInverse(const Tangent& xi) { return rightJacobian(xi).inverse(); }

  // d(exp(d) * S * p)/d(d) at d = 0 = [I, -hat(S p), S p].
  [[nodiscard]] ActionJacobian actionJacobianLeft(const Point& p) const {
    return actionJacobianAt(*this * p);
  }
  static ActionJacobian actionJacobianAt(const Point& q) {
    ActionJacobian J;
    J.template leftCols<3>().setIdentity();
    J.template block<3, 3>(0, 3) = -SO3<Scalar>::hat(q);
    J.template rightCols<1>() = q;
    return J;
  }
  // d(S * exp(d) * p)/d(d) at d = 0 = s R [I, -hat(p), p].
  [[nodiscard]] ActionJacobian actionJacobianRight(const Point& p) const {
    const Matrix3 M = scale_ * R_.matrix();
    ActionJacobian J;
    J.template leftCols<3>() = M;
    J.template block<3, 3>(0, 3) = -M * SO3<Scalar>::hat(p);
    J.template rightCols<1>() = M * p;
    return J;
  }

 private:
  Scalar scale_ = Scalar(1);
  SO3<Scalar> R_;
  Point t_;
};

using Sim3d = Sim3<double>;
using Sim3f = Sim3<float>;

}  // namespace lumaslam
