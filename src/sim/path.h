#pragma once
// Smooth, closed, hand-held-like camera trajectories for the simulator.
//
// Position and orientation (yaw, pitch, roll) are periodic uniform cubic B-splines over the
// sequence duration T, so the camera returns exactly to its start pose at t = T (loop closure
// and start/end alignment can be tested), plus a small periodic hand shake (harmonics with an
// integer number of cycles over T, around 1-4 Hz). `Wander` moves inside a free region with the
// view swinging around a base direction; `Circuit` walks a loop around the room's centre,
// turning once, looking diagonally outwards.
//
// Speed control: Wander control points are scaled about the region centre to the requested
// mean speed (as far as the region allows); orientation deviations are scaled down until the
// peak angular rate is within the limit. The achieved figures are reported (stats()).
//
// Conventions: T_world_cam, world z up, camera x right, y down, z forward.
//
// Thread-safety: immutable after construction.

#include <array>
#include <cstdint>
#include <nlohmann/json_fwd.hpp>
#include <vector>

#include <Eigen/Core>

#include "core/se3.h"

namespace lumaslam::sim {

struct MotionConfig {
  enum class Kind { Wander, Circuit };
  Kind kind = Kind::Wander;
  double duration_s = 10.0;
  double mean_speed = 0.5;  // m/s (Wander target)
  int control_points = 8;
  std::array<double, 6> region = {2.5, 5.5, 2.0, 4.0, 1.1, 1.7};  // x, y, z min/max
  double yaw_centre_deg = 0.0;
  double yaw_range_deg = 90.0;  // half-range of the swing around the centre
  double pitch_range_deg = 12.0;
  double roll_range_deg = 4.0;
  double circuit_look_out_deg = 55.0;  // Circuit: view angle to the right of the heading
  double max_angular_rate_deg = 90.0;
  double shake_deg = 0.4;  // hand-shake amplitude (each of 3 harmonics)
  double shake_m = 0.002;  // positional shake amplitude
};

struct PathStats {
  double length_m = 0;
  double mean_speed = 0;
  double max_speed = 0;
  double mean_angular_rate_deg = 0;
  double max_angular_rate_deg = 0;
};

class CameraPath {
 public:
  CameraPath(const MotionConfig& config, std::uint64_t seed);

  [[nodiscard]] SE3d pose(double t) const;
  [[nodiscard]] Eigen::Vector3d position(double t) const;
  [[nodiscard]] double duration() const { return config_.duration_s; }
  [[nodiscard]] const PathStats& stats() const { return stats_; }
  // Positions sampled every `dt` seconds (for clearance checks).
  [[nodiscard]] std::vector<std::array<float, 3>> samples(double dt) const;
  [[nodiscard]] nlohmann::json describe() const;

 private:
  struct Harmonic {
    double cycles;  // integer number of cycles over the duration
    double phase;
    double amp;
  };
  [[nodiscard]] Eigen::Vector3d angles(double t) const;  // yaw, pitch, roll (rad)
  void computeStats();

  MotionConfig config_;
  std::vector<Eigen::Vector3d> pos_ctrl_;
  std::vector<Eigen::Vector3d> ang_ctrl_;  // deviations (rad), scaled by ang_scale_
  double ang_scale_ = 1.0;
  double circuit_phase0_ = 0.0;                 // Circuit: angle of the first control point
  std::array<std::vector<Harmonic>, 6> shake_;  // yaw, pitch, roll, x, y, z
  PathStats stats_;
};

}  // namespace lumaslam::sim
