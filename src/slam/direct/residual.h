#pragma once
// The photometric residual of one pattern pixel and its Jacobians, shared by tracking and (later)
// the windowed bundle adjustment.
//
// A reference pixel q of a host frame with inverse depth rho is the point X_h = K^-1 (q, 1) / rho.
// In the target frame, X = R X_h + t with T = (R, t) = T_target_host, and
//
//   r = I_t(pi(X)) - (e^a I_h(q) + b)
//
// with (a, b) the affine brightness from host to target (DSO's model with the exposure folded
// into a: calibrated frames normalised by their exposure have a = b = 0). Derivatives:
//   dr/d(xi) = g^T dpi/dX [I, -hat(X)]   (left perturbation T <- exp(xi) T, xi = (v, w))
//   dr/d(rho) = g^T dpi/dX (-(X - t) / rho)
//   dr/da = -e^a I_h(q),  dr/db = -1
// where g is the target image gradient at pi(X).

#include <cmath>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/image.h"
#include "slam/direct/frame_track.h"
#include "slam/direct/gradient_pyramid.h"
#include "slam/direct/pinhole.h"

namespace lumaslam::direct {

// Bilinear lookups of the target image stay this many pixels inside its border (level pixels).
inline constexpr float kLookupMargin = 2.0F;

// Huber energy of a residual r with threshold k: r^2 inside the threshold, 2 k |r| - k^2 outside.
inline float huberEnergy(float r, float k) {
  const float a = std::abs(r);
  return a <= k ? r * r : 2.0F * k * a - k * k;
}

// The matching IRLS weight of a residual of magnitude ar = |r|: 1 inside the threshold, k / ar
// outside.
inline float huberWeight(float ar, float k) {
  return ar <= k ? 1.0F : k / ar;
}

// Affine brightness chains (I_t = e^a I_h + b): a frame's absolute parameters from its reference
// keyframe's absolute ones and its own relative to that keyframe ...
inline AffineBrightness composeAffine(const AffineBrightness& ref_abs,
                                      const AffineBrightness& rel) {
  // I_f = e^rel.a I_ref + rel.b, I_ref = e^ref.a L + ref.b.
  return {ref_abs.a + rel.a, rel.b + std::exp(rel.a) * ref_abs.b};
}
// ... and a target's relative to a host from both absolute ones.
inline AffineBrightness relativeAffine(const AffineBrightness& host_abs,
                                       const AffineBrightness& target_abs) {
  const double a = target_abs.a - host_abs.a;
  return {a, target_abs.b - std::exp(a) * host_abs.b};
}

struct PixelResidual {
  float r = 0.0F;
  Eigen::Matrix<float, 6, 1> d_xi;
  float d_a = 0.0F;
  float d_b = -1.0F;
  float d_rho = 0.0F;
  float u = 0.0F;  // where it projected (target level pixels)
  float v = 0.0F;
  float grad_sq = 0.0F;  // |g|^2 at the projection
};

// Projects and evaluates one pixel. `margin`: pixels kept from the border for the bilinear
// lookup. Returns false when the point is behind the camera or projects outside.
inline bool evaluatePixel(const Pinhole& k, const Eigen::Matrix3f& R, const Eigen::Vector3f& t,
                          float qu, float qv, float rho, float host_i, float exp_a, float b,
                          const ImageView<const Texel>& target, float margin, PixelResidual& out,
                          bool with_jacobians = true) {
  const Eigen::Vector3f xh(static_cast<float>((static_cast<double>(qu) - k.cx) / k.fx),
                           static_cast<float>((static_cast<double>(qv) - k.cy) / k.fy), 1.0F);
  const Eigen::Vector3f X = R * xh / rho + t;
  if (X.z() <= 1e-6F) {
    return false;
  }
  const float iz = 1.0F / X.z();
  const float xn = X.x() * iz;
  const float yn = X.y() * iz;
  const float u = static_cast<float>(k.fx) * xn + static_cast<float>(k.cx);
  const float v = static_cast<float>(k.fy) * yn + static_cast<float>(k.cy);
  if (!(u >= margin && v >= margin && u < static_cast<float>(target.width()) - 1.0F - margin &&
        v < static_cast<float>(target.height()) - 1.0F - margin)) {
    return false;
  }
  const Texel s = sampleBilinear(target, u, v);
  out.r = s.i - (exp_a * host_i + b);
  out.u = u;
  out.v = v;
  out.grad_sq = s.dx * s.dx + s.dy * s.dy;
  if (!with_jacobians) {
    return true;
  }
  // g^T dpi/dX = (gu, gv, -(gu xn + gv yn)) / z with gu = gx fx, gv = gy fy.
  const float gu = s.dx * static_cast<float>(k.fx) * iz;
  const float gv = s.dy * static_cast<float>(k.fy) * iz;
  const Eigen::Vector3f jt(gu, gv, -(gu * xn + gv * yn));
  out.d_xi.head<3>() = jt;
  // j^T (-hat(X)) = (X x j)^T.
  out.d_xi.tail<3>() = X.cross(jt);
  out.d_rho = -jt.dot(X - t) / rho;
  out.d_a = -exp_a * host_i;
  out.d_b = -1.0F;
  return true;
}

}  // namespace lumaslam::direct
