#pragma once
// Camera projection models: Pinhole, RadTan (OpenCV plumb-bob), FOV (DSO's ATAN model) and
// Kannala-Brandt equidistant fisheye.
//
// Performance design: tracking projects hundreds of thousands of points per frame, so each model
// is a plain class template with inline, non-virtual project/unproject (PinholeModel<float> etc).
// CameraT<Scalar> wraps the four in a std::variant for code that must not care which model it
// has; a hot loop should call `camera.visit([&](const auto& model) { ...loop... })` so that the
// dispatch happens once per loop, not once per point.
//
// Conventions:
// - Pixel (0, 0) is the centre of the top-left pixel (see camera_spec.h); u is the column.
// - project() works on camera-frame points (z forward). It fails (returns false / nullopt) for
//   points the model cannot image: behind the camera for Pinhole/RadTan/FOV, outside the
//   monotonic range of the distortion polynomial for RadTan/KB. It does NOT check the image
//   bounds: use isInImage() for that.
// - unproject() returns a unit-norm bearing vector (a z = 1 ray does not exist beyond 90 degrees
//   for fisheye lenses). Divide by z for the z = 1 ray when z > 0.
// - projectJacobian is d(u, v)/d(x, y, z), 2x3.
//
// Thread-safety: immutable after construction; all methods const and reentrant.

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>
#include <type_traits>
#include <utility>
#include <variant>

#include <Eigen/Core>

#include "core/camera_spec.h"
#include "core/error.h"

namespace lumaslam {

// Shared parts of every model: image size, parameter vector and the pinhole (fx fy cx cy) part,
// which is always the first four parameters. Derived models provide
//   bool project(const Vec3& p, Vec2* uv, Mat23* J = nullptr) const;
//   bool unproject(const Vec2& uv, Vec3* bearing) const;
template <typename Derived, typename ScalarT, int N>
class CameraModelBase {
 public:
  using Scalar = ScalarT;
  using Vec2 = Eigen::Matrix<Scalar, 2, 1>;
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  using Mat23 = Eigen::Matrix<Scalar, 2, 3>;
  using Params = Eigen::Matrix<Scalar, N, 1>;
  static constexpr int kNumParams = N;

  [[nodiscard]] int width() const { return width_; }
  [[nodiscard]] int height() const { return height_; }
  [[nodiscard]] const Params& params() const { return params_; }
  [[nodiscard]] Scalar fx() const { return params_[0]; }
  [[nodiscard]] Scalar fy() const { return params_[1]; }
  [[nodiscard]] Scalar cx() const { return params_[2]; }
  [[nodiscard]] Scalar cy() const { return params_[3]; }

  // True when uv is at least `border` pixels inside [0, w-1] x [0, h-1], i.e. bilinear
  // interpolation at uv only touches existing pixels.
  [[nodiscard]] bool isInImage(const Vec2& uv, Scalar border = Scalar(0)) const {
    return uv.x() >= border && uv.y() >= border &&
           uv.x() <= static_cast<Scalar>(width_ - 1) - border &&
           uv.y() <= static_cast<Scalar>(height_ - 1) - border;
  }

  [[nodiscard]] std::optional<Vec2> project(const Vec3& p) const {
    Vec2 uv;
    if (derived().project(p, &uv, nullptr)) {
      return uv;
    }
    return std::nullopt;
  }
  // Zero where project() fails.
  [[nodiscard]] Mat23 projectJacobian(const Vec3& p) const {
    Vec2 uv;
    Mat23 J;
    if (!derived().project(p, &uv, &J)) {
      J.setZero();
    }
    return J;
  }
  [[nodiscard]] std::optional<Vec3> unproject(const Vec2& uv) const {
    Vec3 bearing;
    if (derived().unproject(uv, &bearing)) {
      return bearing;
    }
    return std::nullopt;
  }

 protected:
  CameraModelBase() = default;
  CameraModelBase(int width, int height, const Params& params)
      : width_(width), height_(height), params_(params) {}

  // Normalised image coordinates m -> pixels (and back).
  void toPixels(const Vec2& m, Vec2* uv) const {
    *uv = Vec2(fx() * m.x() + cx(), fy() * m.y() + cy());
  }
  [[nodiscard]] Vec2 toNormalised(const Vec2& uv) const {
    return Vec2((uv.x() - cx()) / fx(), (uv.y() - cy()) / fy());
  }
  // Points closer than this to the z = 0 plane are not projected by perspective models.
  static constexpr Scalar kMinDepth = std::numeric_limits<Scalar>::epsilon();

 private:
  [[nodiscard]] const Derived& derived() const { return static_cast<const Derived&>(*this); }

  int width_ = 0;
  int height_ = 0;
  Params params_ = Params::Zero();
};

// ---- Pinhole: u = fx x/z + cx -------------------------------------------------------------
template <typename ScalarT>
class PinholeModel : public CameraModelBase<PinholeModel<ScalarT>, ScalarT, 4> {
  using Base = CameraModelBase<PinholeModel<ScalarT>, ScalarT, 4>;

 public:
  using Base::project;
  using Base::unproject;
  using typename Base::Mat23;
  using typename Base::Params;
  using typename Base::Scalar;
  using typename Base::Vec2;
  using typename Base::Vec3;
  static constexpr CameraModelKind kKind = CameraModelKind::Pinhole;

  PinholeModel() = default;
  PinholeModel(int width, int height, const Params& params) : Base(width, height, params) {}

  bool project(const Vec3& p, Vec2* uv, Mat23* J = nullptr) const {
    if (!(p.z() > Base::kMinDepth)) {
      return false;
    }
    const Scalar iz = Scalar(1) / p.z();
    this->toPixels(Vec2(p.x() * iz, p.y() * iz), uv);
    if (J != nullptr) {
      *J << this->fx() * iz, Scalar(0), -this->fx() * p.x() * iz * iz,  //
          Scalar(0), this->fy() * iz, -this->fy() * p.y() * iz * iz;
    }
    return true;
  }
  bool unproject(const Vec2& uv, Vec3* bearing) const {
    const Vec2 m = this->toNormalised(uv);
    *bearing = Vec3(m.x(), m.y(), Scalar(1)).normalized();
    return true;
  }

  template <typename NewScalar>
  [[nodiscard]] PinholeModel<NewScalar> cast() const {
    return {this->width(), this->height(), this->params().template cast<NewScalar>()};
  }
};

// ---- RadTan: fx fy cx cy k1 k2 p1 p2 k3 (k3 = 0 when the file gives 8 values) ---------------
// Distortion on normalised coordinates x = X/Z:
//   d(x) = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + [2 p1 x y + p2 (r^2 + 2 x^2); p1 (r^2 + 2 y^2) + 2 p2
//   x y].
template <typename ScalarT>
class RadTanModel : public CameraModelBase<RadTanModel<ScalarT>, ScalarT, 9> {
  using Base = CameraModelBase<RadTanModel<ScalarT>, ScalarT, 9>;

 public:
  using Base::project;
  using Base::unproject;
  using typename Base::Mat23;
  using typename Base::Params;
  using typename Base::Scalar;
  using typename Base::Vec2;
  using typename Base::Vec3;
  using Mat22 = Eigen::Matrix<Scalar, 2, 2>;
  static constexpr CameraModelKind kKind = CameraModelKind::RadTan;

  RadTanModel() = default;
  RadTanModel(int width, int height, const Params& params)
      : Base(width, height, params), r2_max_(computeMaxRadiusSq(params)) {}

  bool project(const Vec3& p, Vec2* uv, Mat23* J = nullptr) const {
    if (!(p.z() > Base::kMinDepth)) {
      return false;
    }
    const Scalar iz = Scalar(1) / p.z();
    const Vec2 x(p.x() * iz, p.y() * iz);
    if (!(x.squaredNorm() <= r2_max_)) {
      return false;
    }
    Mat22 D;
    const Vec2 m = distort(x, J != nullptr ? &D : nullptr);
    this->toPixels(m, uv);
    if (J != nullptr) {
      Mat23 dx_dp;
      dx_dp << iz, Scalar(0), -x.x() * iz,  //
          Scalar(0), iz, -x.y() * iz;
      *J = Eigen::Matrix<Scalar, 2, 1>(this->fx(), this->fy()).asDiagonal() * (D * dx_dp);
    }
    return true;
  }

  // Newton's method on d(x) = m from x = m; fails when it does not converge or lands outside
  // the monotonic range (where the inverse is not unique).
  bool unproject(const Vec2& uv, Vec3* bearing) const {
    const Vec2 m = this->toNormalised(uv);
    Vec2 x = m;
    Mat22 D;
    constexpr Scalar kStepTolSq = std::is_same_v<Scalar, float> ? Scalar(1e-12) : Scalar(1e-24);
    bool converged = false;
    for (int it = 0; it < kMaxIterations; ++it) {
      const Vec2 e = distort(x, &D) - m;
      const Scalar det = D(0, 0) * D(1, 1) - D(0, 1) * D(1, 0);
      if (!(std::abs(det) > std::numeric_limits<Scalar>::min())) {
        return false;
      }
      const Vec2 step((D(1, 1) * e.x() - D(0, 1) * e.y()) / det,
                      (-D(1, 0) * e.x() + D(0, 0) * e.y()) / det);
      x -= step;
      if (step.squaredNorm() < kStepTolSq * (Scalar(1) + x.squaredNorm())) {
        converged = true;
        break;
      }
    }
    if (!converged || !(x.squaredNorm() <= r2_max_)) {
      return false;
    }
    *bearing = Vec3(x.x(), x.y(), Scalar(1)).normalized();
    return true;
  }

  // Normalised-plane distortion and its 2x2 Jacobian.
  Vec2 distort(const Vec2& x, Mat22* D) const {
    const Params& k = this->params();
    const Scalar k1 = k[4];
    const Scalar k2 = k[5];
    const Scalar p1 = k[6];
    const Scalar p2 = k[7];
    const Scalar k3 = k[8];
    const Scalar xx = x.x() * x.x();
    const Scalar yy = x.y() * x.y();
    const Scalar xy = x.x() * x.y();
    const Scalar r2 = xx + yy;
    const Scalar radial = Scalar(1) + r2 * (k1 + r2 * (k2 + r2 * k3));
    Vec2 m(x.x() * radial + Scalar(2) * p1 * xy + p2 * (r2 + Scalar(2) * xx),
           x.y() * radial + p1 * (r2 + Scalar(2) * yy) + Scalar(2) * p2 * xy);
    if (D != nullptr) {
      // d(radial)/d(r^2)
      const Scalar dradial = k1 + r2 * (Scalar(2) * k2 + Scalar(3) * k3 * r2);
      (*D)(0, 0) =
          radial + Scalar(2) * xx * dradial + Scalar(2) * p1 * x.y() + Scalar(6) * p2 * x.x();
      (*D)(0, 1) = Scalar(2) * xy * dradial + Scalar(2) * p1 * x.x() + Scalar(2) * p2 * x.y();
      (*D)(1, 0) = (*D)(0, 1);
      (*D)(1, 1) =
          radial + Scalar(2) * yy * dradial + Scalar(6) * p1 * x.y() + Scalar(2) * p2 * x.x();
    }
    return m;
  }

  // Squared normalised radius up to which the radial part is monotonic (infinity if it is up to
  // the scanned r = 10, i.e. 84 degrees off-axis).
  [[nodiscard]] Scalar maxRadiusSq() const { return r2_max_; }

  template <typename NewScalar>
  [[nodiscard]] RadTanModel<NewScalar> cast() const {
    return {this->width(), this->height(), this->params().template cast<NewScalar>()};
  }

 private:
  static constexpr int kMaxIterations = 20;

  static Scalar computeMaxRadiusSq(const Params& k) {
    // d/dr [r (1 + k1 r^2 + k2 r^4 + k3 r^6)] = 1 + 3 k1 r^2 + 5 k2 r^4 + 7 k3 r^6.
    constexpr int kSteps = 10000;
    constexpr double kMaxR = 10.0;
    for (int i = 1; i <= kSteps; ++i) {
      const double r = kMaxR * i / kSteps;
      const double r2 = r * r;
      const double d =
          1.0 +
          r2 * (3.0 * static_cast<double>(k[4]) +
                r2 * (5.0 * static_cast<double>(k[5]) + r2 * 7.0 * static_cast<double>(k[8])));
      if (d <= 0.0) {
        const double r_ok = kMaxR * (i - 1) / kSteps;
        return static_cast<Scalar>(r_ok * r_ok);
      }
    }
    return std::numeric_limits<Scalar>::infinity();
  }

  Scalar r2_max_ = std::numeric_limits<Scalar>::infinity();
};

// ---- FOV (DSO's ATAN model): fx fy cx cy omega ----------------------------------------------
// On the normalised radius r_u = |X/Z|: r_d = atan(2 r_u tan(omega/2)) / omega.
template <typename ScalarT>
class FovModel : public CameraModelBase<FovModel<ScalarT>, ScalarT, 5> {
  using Base = CameraModelBase<FovModel<ScalarT>, ScalarT, 5>;

 public:
  using Base::project;
  using Base::unproject;
  using typename Base::Mat23;
  using typename Base::Params;
  using typename Base::Scalar;
  using typename Base::Vec2;
  using typename Base::Vec3;
  static constexpr CameraModelKind kKind = CameraModelKind::Fov;

  FovModel() = default;
  // omega must be in (0, pi) (makeCamera checks).
  FovModel(int width, int height, const Params& params)
      : Base(width, height, params),
        omega_(params[4]),
        two_tan_(Scalar(2) * std::tan(Scalar(0.5) * params[4])) {}

  bool project(const Vec3& p, Vec2* uv, Mat23* J = nullptr) const {
    if (!(p.z() > Base::kMinDepth)) {
      return false;
    }
    const Scalar iz = Scalar(1) / p.z();
    const Vec2 x(p.x() * iz, p.y() * iz);
    const Scalar r2 = x.squaredNorm();
    const Scalar a = two_tan_;
    const Scalar s2 = a * a * r2;  // (a r)^2
    Scalar f;                      // r_d / r_u
    Scalar g;                      // f'(r)/r, for the Jacobian
    if (s2 < kSeriesLimit) {
      f = a * (Scalar(1) - s2 / Scalar(3) + s2 * s2 / Scalar(5)) / omega_;
      g = a * a * a * (Scalar(-2) / Scalar(3) + Scalar(4) / Scalar(5) * s2) / omega_;
    } else {
      const Scalar r = std::sqrt(r2);
      const Scalar at = std::atan(a * r);
      f = at / (omega_ * r);
      g = (a * r / (Scalar(1) + s2) - at) / (omega_ * r2 * r);
    }
    const Vec2 m = f * x;
    this->toPixels(m, uv);
    if (J != nullptr) {
      // dm/dx = f I + g x x^T; dx/dp = [1/z 0 -x/z; 0 1/z -y/z].
      Eigen::Matrix<Scalar, 2, 2> D = g * x * x.transpose();
      D.diagonal().array() += f;
      Mat23 dx_dp;
      dx_dp << iz, Scalar(0), -x.x() * iz,  //
          Scalar(0), iz, -x.y() * iz;
      *J = Eigen::Matrix<Scalar, 2, 1>(this->fx(), this->fy()).asDiagonal() * (D * dx_dp);
    }
    return true;
  }

  // Closed form: r_u = tan(r_d omega) / (2 tan(omega/2)); fails where r_d omega >= pi/2.
  bool unproject(const Vec2& uv, Vec3* bearing) const {
    const Vec2 m = this->toNormalised(uv);
    const Scalar rd2 = m.squaredNorm();
    const Scalar y2 = rd2 * omega_ * omega_;
    Scalar factor;  // r_u / r_d
    if (y2 < kSeriesLimit) {
      factor = omega_ / two_tan_ * (Scalar(1) + y2 / Scalar(3) + Scalar(2) * y2 * y2 / Scalar(15));
    } else {
      const Scalar y = std::sqrt(y2);
      if (!(y < Scalar(0.5) * std::numbers::pi_v<Scalar>)) {
        return false;
      }
      factor = std::tan(y) / (two_tan_ * std::sqrt(rd2));
    }
    *bearing = Vec3(factor * m.x(), factor * m.y(), Scalar(1)).normalized();
    return true;
  }

  [[nodiscard]] Scalar omega() const { return omega_; }

  template <typename NewScalar>
  [[nodiscard]] FovModel<NewScalar> cast() const {
    return {this->width(), this->height(), this->params().template cast<NewScalar>()};
  }

 private:
  // Below (a r)^2 = sqrt(eps) the series (to the 4th order) is exact to rounding, and the closed
  // form's cancellation in f'(r) would cost digits.
  static constexpr Scalar kSeriesLimit =
      std::is_same_v<Scalar, float> ? Scalar(3.4e-4) : Scalar(1.5e-8);
  Scalar omega_ = Scalar(1);
  Scalar two_tan_ = Scalar(1);
};

// ---- Kannala-Brandt equidistant: fx fy cx cy k1 k2 k3 k4 ------------------------------------
// theta = angle from the optical axis, theta_d = theta (1 + k1 t^2 + k2 t^4 + k3 t^6 + k4 t^8),
// m = theta_d (X, Y)/|(X, Y)|. Valid for theta up to pi (points behind the lens plane too).
template <typename ScalarT>
class KannalaBrandtModel : public CameraModelBase<KannalaBrandtModel<ScalarT>, ScalarT, 8> {
  using Base = CameraModelBase<KannalaBrandtModel<ScalarT>, ScalarT, 8>;

 public:
  using Base::project;
  using Base::unproject;
  using typename Base::Mat23;
  using typename Base::Params;
  using typename Base::Scalar;
  using typename Base::Vec2;
  using typename Base::Vec3;
  static constexpr CameraModelKind kKind = CameraModelKind::KannalaBrandt;

  KannalaBrandtModel() = default;
  KannalaBrandtModel(int width, int height, const Params& params)
      : Base(width, height, params), theta_max_(computeMaxTheta(params)) {}

  bool project(const Vec3& p, Vec2* uv, Mat23* J = nullptr) const {
    const Scalar r2 = p.x() * p.x() + p.y() * p.y();
    const Scalar z = p.z();
    if (r2 < kTinyRatioSq * z * z) {
      // On the axis: theta_d/r -> 1/z (the polynomial's t^2 term is below epsilon here).
      if (!(z > Base::kMinDepth)) {
        return false;
      }
      const Scalar iz = Scalar(1) / z;
      this->toPixels(Vec2(p.x() * iz, p.y() * iz), uv);
      if (J != nullptr) {
        *J << this->fx() * iz, Scalar(0), -this->fx() * p.x() * iz * iz,  //
            Scalar(0), this->fy() * iz, -this->fy() * p.y() * iz * iz;
      }
      return true;
    }
    const Scalar r = std::sqrt(r2);
    const Scalar theta = std::atan2(r, z);
    if (!(theta <= theta_max_)) {
      return false;
    }
    Scalar dd;
    const Scalar td = thetaD(theta, &dd);
    const Scalar s = td / r;
    this->toPixels(Vec2(s * p.x(), s * p.y()), uv);
    if (J != nullptr) {
      const Scalar rho2 = r2 + z * z;
      // d(theta)/d(x, y, z) and then ds = (dd dtheta - s dr)/r.
      const Scalar dth_common = z / (r * rho2);
      const Scalar ds_dx = (dd * dth_common * p.x() - s * p.x() / r) / r;
      const Scalar ds_dy = (dd * dth_common * p.y() - s * p.y() / r) / r;
      const Scalar ds_dz = dd * (-r / rho2) / r;
      Mat23 dm;
      dm << s + p.x() * ds_dx, p.x() * ds_dy, p.x() * ds_dz,  //
          p.y() * ds_dx, s + p.y() * ds_dy, p.y() * ds_dz;
      dm.row(0) *= this->fx();
      dm.row(1) *= this->fy();
      *J = dm;
    }
    return true;
  }

  // Newton's method on theta_d(theta) = |m| from theta = |m|.
  bool unproject(const Vec2& uv, Vec3* bearing) const {
    const Vec2 m = this->toNormalised(uv);
    const Scalar rd2 = m.squaredNorm();
    if (rd2 < kTinyRatioSq) {
      *bearing = Vec3(m.x(), m.y(), Scalar(1)).normalized();
      return true;
    }
    const Scalar rd = std::sqrt(rd2);
    Scalar theta = std::min(rd, theta_max_);
    bool converged = false;
    constexpr Scalar kTol = std::is_same_v<Scalar, float> ? Scalar(1e-6) : Scalar(1e-13);
    for (int it = 0; it < kMaxIterations; ++it) {
      Scalar dd;
      const Scalar e = thetaD(theta, &dd) - rd;
      if (!(dd > Scalar(0))) {
        return false;
      }
      const Scalar step = e / dd;
      theta = std::clamp(theta - step, Scalar(0), theta_max_);
      if (std::abs(step) < kTol * (Scalar(1) + theta)) {
        converged = true;
        break;
      }
    }
    if (!converged) {
      return false;
    }
    // Reject pixels beyond the lens' valid range: Newton clamped to theta_max without reaching rd.
    Scalar dd;
    if (std::abs(thetaD(theta, &dd) - rd) > Scalar(100) * kTol * (Scalar(1) + rd)) {
      return false;
    }
    const Scalar st = std::sin(theta) / rd;
    *bearing = Vec3(st * m.x(), st * m.y(), std::cos(theta));
    return true;
  }

  [[nodiscard]] Scalar maxTheta() const { return theta_max_; }

  template <typename NewScalar>
  [[nodiscard]] KannalaBrandtModel<NewScalar> cast() const {
    return {this->width(), this->height(), this->params().template cast<NewScalar>()};
  }

 private:
  static constexpr int kMaxIterations = 30;
  static constexpr Scalar kTinyRatioSq =
      std::numeric_limits<Scalar>::epsilon() * std::numeric_limits<Scalar>::epsilon();

  Scalar thetaD(Scalar theta, Scalar* dd) const {
    const Params& k = this->params();
    const Scalar t2 = theta * theta;
    const Scalar poly = Scalar(1) + t2 * (k[4] + t2 * (k[5] + t2 * (k[6] + t2 * k[7])));
    *dd = Scalar(1) +
          t2 * (Scalar(3) * k[4] +
                t2 * (Scalar(5) * k[5] + t2 * (Scalar(7) * k[6] + t2 * Scalar(9) * k[7])));
    return theta * poly;
  }

  // Largest theta in [0, pi] up to which theta_d is increasing.
  static Scalar computeMaxTheta(const Params& k) {
    constexpr int kSteps = 10000;
    const double k1 = static_cast<double>(k[4]);
    const double k2 = static_cast<double>(k[5]);
    const double k3 = static_cast<double>(k[6]);
    const double k4 = static_cast<double>(k[7]);
    for (int i = 1; i <= kSteps; ++i) {
      const double t = std::numbers::pi * i / kSteps;
      const double t2 = t * t;
      const double d = 1.0 + t2 * (3.0 * k1 + t2 * (5.0 * k2 + t2 * (7.0 * k3 + t2 * 9.0 * k4)));
      if (d <= 0.0) {
        return static_cast<Scalar>(std::numbers::pi * (i - 1) / kSteps);
      }
    }
    return std::numbers::pi_v<Scalar>;
  }

  Scalar theta_max_ = std::numbers::pi_v<Scalar>;
};

// ---- Type-erased camera ----------------------------------------------------------------------
template <typename ScalarT>
class CameraT {
 public:
  using Scalar = ScalarT;
  using Vec2 = Eigen::Matrix<Scalar, 2, 1>;
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  using Mat23 = Eigen::Matrix<Scalar, 2, 3>;
  using Variant = std::variant<PinholeModel<Scalar>, RadTanModel<Scalar>, FovModel<Scalar>,
                               KannalaBrandtModel<Scalar>>;

  CameraT() = default;
  template <typename Model>
  explicit CameraT(Model model) : model_(std::move(model)) {}

  [[nodiscard]] CameraModelKind kind() const {
    return visit([](const auto& m) { return std::decay_t<decltype(m)>::kKind; });
  }
  [[nodiscard]] int width() const {
    return visit([](const auto& m) { return m.width(); });
  }
  [[nodiscard]] int height() const {
    return visit([](const auto& m) { return m.height(); });
  }
  [[nodiscard]] Scalar fx() const {
    return visit([](const auto& m) { return m.fx(); });
  }
  [[nodiscard]] Scalar fy() const {
    return visit([](const auto& m) { return m.fy(); });
  }
  [[nodiscard]] Scalar cx() const {
    return visit([](const auto& m) { return m.cx(); });
  }
  [[nodiscard]] Scalar cy() const {
    return visit([](const auto& m) { return m.cy(); });
  }
  [[nodiscard]] bool isInImage(const Vec2& uv, Scalar border = Scalar(0)) const {
    return visit([&](const auto& m) { return m.isInImage(uv, border); });
  }

  bool project(const Vec3& p, Vec2* uv, Mat23* J = nullptr) const {
    return visit([&](const auto& m) { return m.project(p, uv, J); });
  }
  [[nodiscard]] std::optional<Vec2> project(const Vec3& p) const {
    return visit([&](const auto& m) { return m.project(p); });
  }
  [[nodiscard]] Mat23 projectJacobian(const Vec3& p) const {
    return visit([&](const auto& m) { return m.projectJacobian(p); });
  }
  bool unproject(const Vec2& uv, Vec3* bearing) const {
    return visit([&](const auto& m) { return m.unproject(uv, bearing); });
  }
  [[nodiscard]] std::optional<Vec3> unproject(const Vec2& uv) const {
    return visit([&](const auto& m) { return m.unproject(uv); });
  }

  // Runs f(const ConcreteModel&): dispatch once, then loop over points inside f.
  template <typename F>
  decltype(auto) visit(F&& f) const {
    return std::visit(std::forward<F>(f), model_);
  }
  [[nodiscard]] const Variant& variant() const { return model_; }

  template <typename NewScalar>
  [[nodiscard]] CameraT<NewScalar> cast() const {
    return visit([](const auto& m) { return CameraT<NewScalar>(m.template cast<NewScalar>()); });
  }

 private:
  Variant model_;
};

using Camera = CameraT<double>;
using CameraF = CameraT<float>;

// Validates the spec (parameter count per model, finite values, fx, fy > 0, image size > 0,
// FOV omega in (0, pi)) and builds the model. Errors are ErrorKind::Input, one line, e.g.
// "camera: RadTan needs 8 or 9 parameters (fx fy cx cy k1 k2 p1 p2 [k3]), got 5".
Result<Camera> makeCamera(const CameraSpec& spec);

}  // namespace lumaslam
