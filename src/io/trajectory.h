#pragma once
// Trajectory files: TUM, KITTI and EuRoC csv.
//
// A StampedPose is T_world_cam: q rotates camera coordinates into the world, t is the camera
// centre in the world. Readers normalise q (keeping its sign), reject non-finite values, wrong
// column counts and timestamps that do not strictly increase, naming file:line.
//
//   TUM    "t tx ty tz qx qy qz qw", whitespace separated, '#' comments. t in decimal seconds,
//          read exactly to the nanosecond; written with 9 decimals. Quaternion order x y z w
//          (Hamilton, scalar LAST).
//   KITTI  12 numbers per line: the 3x4 matrix [R | t] row-major, no timestamps. Timestamps come
//          from an optional times file (one decimal-seconds value per line, KITTI's
//          times.txt); without one, pose i gets t = i seconds so that pairing by time still
//          pairs by index. R must be a rotation (orthonormal within 1e-2, det > 0).
//   EuRoC  csv "#timestamp [ns], p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [],
//          q_RS_y [], q_RS_z []": integer nanoseconds, quaternion w FIRST. The reader also accepts
//          the 17-column state_groundtruth_estimate0/data.csv (velocity and biases ignored).
//
// Writers are atomic (atomic_file.h) and refuse non-finite values or non-increasing timestamps
// (an Internal error: the caller has a bug). Numbers are written as the shortest decimal that
// reads back to the same double.
//
// Thread-safety: free functions, reentrant.

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/error.h"

namespace lumaslam::io {

struct StampedPose {
  std::int64_t t_ns = 0;
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();  // rotation of T_world_cam
  Eigen::Vector3d t = Eigen::Vector3d::Zero();            // translation of T_world_cam
};

using Trajectory = std::vector<StampedPose>;

// `name` is used in error messages.
Result<Trajectory> parseTumTrajectory(std::string_view text, const std::string& name);
Result<Trajectory> readTumTrajectory(const std::string& path);
Result<void> writeTumTrajectory(const std::string& path, const Trajectory& poses);

// times_text empty: no times file (t = index seconds).
Result<Trajectory> parseKittiTrajectory(std::string_view text, const std::string& name,
                                        std::string_view times_text = {},
                                        const std::string& times_name = {});
Result<Trajectory> readKittiTrajectory(const std::string& path, const std::string& times_path = {});
// times_path empty: only the poses are written.
Result<void> writeKittiTrajectory(const std::string& path, const Trajectory& poses,
                                  const std::string& times_path = {});

Result<Trajectory> parseEurocTrajectory(std::string_view text, const std::string& name);
Result<Trajectory> readEurocTrajectory(const std::string& path);
Result<void> writeEurocTrajectory(const std::string& path, const Trajectory& poses);

}  // namespace lumaslam::io
