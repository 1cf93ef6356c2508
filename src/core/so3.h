#pragma once
// SO(3): 3D rotations stored as a unit quaternion, with exp/log, adjoint and the left/right
// Jacobians of exp in closed form.
//
// Sophus is not packaged for our Debian base, so the Lie groups of core/ (so3.h, se3.h, sim3.h)
// are written here directly on Eigen. They follow the usual conventions of the field (and of
// Sophus, so that formulas from papers drop in): the tangent vector omega is the rotation axis
// times the angle, exp(omega) = I + sin(t)/t W + (1-cos(t))/t^2 W^2 with W = hat(omega).
//
// Jacobian conventions (Barfoot, "State Estimation for Robotics", sec. 7.1.5):
//   exp(omega + d) ~= exp(Jl(omega) d) * exp(omega)     (left Jacobian)
//   exp(omega + d) ~= exp(omega) * exp(Jr(omega) d)     (right Jacobian), Jr(omega) = Jl(-omega).
//
// Quaternion order: Eigen's, i.e. constructor Quaternion(w, x, y, z), coeffs() = (x, y, z, w).
//
// Thread-safety: value types, reentrant.

#include <cmath>
#include <limits>
#include <type_traits>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace lumaslam {

namespace lie_detail {

// Below this angle the closed-form coefficients below lose digits to cancellation (e.g.
// (t - sin t)/t^3), so their Taylor series are used instead. The series keep four terms, so the
// truncation error at the threshold is below the Scalar's epsilon in both float and double.
template <typename Scalar>
constexpr Scalar kTaylorAngle = std::is_same_v<Scalar, float> ? Scalar(0.3) : Scalar(0.05);

// Coefficients of the SO(3) exponential and of its Jacobians, all as functions of theta^2 so
// that the small-angle series and the closed forms share one place.
template <typename Scalar>
struct So3Coefficients {
  Scalar a;  // sin(t)/t
  Scalar b;  // (1 - cos t)/t^2
  Scalar c;  // (t - sin t)/t^3
  Scalar d;  // (1 - (t/2) cot(t/2))/t^2, the W^2 coefficient of Jl^-1
};

template <typename Scalar>
So3Coefficients<Scalar> so3Coefficients(Scalar theta_sq) {
  So3Coefficients<Scalar> k{};
  const Scalar theta = std::sqrt(theta_sq);
  if (theta < kTaylorAngle<Scalar>) {
    const Scalar t2 = theta_sq;
    const Scalar t4 = t2 * t2;
    const Scalar t6 = t4 * t2;
    k.a = Scalar(1) - t2 / Scalar(6) + t4 / Scalar(120) - t6 / Scalar(5040);
    k.b = Scalar(0.5) - t2 / Scalar(24) + t4 / Scalar(720) - t6 / Scalar(40320);
    k.c = Scalar(1) / Scalar(6) - t2 / Scalar(120) + t4 / Scalar(5040) - t6 / Scalar(362880);
    k.d = Scalar(1) / Scalar(12) + t2 / Scalar(720) + t4 / Scalar(30240) + t6 / Scalar(1209600);
  } else {
    const Scalar s = std::sin(theta);
    const Scalar co = std::cos(theta);
    k.a = s / theta;
    k.b = (Scalar(1) - co) / theta_sq;
    k.c = (theta - s) / (theta_sq * theta);
    // cot(t/2) = (1 + cos t)/sin t = sin t/(1 - cos t); the second form stays finite at t = pi.
    const Scalar half_cot = Scalar(0.5) * theta * s / (Scalar(1) - co);
    k.d = (Scalar(1) - half_cot) / theta_sq;
  }
  return k;
}

}  // namespace lie_detail

template <typename ScalarT>
class SO3 {
 public:
  using Scalar = ScalarT;
  static constexpr int kDoF = 3;
  using Tangent = Eigen::Matrix<Scalar, 3, 1>;
  using Point = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  using Adjoint = Eigen::Matrix<Scalar, 3, 3>;
  using Quaternion = Eigen::Quaternion<Scalar>;

  SO3() : q_(Quaternion::Identity()) {}
  // Normalises q, so a nearly-unit quaternion read from a file is accepted.
  explicit SO3(const Quaternion& q) : q_(q.normalized()) {}
  // R must be a rotation matrix (orthonormal, det +1); Eigen's conversion is Shepperd's method.
  explicit SO3(const Matrix3& R) : q_(Quaternion(R).normalized()) {}

  static SO3 exp(const Tangent& omega) {
    const Scalar theta_sq = omega.squaredNorm();
    const Scalar theta = std::sqrt(theta_sq);
    Scalar w;
    Scalar k;  // sin(t/2)/t
    // sin(t/2)/t has no cancellation, only 0/0 at t = 0: the series is needed only where its
    // t^2 term is already below epsilon.
    if (theta_sq < std::numeric_limits<Scalar>::epsilon()) {
      w = Scalar(1) - theta_sq / Scalar(8);
      k = Scalar(0.5) - theta_sq / Scalar(48);
    } else {
      w = std::cos(Scalar(0.5) * theta);
      k = std::sin(Scalar(0.5) * theta) / theta;
    }
    SO3 r;
    r.q_ = Quaternion(w, k * omega.x(), k * omega.y(), k * omega.z());
    r.q_.normalize();  // the series leaves |q| - 1 at the level of its truncation error
    return r;
  }

  // Rotation vector with |omega| in [0, pi]. atan2 of the quaternion parts stays accurate both
  // near zero and near pi, where acos/asin of a matrix trace would not.
  [[nodiscard]] Tangent log() const {
    Scalar w = q_.w();
    Eigen::Matrix<Scalar, 3, 1> v = q_.vec();
    if (w < Scalar(0)) {  // q and -q are the same rotation; pick the one with angle <= pi
      w = -w;
      v = -v;
    }
    const Scalar n_sq = v.squaredNorm();
    const Scalar n = std::sqrt(n_sq);
    Scalar factor;  // theta / |v|
    if (n_sq < std::numeric_limits<Scalar>::epsilon()) {
      // 2 atan(n/w)/n = (2/w)(1 - n^2/(3 w^2) + ...); only the 0/0 at n = 0 needs avoiding.
      factor = Scalar(2) / w * (Scalar(1) - n_sq / (Scalar(3) * w * w));
    } else {
      factor = Scalar(2) * std::atan2(n, w) / n;
    }
    return factor * v;
  }

  [[nodiscard]] SO3 inverse() const {
    SO3 r;
    r.q_ = q_.conjugate();
    return r;
  }
  SO3 operator*(const SO3& other) const {
    SO3 r;
    r.q_ = q_ * other.q_;
    // Renormalise so that long chains of products do not drift off the unit sphere.
    r.q_.normalize();
    return r;
  }
  SO3& operator*=(const SO3& other) { return *this = *this * other; }
  Point operator*(const Point& p) const { return q_ * p; }

  [[nodiscard]] Matrix3 matrix() const { return q_.toRotationMatrix(); }
  [[nodiscard]] Matrix3 rotationMatrix() const { return matrix(); }
  [[nodiscard]] const Quaternion& unitQuaternion() const { return q_; }
  // Adj(R) = R: exp(Adj xi) = R exp(xi) R^-1.
  [[nodiscard]] Adjoint adjoint() const { return matrix(); }

  template <typename NewScalar>
  [[nodiscard]] SO3<NewScalar> cast() const {
    return SO3<NewScalar>(q_.template cast<NewScalar>());
  }

  static Matrix3 hat(const Tangent& w) {
    Matrix3 W;
    W << Scalar(0), -w.z(), w.y(),  //
        w.z(), Scalar(0), -w.x(),   //
        -w.y(), w.x(), Scalar(0);
    return W;
  }
  static Tangent vee(const Matrix3& W) { return Tangent(W(2, 1), W(0, 2), W(1, 0)); }

  // Jl(w) = I + b W + c W^2.
  static Matrix3 leftJacobian(const Tangent& omega) {
    const auto k = lie_detail::so3Coefficients(omega.squaredNorm());
    const Matrix3 W = hat(omega);
    return Matrix3::Identity() + k.b * W + k.c * W * W;
  }
  // Jl^-1(w) = I - W/2 + d W^2; finite for |w| < 2 pi, so everywhere log() can return.
  static Matrix3 leftJacobianInverse(const Tangent& omega) {
    const auto k = lie_detail::so3Coefficients(omega.squaredNorm());
    const Matrix3 W = hat(omega);
    return Matrix3::Identity() - Scalar(0.5) * W + k.d * W * W;
  }
  static Matrix3 rightJacobian(const Tangent& omega) { return leftJacobian(-omega); }
  static Matrix3 rightJacobianInverse(const Tangent& omega) { return leftJacobianInverse(-omega); }

  // d(exp(d) * R * p)/d(d) at d = 0, given the rotated point q = R p: -hat(q).
  [[nodiscard]] Matrix3 actionJacobianLeft(const Point& p) const { return -hat(*this * p); }

 private:
  Quaternion q_;
};

using SO3d = SO3<double>;
using SO3f = SO3<float>;

}  // namespace lumaslam
