#include "io/trajectory.h"

#include <array>
#include <cmath>

#include "io/atomic_file.h"
#include "io/text_util.h"

namespace lumaslam::io {

using detail::quoteToken;

namespace {

std::string where(const std::string& name, int line) {
  return name + ":" + std::to_string(line);
}

Result<void> parseFinite(const std::vector<std::string_view>& tokens, std::size_t first,
                         std::size_t count, double* out, const std::string& at) {
  for (std::size_t i = 0; i < count; ++i) {
    const std::string_view tok = tokens[first + i];
    if (!detail::parseDouble(tok, out[i]) || !std::isfinite(out[i])) {
      return inputError(at + ": column " + std::to_string(first + i + 1) + " " + quoteToken(tok) +
                        " is not a finite number");
    }
  }
  return ok();
}

Result<Eigen::Quaterniond> normalised(double w, double x, double y, double z,
                                      const std::string& at) {
  Eigen::Quaterniond q(w, x, y, z);
  const double n = q.norm();
  if (!(n > 1e-6)) {
    return inputError(at + ": quaternion has zero norm");
  }
  q.coeffs() /= n;
  return q;
}

Result<void> checkIncreasing(const Trajectory& poses, std::int64_t t_ns, int prev_line,
                             const std::string& at) {
  if (!poses.empty() && t_ns <= poses.back().t_ns) {
    return inputError(at + ": timestamp " + detail::formatNsAsSeconds(t_ns) +
                      " s is not after the previous one (" +
                      detail::formatNsAsSeconds(poses.back().t_ns) + " s, line " +
                      std::to_string(prev_line) + "): timestamps must strictly increase");
  }
  return ok();
}

// The tail the TUM and EuRoC readers share: order check, position v[0..2], quaternion given as
// (w, x, y, z) normalised, append; remembers the line for the next order-check message.
Result<void> appendPose(Trajectory& poses, int& prev_line, int line_number, const std::string& at,
                        std::int64_t t_ns, const double (&v)[7], std::array<double, 4> wxyz) {
  if (auto r = checkIncreasing(poses, t_ns, prev_line, at); !r) {
    return r;
  }
  auto q = normalised(wxyz[0], wxyz[1], wxyz[2], wxyz[3], at);
  if (!q) {
    return tl::unexpected(q.error());
  }
  StampedPose p;
  p.t_ns = t_ns;
  p.t = Eigen::Vector3d(v[0], v[1], v[2]);
  p.q = *q;
  poses.push_back(p);
  prev_line = line_number;
  return ok();
}

// Writers refuse what readers would reject: the mistake is the caller's.
Result<void> checkWritable(const std::string& path, const Trajectory& poses) {
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const StampedPose& p = poses[i];
    if (!p.t.allFinite() || !p.q.coeffs().allFinite() || !(p.q.norm() > 1e-6)) {
      return makeError(ErrorKind::Internal, path + ": pose " + std::to_string(i) +
                                                " is not finite; refusing to write it");
    }
    if (i > 0 && p.t_ns <= poses[i - 1].t_ns) {
      return makeError(ErrorKind::Internal, path + ": pose " + std::to_string(i) +
                                                " does not come after pose " +
                                                std::to_string(i - 1) + "; refusing to write it");
    }
  }
  return ok();
}

void appendValues(std::string& out, std::initializer_list<double> values, char sep) {
  for (const double v : values) {
    out += sep;
    detail::appendDouble(out, v);
  }
}

}  // namespace

// ---- TUM ---------------------------------------------------------------------------------------

Result<Trajectory> parseTumTrajectory(std::string_view text, const std::string& name) {
  Trajectory poses;
  int prev_line = 0;
  for (const auto& line : detail::splitLines(text)) {
    if (detail::isBlankOrComment(line.text)) {
      continue;
    }
    const std::string at = where(name, line.number);
    const auto tokens = detail::splitWhitespace(line.text);
    if (tokens.size() != 8) {
      return inputError(at + ": expected 8 columns 't tx ty tz qx qy qz qw', got " +
                        std::to_string(tokens.size()));
    }
    std::int64_t t_ns = 0;
    if (!detail::parseSecondsToNs(tokens[0], t_ns)) {
      return inputError(at + ": timestamp " + quoteToken(tokens[0]) + " is not a number");
    }
    double v[7];
    if (auto r = parseFinite(tokens, 1, 7, v, at); !r) {
      return tl::unexpected(r.error());
    }
    // v = tx ty tz qx qy qz qw
    if (auto r = appendPose(poses, prev_line, line.number, at, t_ns, v, {v[6], v[3], v[4], v[5]});
        !r) {
      return tl::unexpected(r.error());
    }
  }
  return poses;
}

Result<Trajectory> readTumTrajectory(const std::string& path) {
  auto text = detail::readTextFile(path);
  if (!text) {
    return tl::unexpected(text.error());
  }
  return parseTumTrajectory(*text, path);
}

Result<void> writeTumTrajectory(const std::string& path, const Trajectory& poses) {
  if (auto r = checkWritable(path, poses); !r) {
    return r;
  }
  std::string out = "# timestamp[s] tx ty tz qx qy qz qw (T_world_cam)\n";
  for (const auto& p : poses) {
    const Eigen::Quaterniond q = p.q.normalized();
    out += detail::formatNsAsSeconds(p.t_ns);
    appendValues(out, {p.t.x(), p.t.y(), p.t.z(), q.x(), q.y(), q.z(), q.w()}, ' ');
    out += '\n';
  }
  return writeFileAtomic(path, out);
}

// ---- KITTI -------------------------------------------------------------------------------------

Result<Trajectory> parseKittiTrajectory(std::string_view text, const std::string& name,
                                        std::string_view times_text,
                                        const std::string& times_name) {
  // Timestamps first, so that a pose line can be checked against its own time.
  std::vector<std::int64_t> times;
  std::vector<int> time_lines;
  const bool have_times = !times_name.empty() || !times_text.empty();
  if (have_times) {
    for (const auto& line : detail::splitLines(times_text)) {
      if (detail::isBlankOrComment(line.text)) {
        continue;
      }
      const std::string at = where(times_name, line.number);
      const auto tokens = detail::splitWhitespace(line.text);
      std::int64_t t = 0;
      if (tokens.size() != 1) {
        return inputError(at + ": expected 1 column (seconds), got " +
                          std::to_string(tokens.size()));
      }
      if (!detail::parseSecondsToNs(tokens[0], t)) {
        return inputError(at + ": timestamp " + quoteToken(tokens[0]) + " is not a number");
      }
      if (!times.empty() && t <= times.back()) {
        return inputError(at + ": timestamp " + std::string(tokens[0]) +
                          " s is not after the previous one (line " +
                          std::to_string(time_lines.back()) +
                          "): timestamps must strictly increase");
      }
      times.push_back(t);
      time_lines.push_back(line.number);
    }
  }

  Trajectory poses;
  for (const auto& line : detail::splitLines(text)) {
    if (detail::isBlankOrComment(line.text)) {
      continue;
    }
    const std::string at = where(name, line.number);
    const auto tokens = detail::splitWhitespace(line.text);
    if (tokens.size() != 12) {
      return inputError(at + ": expected 12 columns (3x4 matrix [R|t], row-major), got " +
                        std::to_string(tokens.size()));
    }
    double v[12];
    if (auto r = parseFinite(tokens, 0, 12, v, at); !r) {
      return tl::unexpected(r.error());
    }
    Eigen::Matrix3d R;
    R << v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10];
    const double ortho_err =
        (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
    if (ortho_err > 1e-2 || R.determinant() <= 0.0) {
      return inputError(at + ": the 3x3 part is not a rotation (|R^T R - I| = " +
                        detail::formatDouble(ortho_err) +
                        ", det = " + detail::formatDouble(R.determinant()) + ")");
    }
    StampedPose p;
    const std::size_t i = poses.size();
    if (have_times) {
      if (i >= times.size()) {
        std::string msg = at + ": more poses than timestamps in ";
        msg += times_name;
        msg += " (" + std::to_string(times.size()) + ")";
        return inputError(msg);
      }
      p.t_ns = times[i];
    } else {
      p.t_ns = static_cast<std::int64_t>(i) * 1'000'000'000LL;
    }
    p.q = Eigen::Quaterniond(R).normalized();
    p.t = Eigen::Vector3d(v[3], v[7], v[11]);
    poses.push_back(p);
  }
  if (have_times && poses.size() != times.size()) {
    return inputError(times_name + ": " + std::to_string(times.size()) + " timestamps for " +
                      std::to_string(poses.size()) + " poses in " + name);
  }
  return poses;
}

Result<Trajectory> readKittiTrajectory(const std::string& path, const std::string& times_path) {
  auto text = detail::readTextFile(path);
  if (!text) {
    return tl::unexpected(text.error());
  }
  std::string times_text;
  if (!times_path.empty()) {
    auto t = detail::readTextFile(times_path);
    if (!t) {
      return tl::unexpected(t.error());
    }
    times_text = std::move(*t);
  }
  return parseKittiTrajectory(*text, path, times_text, times_path);
}

Result<void> writeKittiTrajectory(const std::string& path, const Trajectory& poses,
                                  const std::string& times_path) {
  if (auto r = checkWritable(path, poses); !r) {
    return r;
  }
  std::string out;
  std::string times;
  for (const auto& p : poses) {
    const Eigen::Matrix3d R = p.q.normalized().toRotationMatrix();
    std::string line;
    appendValues(line,
                 {R(0, 0), R(0, 1), R(0, 2), p.t.x(), R(1, 0), R(1, 1), R(1, 2), p.t.y(), R(2, 0),
                  R(2, 1), R(2, 2), p.t.z()},
                 ' ');
    out.append(line, 1, std::string::npos);  // drop the leading separator
    out += '\n';
    times += detail::formatNsAsSeconds(p.t_ns) + "\n";
  }
  if (!times_path.empty()) {
    if (auto r = writeFileAtomic(times_path, times); !r) {
      return r;
    }
  }
  return writeFileAtomic(path, out);
}

// ---- EuRoC -------------------------------------------------------------------------------------

Result<Trajectory> parseEurocTrajectory(std::string_view text, const std::string& name) {
  Trajectory poses;
  int prev_line = 0;
  for (const auto& line : detail::splitLines(text)) {
    if (detail::isBlankOrComment(line.text)) {
      continue;
    }
    const std::string at = where(name, line.number);
    const auto fields = detail::splitFields(line.text, ',');
    if (fields.size() != 8 && fields.size() != 17) {
      return inputError(at + ": expected 8 columns 'timestamp [ns], p x y z, q w x y z' (or 17 " +
                        "with velocity and biases), got " + std::to_string(fields.size()));
    }
    std::int64_t t_ns = 0;
    if (!detail::parseInt64(fields[0], t_ns)) {
      return inputError(at + ": timestamp " + quoteToken(fields[0]) +
                        " is not an integer (nanoseconds)");
    }
    double v[7];
    if (auto r = parseFinite(fields, 1, 7, v, at); !r) {
      return tl::unexpected(r.error());
    }
    // v = px py pz qw qx qy qz (w first)
    if (auto r = appendPose(poses, prev_line, line.number, at, t_ns, v, {v[3], v[4], v[5], v[6]});
        !r) {
      return tl::unexpected(r.error());
    }
  }
  return poses;
}

Result<Trajectory> readEurocTrajectory(const std::string& path) {
  auto text = detail::readTextFile(path);
  if (!text) {
    return tl::unexpected(text.error());
  }
  return parseEurocTrajectory(*text, path);
}

Result<void> writeEurocTrajectory(const std::string& path, const Trajectory& poses) {
  if (auto r = checkWritable(path, poses); !r) {
    return r;
  }
  std::string out =
      "#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],q_RS_x [],q_RS_y [],"
      "q_RS_z []\n";
  for (const auto& p : poses) {
    const Eigen::Quaterniond q = p.q.normalized();
    out += std::to_string(p.t_ns);
    appendValues(out, {p.t.x(), p.t.y(), p.t.z(), q.w(), q.x(), q.y(), q.z()}, ',');
    out += '\n';
  }
  return writeFileAtomic(path, out);
}

}  // namespace lumaslam::io
