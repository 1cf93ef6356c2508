#pragma once
// SE(3): rigid transforms T = (R, t), acting on points as T * p = R p + t. Hand-written on Eigen
// (Sophus is not available to us); see so3.h for the shared conventions.
//
// Tangent order xi = (upsilon, omega): translational part first, rotation vector second, as in
// Sophus, so hat(xi) = [hat(omega) upsilon; 0 0].
// Jacobians of exp are Barfoot's closed form ("State Estimation for Robotics", eq. 7.86):
//   Jl(xi) = [Jl(omega) Q(upsilon, omega); 0 Jl(omega)],  Jr(xi) = Jl(-xi).
// Name transforms by frames: T_world_cam maps camera coordinates into world coordinates.
//
// Thread-safety: value types, reentrant.

#include <Eigen/Core>

#include "core/so3.h"

namespace lumaslam {

namespace lie_detail {

// The two high-order coefficients of Barfoot's Q matrix, whose closed forms cancel to O(t^4)
// and O(t^5): their series are used up to a larger angle than the SO(3) ones, with six terms
// (truncation ~t^12/16! < 2e-17 at t = 0.5).
template <typename Scalar>
struct QCoefficients {
  Scalar e;  // (t^2 + 2 cos t - 2)/(2 t^4)
  Scalar f;  // (2 t - 3 sin t + t cos t)/(2 t^5)
};

template <typename Scalar>
QCoefficients<Scalar> qCoefficients(Scalar theta_sq) {
  QCoefficients<Scalar> k{};
  const Scalar theta = std::sqrt(theta_sq);
  if (theta < Scalar(0.5)) {
    // e = sum_m (-1)^m t^2m / (2m+4)!,  f = sum_m (-1)^m (m+1) t^2m / (2m+5)!
    Scalar fact_e = Scalar(24);   // (2m+4)!
    Scalar fact_f = Scalar(120);  // (2m+5)!
    Scalar power = Scalar(1);
    k.e = Scalar(0);
    k.f = Scalar(0);
    for (int m = 0; m < 6; ++m) {
      const Scalar sign = (m % 2 == 0) ? Scalar(1) : Scalar(-1);
      k.e += sign * power / fact_e;
      k.f += sign * static_cast<Scalar>(m + 1) * power / fact_f;
      power *= theta_sq;
      fact_e *= static_cast<Scalar>((2 * m + 5) * (2 * m + 6));
      fact_f *= static_cast<Scalar>((2 * m + 6) * (2 * m + 7));
    }
  } else {
    const Scalar s = std::sin(theta);
    const Scalar co = std::cos(theta);
    const Scalar t4 = theta_sq * theta_sq;
    k.e = (theta_sq + Scalar(2) * co - Scalar(2)) / (Scalar(2) * t4);
    k.f = (Scalar(2) * theta - Scalar(3) * s + theta * co) / (Scalar(2) * t4 * theta);
  }
  return k;
}

}  // namespace lie_detail

template <typename ScalarT>
class SE3 {
 public:
  using Scalar = ScalarT;
  static constexpr int kDoF = 6;
  using Tangent = Eigen::Matrix<Scalar, 6, 1>;
  using Point = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  using Matrix4 = Eigen::Matrix<Scalar, 4, 4>;
  using Matrix6 = Eigen::Matrix<Scalar, 6, 6>;
  using Adjoint = Matrix6;
  using Quaternion = Eigen::Quaternion<Scalar>;
  using ActionJacobian = Eigen::Matrix<Scalar, 3, 6>;

  SE3() : t_(Point::Zero()) {}
  SE3(const SO3<Scalar>& R, const Point& t) : R_(R), t_(t) {}
  SE3(const Matrix3& R, const Point& t) : R_(R), t_(t) {}
  SE3(const Quaternion& q, const Point& t) : R_(q), t_(t) {}
  // Homogeneous 4x4 [R t; 0 1]; the last row is not checked.
  explicit SE3(const Matrix4& T)
      : R_(Matrix3(T.template topLeftCorner<3, 3>())), t_(T.template topRightCorner<3, 1>()) {}

  static SE3 exp(const Tangent& xi) {
    const Point omega = xi.template tail<3>();
    return SE3(SO3<Scalar>::exp(omega), SO3<Scalar>::leftJacobian(omega) * xi.template head<3>());
  }
  // (upsilon, omega) with |omega| <= pi.
  [[nodiscard]] Tangent log() const {
    Tangent xi;
    const Point omega = R_.log();
    xi.template head<3>() = SO3<Scalar>::leftJacobianInverse(omega) * t_;
    xi.template tail<3>() = omega;
    return xi;
  }

  [[nodiscard]] SE3 inverse() const {
    const SO3<Scalar> R_inv = R_.inverse();
    return SE3(R_inv, -(R_inv * t_));
  }
  SE3 operator*(const SE3& other) const { return SE3(R_ * other.R_, R_ * other.t_ + t_); }
  SE3& operator*=(const SE3& other) { return *this = *this * other; }
  Point operator*(const Point& p) const { return R_ * p + t_; }

  [[nodiscard]] Matrix4 matrix() const {
    Matrix4 T = Matrix4::Identity();
    T.template topLeftCorner<3, 3>() = R_.matrix();
    T.template topRightCorner<3, 1>() = t_;
    return T;
  }
  [[nodiscard]] Eigen::Matrix<Scalar, 3, 4> matrix3x4() const {
    return matrix().template topRows<3>();
  }
  [[nodiscard]] Matrix3 rotationMatrix() const { return R_.matrix(); }
  [[nodiscard]] const SO3<Scalar>& so3() const { return R_; }
  [[nodiscard]] const Quaternion& unitQuaternion() const { return R_.unitQuaternion(); }
  [[nodiscard]] const Point& translation() const { return t_; }
  Point& translation() { return t_; }

  // Adj(T) = [R hat(t) R; 0 R]: exp(Adj(T) xi) = T exp(xi) T^-1.
  [[nodiscard]] Adjoint adjoint() const {
    const Matrix3 R = R_.matrix();
    Adjoint A;
    A.template topLeftCorner<3, 3>() = R;
    A.template topRightCorner<3, 3>() = SO3<Scalar>::hat(t_) * R;
    A.template bottomLeftCorner<3, 3>().setZero();
    A.template bottomRightCorner<3, 3>() = R;
    return A;
  }

  template <typename NewScalar>
  [[nodiscard]] SE3<NewScalar> cast() const {
    return SE3<NewScalar>(R_.template cast<NewScalar>(), t_.template cast<NewScalar>());
  }

  static Matrix4 hat(const Tangent& xi) {
    Matrix4 X = Matrix4::Zero();
    X.template topLeftCorner<3, 3>() = SO3<Scalar>::hat(xi.template tail<3>());
    X.template topRightCorner<3, 1>() = xi.template head<3>();
    return X;
  }
  static Tangent vee(const Matrix4& X) {
    Tangent xi;
    xi.template head<3>() = X.template topRightCorner<3, 1>();
    xi.template tail<3>() = SO3<Scalar>::vee(X.template topLeftCorner<3, 3>());
    return xi;
  }
  // Lie bracket matrix: ad(a) b = vee(hat(a) hat(b) - hat(b) hat(a)).
  static Matrix6 ad(const Tangent& xi) {
    Matrix6 A;
    const Matrix3 W = SO3<Scalar>::hat(xi.template tail<3>());
    A.template topLeftCorner<3, 3>() = W;
    A.template topRightCorner<3, 3>() = SO3<Scalar>::hat(xi.template head<3>());
    A.template bottomLeftCorner<3, 3>().setZero();
    A.template bottomRightCorner<3, 3>() = W;
    return A;
  }

  // Barfoot's Q(upsilon, omega): the upper-right block of Jl.
  static Matrix3 jacobianQ(const Point& upsilon, const Point& omega) {
    const Scalar theta_sq = omega.squaredNorm();
    const auto k = lie_detail::so3Coefficients(theta_sq);
    const auto q = lie_detail::qCoefficients(theta_sq);
    const Matrix3 P = SO3<Scalar>::hat(upsilon);
    const Matrix3 W = SO3<Scalar>::hat(omega);
    const Matrix3 WP = W * P;
    const Matrix3 PW = P * W;
    const Matrix3 X = WP * W;  // W P W
    return Scalar(0.5) * P + k.c * (WP + PW + X) + q.e * (W * WP + PW * W - Scalar(3) * X) +
           q.f * (X * W + W * X);
  }

  static Matrix6 leftJacobian(const Tangent& xi) {
    const Point omega = xi.template tail<3>();
    const Matrix3 J = SO3<Scalar>::leftJacobian(omega);
    Matrix6 Jl;
    Jl.template topLeftCorner<3, 3>() = J;
    Jl.template topRightCorner<3, 3>() = jacobianQ(xi.template head<3>(), omega);
    Jl.template bottomLeftCorner<3, 3>().setZero();
    Jl.template bottomRightCorner<3, 3>() = J;
    return Jl;
  }
  // Block inverse: [J Q; 0 J]^-1 = [J^-1, -J^-1 Q J^-1; 0 J^-1].
  static Matrix6 leftJacobianInverse(const Tangent& xi) {
    const Point omega = xi.template tail<3>();
    const Matrix3 J_inv = SO3<Scalar>::leftJacobianInverse(omega);
    Matrix6 Jl_inv;
    Jl_inv.template topLeftCorner<3, 3>() = J_inv;
    Jl_inv.template topRightCorner<3, 3>() =
        -J_inv * jacobianQ(xi.template head<3>(), omega) * J_inv;
    Jl_inv.template bottomLeftCorner<3, 3>().setZero();
    Jl_inv.template bottomRightCorner<3, 3>() = J_inv;
    return Jl_inv;
  }
  static Matrix6 rightJacobian(const Tangent& xi) { return leftJacobian(-xi); }
  static Matrix6 rightJacobianInverse(const Tangent& xi) { return leftJacobianInverse(-xi); }

  // d(exp(d) * T * p)/d(d) at d = 0 = [I, -hat(T p)]. This is the left-perturbation Jacobian that
  // tracking uses for T_cam_world updates T <- exp(d) T.
  [[nodiscard]] ActionJacobian actionJacobianLeft(const Point& p) const {
    return actionJacobianAt(*this * p);
  }
  // The same, given the already transformed point q = T p (tracking has it from projecting).
  static ActionJacobian actionJacobianAt(const Point& q) {
    ActionJacobian J;
    J.template leftCols<3>().setIdentity();
    J.template rightCols<3>() = -SO3<Scalar>::hat(q);
    return J;
  }
  // d(T * exp(d) * p)/d(d) at d = 0 = R [I, -hat(p)].
  [[nodiscard]] ActionJacobian actionJacobianRight(const Point& p) const {
    const Matrix3 R = R_.matrix();
    ActionJacobian J;
    J.template leftCols<3>() = R;
    J.template rightCols<3>() = -R * SO3<Scalar>::hat(p);
    return J;
  }

 private:
  SO3<Scalar> R_;
  Point t_;
};

using SE3d = SE3<double>;
using SE3f = SE3<float>;

}  // namespace lumaslam
