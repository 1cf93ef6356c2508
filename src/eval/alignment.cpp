#include "eval/alignment.h"

#include <cmath>
#include <string>

#include <Eigen/Geometry>

namespace lumaslam::eval {

std::optional<AlignMode> parseAlignMode(std::string_view s) {
  if (s == "none") {
    return AlignMode::None;
  }
  if (s == "se3") {
    return AlignMode::Se3;
  }
  if (s == "sim3") {
    return AlignMode::Sim3;
  }
  return std::nullopt;
}

std::string_view toString(AlignMode mode) {
  switch (mode) {
    case AlignMode::None:
      return "none";
    case AlignMode::Se3:
      return "se3";
    case AlignMode::Sim3:
      return "sim3";
  }
  return "none";
}

Result<Sim3d> alignUmeyama(std::span<const Eigen::Vector3d> est,
                           std::span<const Eigen::Vector3d> gt, AlignMode mode) {
  if (est.size() != gt.size()) {
    return makeError(ErrorKind::Internal, "alignUmeyama: " + std::to_string(est.size()) +
                                              " estimate positions for " +
                                              std::to_string(gt.size()) + " ground-truth ones");
  }
  if (mode == AlignMode::None) {
    return Sim3d();
  }
  const std::size_t n = est.size();
  if (n < 3) {
    return inputError(std::string(toString(mode)) +
                      " alignment needs at least 3 associated poses, " + "got " +
                      std::to_string(n));
  }
  Eigen::Matrix3Xd src(3, static_cast<Eigen::Index>(n));
  Eigen::Matrix3Xd dst(3, static_cast<Eigen::Index>(n));
  for (std::size_t i = 0; i < n; ++i) {
    src.col(static_cast<Eigen::Index>(i)) = est[i];
    dst.col(static_cast<Eigen::Index>(i)) = gt[i];
  }
  const bool with_scale = mode == AlignMode::Sim3;
  if (with_scale) {
    const Eigen::Vector3d mean = src.rowwise().mean();
    const double spread = (src.colwise() - mean).squaredNorm() / static_cast<double>(n);
    if (!(spread > 0.0)) {
      return inputError(
          "sim3 alignment: the associated estimate positions are all the same point, so the "
          "scale is undefined");
    }
  }
  const Eigen::Matrix4d T = Eigen::umeyama(src, dst, with_scale);
  if (!T.allFinite()) {
    return inputError(std::string(toString(mode)) +
                      " alignment failed: the Umeyama solution is not finite");
  }
  const Eigen::Matrix3d scaled_rotation = T.topLeftCorner<3, 3>();
  // det(s R) = s^3 det(R) = s^3; Eigen leaves s = 1 when with_scale is false.
  const double s = with_scale ? std::cbrt(scaled_rotation.determinant()) : 1.0;
  if (!(s > 0.0)) {
    return inputError("sim3 alignment failed: the fitted scale is not positive");
  }
  return Sim3d(s, Eigen::Matrix3d(scaled_rotation / s), Eigen::Vector3d(T.topRightCorner<3, 1>()));
}

}  // namespace lumaslam::eval
