#include "slam/direct/two_view.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <numbers>

#include <Eigen/Dense>

namespace lumaslam::direct {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector2d;
using Eigen::Vector3d;
using Row9 = Eigen::Matrix<double, 1, 9>;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kDegPerRad = 180.0 / std::numbers::pi;

// splitmix64 (Steele, Lea & Flood 2014): tiny, portable, the same stream on every platform.
class SplitMix64 {
 public:
  explicit SplitMix64(std::uint64_t seed) : state_(seed) {}
  std::uint64_t next() {
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30U)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27U)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31U);
  }
  // Uniform in [0, n) up to a bias of n / 2^64 (irrelevant here), integer arithmetic only.
  std::size_t below(std::size_t n) { return static_cast<std::size_t>(next() % n); }

 private:
  std::uint64_t state_;
};

double sq(double v) {
  return v * v;
}

// Hartley's normalisation: x' = s (x - c) with the centroid c and the mean distance sqrt(2).
struct Normaliser {
  Vector2d c = Vector2d::Zero();
  double s = 1.0;
  [[nodiscard]] Vector3d apply(const Vector2d& x) const {
    const Vector2d y = s * (x - c);
    return {y.x(), y.y(), 1.0};
  }
  [[nodiscard]] Matrix3d matrix() const {
    Matrix3d T = Matrix3d::Identity();
    T(0, 0) = s;
    T(1, 1) = s;
    T(0, 2) = -s * c.x();
    T(1, 2) = -s * c.y();
    return T;
  }
  [[nodiscard]] Matrix3d inverseMatrix() const {
    Matrix3d T = Matrix3d::Identity();
    T(0, 0) = 1.0 / s;
    T(1, 1) = 1.0 / s;
    T(0, 2) = c.x();
    T(1, 2) = c.y();
    return T;
  }
};

std::optional<Normaliser> hartleyNormaliser(std::span<const Vector2d> x) {
  Normaliser normaliser;
  for (const Vector2d& p : x) {
    normaliser.c += p;
  }
  normaliser.c /= static_cast<double>(x.size());
  double mean_distance = 0.0;
  for (const Vector2d& p : x) {
    mean_distance += (p - normaliser.c).norm();
  }
  mean_distance /= static_cast<double>(x.size());
  if (!(mean_distance > 1e-12)) {
    return std::nullopt;  // all points (nearly) coincide
  }
  normaliser.s = std::numbers::sqrt2 / mean_distance;
  return normaliser;
}

// The unit null vector of a stack of rows with 9 columns, reshaped row-major into a 3x3 matrix;
// nullopt when the null space is more than one-dimensional (a degenerate configuration), i.e.
// when sigma_8 <= 1e-10 sigma_1. Fixed-size storage only: rows are added to an 18 x 9 buffer
// that a Householder QR folds back into its 9 x 9 triangular factor R when full (A and R have the
// same singular values and right singular vectors), so any number of rows costs no allocation.
// The minimal case (8 rows, every RANSAC sample) takes the column-pivoted QR of A^T instead: its
// last Q column spans the null space, |R(7,7)| / |R(0,0)| stands for sigma_8 / sigma_1, and it
// costs 2 us where the 9 x 9 SVD costs 25.
class NullVector9 {
 public:
  void add(const Row9& row) {
    if (rows_ == kBufferRows) {
      fold();
    }
    buffer_.row(rows_++) = row;
    ++total_;
  }

  [[nodiscard]] std::optional<Matrix3d> solve() {
    Row9 h;
    if (total_ < 8) {
      return std::nullopt;
    }
    if (total_ == 8) {
      const Eigen::Matrix<double, 9, 8> At = buffer_.topRows<8>().transpose();
      const Eigen::ColPivHouseholderQR<Eigen::Matrix<double, 9, 8>> qr(At);
      const auto& R = qr.matrixR();
      if (!(std::abs(R(7, 7)) > 1e-10 * std::abs(R(0, 0)))) {
        return std::nullopt;
      }
      const Eigen::Matrix<double, 9, 9> Q = qr.householderQ();
      h = Q.col(8).transpose();
    } else {
      fold();
      const Eigen::JacobiSVD<Eigen::Matrix<double, 9, 9>> svd(buffer_.topRows<9>(),
                                                              Eigen::ComputeFullV);
      const auto& sigma = svd.singularValues();
      if (!(sigma(7) > 1e-10 * sigma(0))) {
        return std::nullopt;
      }
      h = svd.matrixV().col(8).transpose();
    }
    Matrix3d M;
    M << h(0), h(1), h(2), h(3), h(4), h(5), h(6), h(7), h(8);
    return M;
  }

 private:
  static constexpr int kBufferRows = 18;

  // The rows so far -> their R factor (9 rows), the rest of the buffer free again.
  void fold() {
    buffer_.bottomRows(kBufferRows - rows_).setZero();
    const Eigen::HouseholderQR<Eigen::Matrix<double, kBufferRows, 9>> qr(buffer_);
    buffer_.topRows<9>() = qr.matrixQR().topRows<9>().triangularView<Eigen::Upper>();
    buffer_.bottomRows<kBufferRows - 9>().setZero();
    rows_ = 9;
  }

  Eigen::Matrix<double, kBufferRows, 9> buffer_;
  int rows_ = 0;
  int total_ = 0;
};

// The closest matrix with singular values (1, 1, 0).
std::optional<Matrix3d> projectToEssential(const Matrix3d& F) {
  const Eigen::JacobiSVD<Matrix3d> svd(F, Eigen::ComputeFullU | Eigen::ComputeFullV);
  if (!(svd.singularValues()(1) > 1e-12 * svd.singularValues()(0))) {
    return std::nullopt;  // rank below 2: not an essential matrix of any motion
  }
  const Eigen::Vector3d sigma(1.0, 1.0, 0.0);
  const Matrix3d E = svd.matrixU() * sigma.asDiagonal() * svd.matrixV().transpose();
  if (!E.allFinite()) {
    return std::nullopt;
  }
  return E;
}

// Both MSAC scores give a point at most 2 t^2 (see the header), so a RANSAC hypothesis stops
// being scored once even perfect remaining points could not lift it above the best so far: its
// score then stays <= `beat` and it loses, exactly as with the full sum. The bound has a relative
// margin of 1e-9 against rounding of the partial sums.
bool cannotBeat(double score, std::size_t remaining, double t2, double beat) {
  return score + static_cast<double>(remaining) * 2.0 * t2 * (1.0 + 1e-9) <= beat;
}

// MSAC score of E (normalised units), see the header. inlier (when not empty) receives the flags;
// otherwise scoring stops early, returning a value <= beat, when the score cannot exceed beat.
double scoreEssential(const Matrix3d& E, std::span<const Vector2d> x1, std::span<const Vector2d> x2,
                      double t2, std::span<std::uint8_t> inlier, double beat = -kInf) {
  const bool flags = !inlier.empty();
  double score = 0.0;
  const std::size_t n = x1.size();
  for (std::size_t i = 0; i < n; ++i) {
    const Vector3d p1(x1[i].x(), x1[i].y(), 1.0);
    const Vector3d p2(x2[i].x(), x2[i].y(), 1.0);
    const Vector3d e_p1 = E * p1;
    const Vector3d et_p2 = E.transpose() * p2;
    const double algebraic = p2.dot(e_p1);
    const double gradient = sq(e_p1.x()) + sq(e_p1.y()) + sq(et_p2.x()) + sq(et_p2.y());
    const double sampson2 = gradient > 0.0 ? sq(algebraic) / gradient : kNaN;
    const bool in = sampson2 < t2;  // false for NaN
    if (in) {
      score += 2.0 * (t2 - sampson2);
    }
    if (flags) {
      inlier[i] = in ? 1 : 0;
    } else if (cannotBeat(score, n - i - 1, t2, beat)) {
      return score;
    }
  }
  return score;
}

// Squared transfer distance |y - H x| (normalised units); NaN when H x is at infinity.
double transfer2(const Matrix3d& H, const Vector2d& x, const Vector2d& y) {
  const Vector3d p = H * Vector3d(x.x(), x.y(), 1.0);
  if (!(sq(p.z()) > 1e-24 * p.squaredNorm())) {  // |z| > 1e-12 |p| without the square root
    return kNaN;
  }
  return (p.head<2>() / p.z() - y).squaredNorm();
}

// A transfer distance carries the noise of both images in two dimensions: four times the
// variance of the Sampson distance (one dimension, the noise of both images projected on the
// constraint's gradient). Its terms are therefore scored against (2 t)^2 and weighted by 1/4, so
// that a correct model earns the same expected score under either hypothesis (what the ratio
// rule S_H / (S_H + S_E) > 0.45 assumes) and a planar scene, which the essential matrix also
// explains (a planar scene is degenerate for it), goes to the homography.
constexpr double kTransferScale = 2.0;

// MSAC score of H (normalised units), see the header; inlier and beat as for scoreEssential.
double scoreHomography(const Matrix3d& H, std::span<const Vector2d> x1,
                       std::span<const Vector2d> x2, double t2, std::span<std::uint8_t> inlier,
                       double beat = -kInf) {
  const bool flags = !inlier.empty();
  const double det = H.determinant();
  if (!(std::abs(det) > 1e-12 * std::pow(H.norm(), 3.0))) {
    std::fill(inlier.begin(), inlier.end(), std::uint8_t{0});
    return 0.0;
  }
  const Matrix3d H_inv = H.inverse();
  const double h2 = kTransferScale * kTransferScale * t2;
  double score = 0.0;
  const std::size_t n = x1.size();
  for (std::size_t i = 0; i < n; ++i) {
    const double e12 = transfer2(H, x1[i], x2[i]);
    const double e21 = transfer2(H_inv, x2[i], x1[i]);
    const bool in = e12 < h2 && e21 < h2;  // false for NaN
    if (in) {
      score += 0.25 * ((h2 - e12) + (h2 - e21));
    }
    if (flags) {
      inlier[i] = in ? 1 : 0;
    } else if (cannotBeat(score, n - i - 1, t2, beat)) {
      return score;
    }
  }
  return score;
}

// Levenberg-Marquardt on a local parametrisation with Dim parameters, fixed-size throughout.
// The problem provides linearise(A, g) (the Gauss-Newton normal equations J^T J, J^T r at the
// current estimate, returning the cost |r|^2, infinite when not finite), cost(delta) (the cost at
// the estimate [+] delta) and retract(delta) (moves the estimate there). Stops after `iterations`
// iterations, when no damping finds a decrease, or when a step decreases the cost by less than
// `tolerance` times the cost. Returns the final cost.
template <int Dim, typename Problem>
double levenbergMarquardt(Problem& problem, int iterations, double tolerance) {
  using Mat = Eigen::Matrix<double, Dim, Dim>;
  using Vec = Eigen::Matrix<double, Dim, 1>;
  Mat A;
  Vec g;
  double cost = problem.linearise(A, g);
  if (!std::isfinite(cost)) {
    return cost;
  }
  double lambda = 1e-4;
  for (int it = 0; it < iterations; ++it) {
    if (it > 0) {
      problem.linearise(A, g);
    }
    bool improved = false;
    for (int attempt = 0; attempt < 8 && !improved; ++attempt) {
      Mat A_damped = A;
      A_damped.diagonal() += lambda * A.diagonal() + Vec::Constant(1e-12 * (1.0 + A.trace()));
      const Vec step = -A_damped.ldlt().solve(g);
      const double new_cost = step.allFinite() ? problem.cost(step) : kInf;
      if (new_cost < cost) {
        problem.retract(step);
        improved = true;
        const double decrease = cost - new_cost;
        cost = new_cost;
        lambda = std::max(1e-9, 0.3 * lambda);
        if (decrease < tolerance * cost) {
          return cost;
        }
      } else {
        lambda *= 10.0;
      }
    }
    if (!improved) {
      return cost;
    }
  }
  return cost;
}

// The Geman-McClure loss rho(s) = c^2 s / (s + c^2) of a squared residual s, minimised as least
// squares on the scaled residual w r with w = sqrt(c^2 / (s + c^2)) (|w r|^2 = rho). An outlier
// that passed the threshold by chance (near an epipolar line) then costs at most c^2 and loses
// its pull: at the test's small baseline two such points moved the translation direction by 5
// degrees under the squared loss, 2 under a Cauchy loss.
double robustScale(double s, double c2) {
  return std::sqrt(c2 / (s + c2));
}

// The signed Sampson distance of a correspondence for E (normalised units); NaN when the
// constraint's gradient vanishes.
double sampson(const Matrix3d& E, const Vector3d& p1, const Vector3d& p2) {
  const Vector3d e_p1 = E * p1;
  const Vector3d et_p2 = E.transpose() * p2;
  const double gradient = sq(e_p1.x()) + sq(e_p1.y()) + sq(et_p2.x()) + sq(et_p2.y());
  return p2.dot(e_p1) / std::sqrt(gradient);
}

Vector3d homogeneous(const Vector2d& x) {
  return {x.x(), x.y(), 1.0};
}

// E on its manifold, U diag(1, 1, 0) V^T with U, V rotations perturbed on the right (V only
// about its first two axes: a common rotation of both about the third leaves E unchanged), by
// the robust Sampson distances of the inliers `idx`. Analytic Jacobians: with a = p2^T E p1,
// u = E p1, v = E^T p2 and g = u_x^2 + u_y^2 + v_x^2 + v_y^2, the distance d = a / sqrt(g) has
// dd/dE = (alpha p1^T - p2 beta^T) / sqrt(g), alpha = p2 - (a/g) (u_x, u_y, 0),
// beta = (a/g) (v_x, v_y, 0); dE/d(delta_k) = U [e_k]x S V^T (k < 3) and -U S [e_k]x V^T.
class EssentialProblem {
 public:
  EssentialProblem(const Matrix3d& E0, std::span<const Vector2d> x1, std::span<const Vector2d> x2,
                   std::span<const int> idx, double c2)
      : x1_(x1), x2_(x2), idx_(idx), c2_(c2) {
    const Eigen::JacobiSVD<Matrix3d> svd(E0, Eigen::ComputeFullU | Eigen::ComputeFullV);
    U_ = svd.matrixU();
    V_ = svd.matrixV();
    if (U_.determinant() < 0.0) {
      U_ = -U_;
    }
    if (V_.determinant() < 0.0) {
      V_ = -V_;
    }
  }

  [[nodiscard]] Matrix3d essential() const { return essentialOf(U_, V_); }

  double linearise(Eigen::Matrix<double, 5, 5>& A, Eigen::Matrix<double, 5, 1>& g) const {
    const Matrix3d E = essential();
    const Eigen::DiagonalMatrix<double, 3> S(1.0, 1.0, 0.0);
    // Column k: dE/d(delta_k), column-major vectorised.
    Eigen::Matrix<double, 9, 5> de_dp;
    for (int k = 0; k < 3; ++k) {
      const Matrix3d M = U_ * SO3d::hat(Vector3d::Unit(k)) * S * V_.transpose();
      de_dp.col(k) = Eigen::Map<const Eigen::Matrix<double, 9, 1>>(M.data());
    }
    for (int k = 0; k < 2; ++k) {
      const Matrix3d M = -(U_ * S * SO3d::hat(Vector3d::Unit(k)) * V_.transpose());
      de_dp.col(3 + k) = Eigen::Map<const Eigen::Matrix<double, 9, 1>>(M.data());
    }
    A.setZero();
    g.setZero();
    double cost = 0.0;
    for (const int i : idx_) {
      const auto iu = static_cast<std::size_t>(i);
      const Vector3d p1 = homogeneous(x1_[iu]);
      const Vector3d p2 = homogeneous(x2_[iu]);
      const Vector3d u = E * p1;
      const Vector3d v = E.transpose() * p2;
      const double gradient = sq(u.x()) + sq(u.y()) + sq(v.x()) + sq(v.y());
      const double a = p2.dot(u);
      const double inv_sqrt_g = 1.0 / std::sqrt(gradient);
      const double d = a * inv_sqrt_g;
      const double ag = a / gradient;
      const Vector3d alpha(p2.x() - ag * u.x(), p2.y() - ag * u.y(), p2.z());
      const Vector3d beta(ag * v.x(), ag * v.y(), 0.0);
      const Matrix3d dd_de = inv_sqrt_g * (alpha * p1.transpose() - p2 * beta.transpose());
      const Eigen::Matrix<double, 1, 5> J_d =
          Eigen::Map<const Eigen::Matrix<double, 1, 9>>(dd_de.data()) * de_dp;
      // r = w d, dr = w c^2 / (s + c^2) dd.
      const double s = d * d;
      const double w = robustScale(s, c2_);
      const double r = w * d;
      const Eigen::Matrix<double, 1, 5> J = (w * c2_ / (s + c2_)) * J_d;
      A.noalias() += J.transpose() * J;
      g.noalias() += J.transpose() * r;
      cost += r * r;
    }
    if (!std::isfinite(cost)) {
      return kInf;
    }
    return cost;
  }

  [[nodiscard]] double cost(const Eigen::Matrix<double, 5, 1>& delta) const {
    Matrix3d U = U_;
    Matrix3d V = V_;
    perturb(delta, U, V);
    return costOf(essentialOf(U, V));
  }

  void retract(const Eigen::Matrix<double, 5, 1>& delta) { perturb(delta, U_, V_); }

  // The robust cost of E over the inliers; infinite when not finite.
  [[nodiscard]] double costOf(const Matrix3d& E) const {
    double cost = 0.0;
    for (const int i : idx_) {
      const auto iu = static_cast<std::size_t>(i);
      const double s = sq(sampson(E, homogeneous(x1_[iu]), homogeneous(x2_[iu])));
      cost += c2_ * s / (s + c2_);
    }
    if (!std::isfinite(cost)) {
      return kInf;
    }
    return cost;
  }

 private:
  static Matrix3d essentialOf(const Matrix3d& U, const Matrix3d& V) {
    return U * Eigen::DiagonalMatrix<double, 3>(1.0, 1.0, 0.0) * V.transpose();
  }
  static void perturb(const Eigen::Matrix<double, 5, 1>& delta, Matrix3d& U, Matrix3d& V) {
    U = U * SO3d::exp(delta.head<3>()).matrix();
    V = V * SO3d::exp(Vector3d(delta(3), delta(4), 0.0)).matrix();
  }

  Matrix3d U_;
  Matrix3d V_;
  std::span<const Vector2d> x1_;
  std::span<const Vector2d> x2_;
  std::span<const int> idx_;
  double c2_;
};

// H (9 entries, |H|_F = 1 after every step) by the two robust transfer residuals of the inliers
// `idx`: r12 = pi(H x1) - x2 and r21 = pi(H^-1 x2) - x1. With P(a) = d pi / d a at a = H x1 and
// b = H^-1 x2: dr12/dH_ij = P_:,i x1_j and dr21/dH_ij = -(P(b) H^-1)_:,i b_j (d H^-1 =
// -H^-1 dH H^-1); H_ij is parameter i + 3 j (column-major). A robust residual w e (s = |e|^2)
// has the Jacobian w (I - e e^T / (s + c^2)) de.
class HomographyProblem {
 public:
  HomographyProblem(const Matrix3d& H0, std::span<const Vector2d> x1, std::span<const Vector2d> x2,
                    std::span<const int> idx, double c2)
      : H_(H0 / H0.norm()), x1_(x1), x2_(x2), idx_(idx), c2_(c2) {}

  [[nodiscard]] const Matrix3d& homography() const { return H_; }

  double linearise(Eigen::Matrix<double, 9, 9>& A, Eigen::Matrix<double, 9, 1>& g) const {
    const Matrix3d H_inv = H_.inverse();
    A.setZero();
    g.setZero();
    double cost = 0.0;
    Eigen::Matrix<double, 2, 9> J;
    for (const int i : idx_) {
      const auto iu = static_cast<std::size_t>(i);
      const Vector3d p1 = homogeneous(x1_[iu]);
      const Vector3d p2 = homogeneous(x2_[iu]);
      const Vector3d a = H_ * p1;
      const Vector3d b = H_inv * p2;
      const Vector2d e12 = a.head<2>() / a.z() - x2_[iu];
      const Vector2d e21 = b.head<2>() / b.z() - x1_[iu];
      Eigen::Matrix<double, 2, 3> Pa;
      Pa << 1.0 / a.z(), 0.0, -a.x() / sq(a.z()), 0.0, 1.0 / a.z(), -a.y() / sq(a.z());
      Eigen::Matrix<double, 2, 3> Pb;
      Pb << 1.0 / b.z(), 0.0, -b.x() / sq(b.z()), 0.0, 1.0 / b.z(), -b.y() / sq(b.z());
      const Eigen::Matrix<double, 2, 3> Pb_h_inv = -(Pb * H_inv);
      for (int pass = 0; pass < 2; ++pass) {
        const Vector2d& e = pass == 0 ? e12 : e21;
        for (Eigen::Index j = 0; j < 3; ++j) {
          J.block<2, 3>(0, 3 * j) = pass == 0 ? Eigen::Matrix<double, 2, 3>(Pa * p1(j))
                                              : Eigen::Matrix<double, 2, 3>(Pb_h_inv * b(j));
        }
        const double s = e.squaredNorm();
        const double w = robustScale(s, c2_);
        const Vector2d r = w * e;
        const Eigen::Matrix2d scale =
            w * (Eigen::Matrix2d::Identity() - e * e.transpose() / (s + c2_));
        const Eigen::Matrix<double, 2, 9> J_r = scale * J;
        A.noalias() += J_r.transpose() * J_r;
        g.noalias() += J_r.transpose() * r;
        cost += r.squaredNorm();
      }
    }
    if (!std::isfinite(cost)) {
      return kInf;
    }
    return cost;
  }

  [[nodiscard]] double cost(const Eigen::Matrix<double, 9, 1>& delta) const {
    return costOf(H_ + Eigen::Map<const Matrix3d>(delta.data()));
  }

  void retract(const Eigen::Matrix<double, 9, 1>& delta) {
    H_ += Eigen::Map<const Matrix3d>(delta.data());
    H_ /= H_.norm();
  }

 private:
  [[nodiscard]] double costOf(const Matrix3d& H) const {
    const Matrix3d H_inv = H.inverse();
    double cost = 0.0;
    for (const int i : idx_) {
      const auto iu = static_cast<std::size_t>(i);
      const Vector3d a = H * homogeneous(x1_[iu]);
      const Vector3d b = H_inv * homogeneous(x2_[iu]);
      const double s12 = (a.head<2>() / a.z() - x2_[iu]).squaredNorm();
      const double s21 = (b.head<2>() / b.z() - x1_[iu]).squaredNorm();
      cost += c2_ * s12 / (s12 + c2_) + c2_ * s21 / (s21 + c2_);
    }
    if (!std::isfinite(cost)) {
      return kInf;
    }
    return cost;
  }

  Matrix3d H_;
  std::span<const Vector2d> x1_;
  std::span<const Vector2d> x2_;
  std::span<const int> idx_;
  double c2_;
};

constexpr int kLmIterations = 20;       // at most, per refinement to convergence
constexpr double kLmTolerance = 1e-12;  // relative decrease to stop at
constexpr int kEssentialStarts = 24;    // translation directions per rotation of the linear fit
constexpr int kScreenIterations = 3;    // LM iterations from every start before the ranking
constexpr int kPolished = 3;            // the best screened starts, then refined to convergence

Matrix3d refineEssential(const Matrix3d& E0, std::span<const Vector2d> x1,
                         std::span<const Vector2d> x2, std::span<const int> idx, double c2,
                         int iterations, double tolerance, double* cost) {
  EssentialProblem problem(E0, x1, x2, idx, c2);
  *cost = levenbergMarquardt<5>(problem, iterations, tolerance);
  return problem.essential();
}

// At a small baseline the cost is flat along the translation direction (a sideways translation
// and a rotation move the image alike) and, under the redescending loss, has several minima: the
// linear fit's basin can be 2 degrees off where the best is 0.4 (depths 3-6, 4.5 % baseline).
// So the refinement also starts from the linear fit's two rotations with translations spread
// over a hemisphere (t and -t give the same E). Every start gets kScreenIterations LM
// iterations, the kPolished lowest are refined to convergence and the lowest cost wins: on 200
// synthetic scenes (five motions) this finds the same minima as refining all 49 starts to
// convergence, for a sixth of the cost (screening with 2 iterations, or keeping 2, or 12
// directions, or one rotation, each lost a minimum somewhere).
Matrix3d refineEssentialMultiStart(const Matrix3d& E0, std::span<const Vector2d> x1,
                                   std::span<const Vector2d> x2, std::span<const int> idx,
                                   double c2, int starts) {
  double cost = kInf;
  if (starts == 0) {
    return refineEssential(E0, x1, x2, idx, c2, kLmIterations, kLmTolerance, &cost);
  }
  // The kPolished lowest after screening, sorted by cost (ties: the earlier start).
  struct Start {
    double cost = kInf;
    Matrix3d E = Matrix3d::Zero();
  };
  std::array<Start, kPolished> kept{};
  const auto screen = [&](const Matrix3d& E_start) {
    const Matrix3d E = refineEssential(E_start, x1, x2, idx, c2, kScreenIterations, 0.0, &cost);
    if (!(cost < kept.back().cost)) {
      return;
    }
    auto slot = kept.end() - 1;
    for (; slot != kept.begin() && cost < (slot - 1)->cost; --slot) {
      *slot = *(slot - 1);
    }
    *slot = {cost, E};
  };
  screen(E0);
  const std::array<SE3d, 4> motions = decomposeEssential(E0);
  const double golden_angle = std::numbers::pi * (3.0 - std::sqrt(5.0));
  for (const std::size_t m : {std::size_t{0}, std::size_t{2}}) {  // both rotations of E0
    const Matrix3d R = motions[m].rotationMatrix();
    for (int k = 0; k < starts; ++k) {
      const double z = (static_cast<double>(k) + 0.5) / static_cast<double>(starts);
      const double r = std::sqrt(1.0 - z * z);
      const double phi = golden_angle * static_cast<double>(k);
      const Vector3d t(r * std::cos(phi), r * std::sin(phi), z);
      screen(SO3d::hat(t) * R);
    }
  }
  Matrix3d best = E0;
  double best_cost = kInf;
  for (const Start& start : kept) {
    if (!std::isfinite(start.cost)) {
      continue;
    }
    const Matrix3d E =
        refineEssential(start.E, x1, x2, idx, c2, kLmIterations, kLmTolerance, &cost);
    if (cost < best_cost) {
      best_cost = cost;
      best = E;
    }
  }
  return best;
}

Matrix3d refineHomography(const Matrix3d& H0, std::span<const Vector2d> x1,
                          std::span<const Vector2d> x2, std::span<const int> idx, double c2) {
  HomographyProblem problem(H0, x1, x2, idx, c2);
  levenbergMarquardt<9>(problem, kLmIterations, kLmTolerance);
  return problem.homography();
}

// Angle between two rotations, radians.
double rotationAngle(const Matrix3d& Ra, const Matrix3d& Rb) {
  const double c = std::clamp(0.5 * ((Ra.transpose() * Rb).trace() - 1.0), -1.0, 1.0);
  return std::acos(c);
}

// True when two unit-translation motions are the same up to the noise of a decomposition (the
// homography's candidates nearly coincide when its singular values nearly repeat).
bool sameMotion(const SE3d& a, const SE3d& b) {
  constexpr double kMaxRotation = 0.5 / kDegPerRad;
  constexpr double kMinTranslationCos = 0.9962;  // 5 degrees
  return rotationAngle(a.rotationMatrix(), b.rotationMatrix()) < kMaxRotation &&
         a.translation().dot(b.translation()) > kMinTranslationCos;
}

struct CandidateStats {
  int good = 0;
  int front = 0;  // good but for the parallax condition
};

// Triangulates the inliers `idx` for the motion T_2_1. parallax_deg[k] (k over idx) receives
// the triangulation angle (0 at infinity); good[k] and points[k] are written when not empty.
CandidateStats evaluateCandidate(const SE3d& T_2_1, std::span<const Vector2d> x1,
                                 std::span<const Vector2d> x2, std::span<const int> idx, double t2,
                                 double min_point_parallax_rad, std::span<double> parallax_deg,
                                 std::span<std::uint8_t> good, std::span<Vector3d> points) {
  CandidateStats stats;
  const Matrix3d R = T_2_1.rotationMatrix();
  const Vector3d& t = T_2_1.translation();
  const Vector3d center_2 = -(R.transpose() * t);  // camera 2's centre in camera 1
  for (std::size_t k = 0; k < idx.size(); ++k) {
    const auto i = static_cast<std::size_t>(idx[k]);
    parallax_deg[k] = 0.0;
    if (!good.empty()) {
      good[k] = 0;
    }
    const std::optional<Vector3d> p = triangulateDlt(T_2_1, x1[i], x2[i]);
    if (!p) {
      continue;
    }
    const Vector3d ray_2 = *p - center_2;
    const double angle = std::atan2(p->cross(ray_2).norm(), p->dot(ray_2));
    parallax_deg[k] = angle * kDegPerRad;
    const Vector3d q = R * *p + t;
    if (!(p->z() > 0.0) || !(q.z() > 0.0)) {
      continue;
    }
    if (!((p->head<2>() / p->z() - x1[i]).squaredNorm() < t2) ||
        !((q.head<2>() / q.z() - x2[i]).squaredNorm() < t2)) {
      continue;
    }
    ++stats.front;
    if (!(angle >= min_point_parallax_rad)) {
      continue;
    }
    ++stats.good;
    if (!good.empty()) {
      good[k] = 1;
    }
    if (!points.empty()) {
      points[k] = *p;
    }
  }
  return stats;
}

// The median of v, reordering scratch (at least v.size() entries).
double median(std::span<const double> v, std::span<double> scratch) {
  if (v.empty()) {
    return 0.0;
  }
  const std::span<double> w = scratch.first(v.size());
  std::copy(v.begin(), v.end(), w.begin());
  const auto mid = w.begin() + static_cast<std::ptrdiff_t>(w.size() / 2);
  std::nth_element(w.begin(), mid, w.end());
  return *mid;
}

}  // namespace

std::optional<Matrix3d> essentialEightPoint(std::span<const Vector2d> x1,
                                            std::span<const Vector2d> x2) {
  if (x1.size() < 8 || x1.size() != x2.size()) {
    return std::nullopt;
  }
  const std::optional<Normaliser> n1 = hartleyNormaliser(x1);
  const std::optional<Normaliser> n2 = hartleyNormaliser(x2);
  if (!n1 || !n2) {
    return std::nullopt;
  }
  NullVector9 A;
  for (std::size_t i = 0; i < x1.size(); ++i) {
    const Vector3d p1 = n1->apply(x1[i]);
    const Vector3d p2 = n2->apply(x2[i]);
    // x2^T F x1 = sum_rc p2(r) F(r, c) p1(c), F row-major.
    Row9 row;
    row << p2(0) * p1.transpose(), p2(1) * p1.transpose(), p2(2) * p1.transpose();
    A.add(row);
  }
  const std::optional<Matrix3d> F_n = A.solve();
  if (!F_n) {
    return std::nullopt;
  }
  // Back to normalised image coordinates first: the (s, s, 0) structure holds there, not in
  // Hartley's coordinates.
  return projectToEssential(n2->matrix().transpose() * *F_n * n1->matrix());
}

std::optional<Matrix3d> homographyDlt(std::span<const Vector2d> x1, std::span<const Vector2d> x2) {
  if (x1.size() < 4 || x1.size() != x2.size()) {
    return std::nullopt;
  }
  const std::optional<Normaliser> n1 = hartleyNormaliser(x1);
  const std::optional<Normaliser> n2 = hartleyNormaliser(x2);
  if (!n1 || !n2) {
    return std::nullopt;
  }
  NullVector9 A;
  for (std::size_t i = 0; i < x1.size(); ++i) {
    const Vector3d p1 = n1->apply(x1[i]);
    const Vector3d p2 = n2->apply(x2[i]);
    // p2 x (H p1) = 0, two independent rows: h = rows of H stacked.
    Row9 row = Row9::Zero();
    row.segment<3>(3) = -p1.transpose();
    row.segment<3>(6) = p2.y() * p1.transpose();
    A.add(row);
    row.setZero();
    row.segment<3>(0) = p1.transpose();
    row.segment<3>(6) = -p2.x() * p1.transpose();
    A.add(row);
  }
  const std::optional<Matrix3d> H_n = A.solve();
  if (!H_n) {
    return std::nullopt;
  }
  Matrix3d H = n2->inverseMatrix() * *H_n * n1->matrix();
  const double norm = H.norm();
  if (!(norm > 0.0) || !H.allFinite()) {
    return std::nullopt;
  }
  H /= norm;
  return H;
}

std::array<SE3d, 4> decomposeEssential(const Matrix3d& E) {
  const Eigen::JacobiSVD<Matrix3d> svd(E, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Matrix3d U = svd.matrixU();
  Matrix3d V = svd.matrixV();
  // E is defined up to sign, so either factor may be flipped to a proper rotation.
  if (U.determinant() < 0.0) {
    U = -U;
  }
  if (V.determinant() < 0.0) {
    V = -V;
  }
  Matrix3d W;
  W << 0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0;
  const Matrix3d Ra = U * W * V.transpose();
  const Matrix3d Rb = U * W.transpose() * V.transpose();
  const Vector3d t = U.col(2).normalized();
  return {SE3d(Ra, t), SE3d(Ra, Vector3d(-t)), SE3d(Rb, t), SE3d(Rb, Vector3d(-t))};
}

int decomposeHomography(const Matrix3d& H, std::array<SE3d, 8>& motions) {
  // Faugeras & Lustman: H ~ A = d R + t n^T. With A = U diag(d1, d2, d3) V^T (d1 >= d2 >= d3)
  // and s = det(U) det(V): diag(d1, d2, d3) = d' R' + t' n'^T, R = s U R' V^T, t = U t',
  // n = V n', d' = +-d2. n' = (x1, 0, x3) with
  //   x1 = +-sqrt((d1^2 - d2^2) / (d1^2 - d3^2)),  x3 = +-sqrt((d2^2 - d3^2) / (d1^2 - d3^2)),
  // d' = +d2: R' a rotation about y by theta, sin = (d1 - d3) x1 x3 / d2,
  //           cos = (d1 x3^2 + d3 x1^2) / d2, t' = (d1 - d3) (x1, 0, -x3);
  // d' = -d2: R' = [cos 0 sin; 0 -1 0; sin 0 -cos], sin = (d1 + d3) x1 x3 / d2,
  //           cos = (d3 x1^2 - d1 x3^2) / d2, t' = (d1 + d3) (x1, 0, x3).
  const Eigen::JacobiSVD<Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Vector3d& d = svd.singularValues();
  if (!(d(2) > 0.0) || !(d(0) - d(2) > 1e-6 * d(0))) {
    return 0;  // singular, or d1 = d2 = d3: H is a rotation (no translation is observable)
  }
  const Matrix3d& U = svd.matrixU();
  const Matrix3d& V = svd.matrixV();
  const double s = U.determinant() * V.determinant();
  const double d1 = d(0);
  const double d2 = d(1);
  const double d3 = d(2);
  const double denom = sq(d1) - sq(d3);
  const double a1 = std::sqrt(std::max(0.0, (sq(d1) - sq(d2)) / denom));
  const double a3 = std::sqrt(std::max(0.0, (sq(d2) - sq(d3)) / denom));
  int count = 0;
  for (const double sign_d : {1.0, -1.0}) {
    for (const double e1 : {1.0, -1.0}) {
      for (const double e3 : {1.0, -1.0}) {
        const double x1 = e1 * a1;
        const double x3 = e3 * a3;
        Matrix3d Rp = Matrix3d::Zero();
        Vector3d tp;
        if (sign_d > 0.0) {
          const double sin_t = (d1 - d3) * x1 * x3 / d2;
          const double cos_t = (d1 * sq(x3) + d3 * sq(x1)) / d2;
          Rp << cos_t, 0.0, -sin_t, 0.0, 1.0, 0.0, sin_t, 0.0, cos_t;
          tp = (d1 - d3) * Vector3d(x1, 0.0, -x3);
        } else {
          const double sin_p = (d1 + d3) * x1 * x3 / d2;
          const double cos_p = (d3 * sq(x1) - d1 * sq(x3)) / d2;
          Rp << cos_p, 0.0, sin_p, 0.0, -1.0, 0.0, sin_p, 0.0, -cos_p;
          tp = (d1 + d3) * Vector3d(x1, 0.0, x3);
        }
        const Matrix3d R = s * U * Rp * V.transpose();
        const Vector3d t = U * tp;
        const double t_norm = t.norm();
        if (!(t_norm > 0.0) || !R.allFinite()) {
          continue;
        }
        motions[static_cast<std::size_t>(count++)] = SE3d(R, Vector3d(t / t_norm));
      }
    }
  }
  return count;
}

std::optional<Vector3d> triangulateDlt(const SE3d& T_2_1, const Vector2d& x1, const Vector2d& x2) {
  // x ~ P X for P1 = [I | 0] and P2 = [R | t]: two rows per view, x P.row(2) - P.row(0/1).
  const Eigen::Matrix<double, 3, 4> P2 = T_2_1.matrix3x4();
  Eigen::Matrix4d A;
  A.row(0) << -1.0, 0.0, x1.x(), 0.0;
  A.row(1) << 0.0, -1.0, x1.y(), 0.0;
  A.row(2) = x2.x() * P2.row(2) - P2.row(0);
  A.row(3) = x2.y() * P2.row(2) - P2.row(1);
  // Rows of similar scale (unit-norm-ish), so the smallest singular vector is well defined.
  for (int r = 0; r < 4; ++r) {
    const double n = A.row(r).norm();
    if (n > 0.0) {
      A.row(r) /= n;
    }
  }
  // The unit null vector of A: the eigenvector of A^T A with the smallest eigenvalue (the rows
  // are unit-normed, so squaring the condition number costs nothing that matters here; the
  // self-adjoint solver costs half the 4x4 SVD).
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eigen(A.transpose() * A);
  const Eigen::Vector4d X = eigen.eigenvectors().col(0);
  if (!(std::abs(X(3)) > 1e-12 * X.head<3>().norm())) {
    return std::nullopt;
  }
  const Vector3d p = X.head<3>() / X(3);
  if (!p.allFinite()) {
    return std::nullopt;
  }
  return p;
}

bool TwoViewEstimator::configure(int max_correspondences, const TwoViewConfig& config) {
  config_ = config;
  max_correspondences_ = std::max(0, max_correspondences);
  const auto n = static_cast<std::size_t>(max_correspondences_);
  result_.inlier.reserve(n);
  result_.points_1.reserve(n);
  model_inlier_.resize(n);
  other_inlier_.resize(n);
  idx_.resize(n);
  fit_1_.resize(n);
  fit_2_.resize(n);
  for (std::vector<double>& p : parallax_) {
    p.resize(n);
  }
  median_scratch_.resize(n);
  good_.resize(n);
  points_.resize(n);
  return max_correspondences >= 0 && config.ransac_iterations >= 1 && config.inlier_px > 0.0;
}

const TwoViewResult& TwoViewEstimator::refuse(const char* reason) {
  result_.ok = false;
  result_.reason = reason;
  return result_;
}

const TwoViewResult& TwoViewEstimator::estimate(std::span<const Vector2d> x1,
                                                std::span<const Vector2d> x2, double focal_px) {
  // Reset the scalars field by field: assigning a fresh result would drop the vectors' storage.
  result_.ok = false;
  result_.reason = "";
  result_.model = TwoViewModel::None;
  result_.T_2_1 = SE3d();
  result_.inliers = 0;
  result_.median_parallax_deg = 0.0;
  result_.model_inliers = 0;
  result_.score_homography = 0.0;
  result_.score_essential = 0.0;
  result_.best_good = 0;
  result_.second_good = 0;
  const std::size_t n = x1.size();
  if (n > static_cast<std::size_t>(max_correspondences_)) {
    result_.inlier.clear();
    result_.points_1.clear();
    return refuse(x2.size() != n ? "size mismatch" : "too many correspondences");
  }
  result_.inlier.assign(n, 0);  // within the capacity reserved by configure(): no allocation
  result_.points_1.assign(n, Vector3d::Constant(kNaN));
  if (x2.size() != n) {
    return refuse("size mismatch");
  }
  if (!(focal_px > 0.0) || !std::isfinite(focal_px)) {
    return refuse("bad focal length");
  }
  const TwoViewConfig& config = config_;
  if (config.ransac_iterations < 1 || !(config.inlier_px > 0.0)) {
    return refuse("bad config");
  }
  if (n < static_cast<std::size_t>(std::max(8, config.min_inliers))) {
    return refuse("too few correspondences");
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (!x1[i].allFinite() || !x2[i].allFinite()) {
      return refuse("non-finite correspondence");
    }
  }
  const double t2 = sq(config.inlier_px / focal_px);  // threshold squared, normalised units
  const double px2 = sq(focal_px);                    // normalised^2 -> pixels^2

  // 1.-2. RANSAC: one sample of 8 per iteration, E from all 8, H from the first 4.
  SplitMix64 rng(config.seed);
  std::array<std::size_t, 8> sample{};
  std::array<Vector2d, 8> s1;
  std::array<Vector2d, 8> s2;
  double best_e = 0.0;
  double best_h = 0.0;
  Matrix3d E = Matrix3d::Zero();
  Matrix3d H = Matrix3d::Zero();
  for (int it = 0; it < config.ransac_iterations; ++it) {
    for (std::size_t k = 0; k < sample.size(); ++k) {
      bool repeated = true;
      while (repeated) {
        sample[k] = rng.below(n);
        repeated = std::find(sample.begin(), sample.begin() + static_cast<std::ptrdiff_t>(k),
                             sample[k]) != sample.begin() + static_cast<std::ptrdiff_t>(k);
      }
      s1[k] = x1[sample[k]];
      s2[k] = x2[sample[k]];
    }
    if (const std::optional<Matrix3d> E_s = essentialEightPoint(s1, s2)) {
      const double score = scoreEssential(*E_s, x1, x2, t2, {}, best_e);
      if (score > best_e) {
        best_e = score;
        E = *E_s;
      }
    }
    const std::span<const Vector2d> m1(s1.data(), 4);
    const std::span<const Vector2d> m2(s2.data(), 4);
    if (const std::optional<Matrix3d> H_s = homographyDlt(m1, m2)) {
      const double score = scoreHomography(*H_s, x1, x2, t2, {}, best_h);
      if (score > best_h) {
        best_h = score;
        H = *H_s;
      }
    }
  }
  result_.score_essential = best_e * px2;
  result_.score_homography = best_h * px2;
  if (!(best_e + best_h > 0.0)) {
    return refuse("no model");
  }

  // 3. Model selection and one refit on the chosen model's inliers.
  const bool use_h = best_h / (best_h + best_e) > config.homography_ratio;
  result_.model = use_h ? TwoViewModel::Homography : TwoViewModel::Essential;
  const std::span<std::uint8_t> model_inlier(model_inlier_.data(), n);
  const std::span<std::uint8_t> other_inlier(other_inlier_.data(), n);
  const auto score = [&](const Matrix3d& M, std::span<std::uint8_t> mask) {
    return use_h ? scoreHomography(M, x1, x2, t2, mask) : scoreEssential(M, x1, x2, t2, mask);
  };
  // The indices of the flagged correspondences, in idx_.
  const auto indices = [&](std::span<const std::uint8_t> mask) {
    std::size_t count = 0;
    for (std::size_t i = 0; i < n; ++i) {
      if (mask[i] != 0) {
        idx_[count++] = static_cast<int>(i);
      }
    }
    return std::span<const int>(idx_.data(), count);
  };
  Matrix3d M = use_h ? H : E;
  const double best_score = score(M, model_inlier);
  {
    std::size_t m = 0;
    for (std::size_t i = 0; i < n; ++i) {
      if (model_inlier[i] != 0) {
        fit_1_[m] = x1[i];
        fit_2_[m] = x2[i];
        ++m;
      }
    }
    const std::span<const Vector2d> i1(fit_1_.data(), m);
    const std::span<const Vector2d> i2(fit_2_.data(), m);
    const std::optional<Matrix3d> refit =
        use_h ? homographyDlt(i1, i2) : essentialEightPoint(i1, i2);
    if (refit && score(*refit, other_inlier) >= best_score) {
      M = *refit;
      std::copy(other_inlier.begin(), other_inlier.end(), model_inlier.begin());
    }
  }
  // Then the geometric errors of those inliers, by Levenberg-Marquardt with a robust loss (the
  // linear fits minimise an algebraic error, which at a small baseline leaves the translation
  // direction degrees off); twice, the second time on the refined model's inliers.
  for (int round = 0; round < 2; ++round) {
    const std::span<const int> in_idx = indices(model_inlier);
    if (in_idx.size() < 8) {
      break;
    }
    const double current = score(M, {});
    const Matrix3d refined =
        use_h ? refineHomography(M, x1, x2, in_idx, sq(kTransferScale) * t2)
              : refineEssentialMultiStart(M, x1, x2, in_idx, t2, round == 0 ? kEssentialStarts : 0);
    if (!refined.allFinite() || score(refined, other_inlier) < current) {
      break;
    }
    M = refined;
    const bool changed =
        !std::equal(other_inlier.begin(), other_inlier.end(), model_inlier.begin());
    std::copy(other_inlier.begin(), other_inlier.end(), model_inlier.begin());
    if (!changed) {
      break;
    }
  }
  const std::span<const int> idx = indices(model_inlier);
  result_.model_inliers = static_cast<int>(idx.size());
  if (result_.model_inliers < config.min_inliers) {
    return refuse("too few inliers");
  }

  // 4. Motion candidates.
  std::array<SE3d, 8> candidates;
  int num_candidates = 0;
  if (use_h) {
    num_candidates = decomposeHomography(M, candidates);
    if (num_candidates == 0) {
      return refuse("no parallax");  // H is a rotation: nothing to triangulate
    }
  } else {
    const std::array<SE3d, 4> motions = decomposeEssential(M);
    std::copy(motions.begin(), motions.end(), candidates.begin());
    num_candidates = 4;
  }

  // 5. Triangulation of every inlier for every candidate.
  const double min_point_parallax_rad = config.min_point_parallax_deg / kDegPerRad;
  std::array<CandidateStats, 8> stats{};
  const auto parallax = [&](int c) {
    return std::span<double>(parallax_[static_cast<std::size_t>(c)].data(), idx.size());
  };
  for (int c = 0; c < num_candidates; ++c) {
    stats[static_cast<std::size_t>(c)] =
        evaluateCandidate(candidates[static_cast<std::size_t>(c)], x1, x2, idx, t2,
                          min_point_parallax_rad, parallax(c), {}, {});
  }
  // The best by good points, ties broken by the points in front (at low parallax the good
  // counts are all near zero and the front count still picks the right rotation).
  const auto better = [&](int a, int b) {
    const auto& sa = stats[static_cast<std::size_t>(a)];
    const auto& sb = stats[static_cast<std::size_t>(b)];
    return sa.good > sb.good || (sa.good == sb.good && sa.front > sb.front);
  };
  int best = 0;
  for (int c = 1; c < num_candidates; ++c) {
    if (better(c, best)) {
      best = c;
    }
  }
  const auto bu = static_cast<std::size_t>(best);
  int second_good = 0;
  for (int c = 0; c < num_candidates; ++c) {
    const auto cu = static_cast<std::size_t>(c);
    if (c != best && !sameMotion(candidates[cu], candidates[bu])) {
      second_good = std::max(second_good, stats[cu].good);
    }
  }
  result_.best_good = stats[bu].good;
  result_.second_good = second_good;
  result_.T_2_1 = candidates[bu];
  const double needed = std::max(static_cast<double>(config.min_inliers),
                                 config.min_good_fraction * static_cast<double>(idx.size()));
  if (static_cast<double>(stats[bu].good) < needed) {
    // Tell a lack of parallax from a bad geometry by the candidate that explains the most points.
    int most_front = 0;
    for (int c = 1; c < num_candidates; ++c) {
      if (stats[static_cast<std::size_t>(c)].front >
          stats[static_cast<std::size_t>(most_front)].front) {
        most_front = c;
      }
    }
    result_.median_parallax_deg = median(parallax(most_front), median_scratch_);
    if (stats[static_cast<std::size_t>(most_front)].front == 0 ||
        result_.median_parallax_deg < config.min_parallax_deg) {
      return refuse("no parallax");
    }
    return refuse("too few good points");
  }
  result_.median_parallax_deg = median(parallax(best), median_scratch_);
  if (result_.median_parallax_deg < config.min_parallax_deg) {
    return refuse("no parallax");
  }
  if (static_cast<double>(second_good) >
      config.ambiguity_ratio * static_cast<double>(stats[bu].good)) {
    return refuse("ambiguous");
  }

  // Accepted: the chosen candidate's good points.
  const std::span<std::uint8_t> good(good_.data(), idx.size());
  const std::span<Vector3d> points(points_.data(), idx.size());
  std::fill(points.begin(), points.end(), Vector3d::Constant(kNaN));
  evaluateCandidate(candidates[bu], x1, x2, idx, t2, min_point_parallax_rad, parallax(best), good,
                    points);
  for (std::size_t k = 0; k < idx.size(); ++k) {
    if (good[k] != 0) {
      const auto i = static_cast<std::size_t>(idx[k]);
      result_.inlier[i] = 1;
      result_.points_1[i] = points[k];
      ++result_.inliers;
    }
  }
  result_.ok = true;
  result_.reason = "";
  return result_;
}

TwoViewResult estimateTwoView(std::span<const Vector2d> x1, std::span<const Vector2d> x2,
                              double focal_px, const TwoViewConfig& config) {
  TwoViewEstimator estimator;
  estimator.configure(static_cast<int>(x1.size()), config);
  return estimator.estimate(x1, x2, focal_px);
}

}  // namespace lumaslam::direct
