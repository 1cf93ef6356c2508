#include "sim/renderer.h"

#include <algorithm>
#include <cmath>

namespace lumaslam::sim {
namespace {

constexpr int kTile = 16;
constexpr float kMaxElongation = 4.0F;  // footprint stretch allowed at grazing incidence

}  // namespace

Renderer::Renderer(const Scene& scene, const Intrinsics& k, const RenderSettings& settings)
    : scene_(scene), k_(k), settings_(settings) {
  tiles_x_ = (k.width + kTile - 1) / kTile;
  tiles_y_ = (k.height + kTile - 1) / kTile;
  tile_masks_.assign(static_cast<std::size_t>(tiles_x_) * static_cast<std::size_t>(tiles_y_), 0);
  regions_.assign(static_cast<std::size_t>(k.width) * static_cast<std::size_t>(k.height), 0);
  row_poses_.resize(static_cast<std::size_t>(k.height));
}

void Renderer::computeTileMasks(const SE3d& a, const SE3d& b) {
  std::fill(tile_masks_.begin(), tile_masks_.end(), 0);
  const auto& boxes = scene_.boxes();
  for (std::size_t bi = 0; bi < boxes.size() && bi < 64; ++bi) {
    const Box& box = boxes[bi];
    double x0 = 1e30;
    double y0 = 1e30;
    double x1 = -1e30;
    double y1 = -1e30;
    int behind = 0;  // corners (of both poses) behind the near plane
    for (const SE3d* pose : {&a, &b}) {
      const SE3d T_cam_world = pose->inverse();
      for (int c = 0; c < 8; ++c) {
        const Eigen::Vector3d pw((c & 1) != 0 ? box.hi[0] : box.lo[0],
                                 (c & 2) != 0 ? box.hi[1] : box.lo[1],
                                 (c & 4) != 0 ? box.hi[2] : box.lo[2]);
        const Eigen::Vector3d pc = T_cam_world * pw;
        if (pc.z() < 0.05) {
          ++behind;
          continue;
        }
        const double u = k_.fx * pc.x() / pc.z() + k_.cx;
        const double v = k_.fy * pc.y() / pc.z() + k_.cy;
        x0 = std::min(x0, u);
        x1 = std::max(x1, u);
        y0 = std::min(y0, v);
        y1 = std::max(y1, v);
      }
    }
    if (behind == 16) {
      continue;  // entirely behind the camera in both poses
    }
    int tx0 = 0;
    int ty0 = 0;
    int tx1 = tiles_x_ - 1;
    int ty1 = tiles_y_ - 1;
    if (behind == 0) {
      // A box is convex: its projection lies inside the hull of its corners' projections.
      // Margin of 2 px for sub-pixel jitter and supersampling offsets.
      tx0 = std::max(0, static_cast<int>(std::floor((x0 - 2) / kTile)));
      ty0 = std::max(0, static_cast<int>(std::floor((y0 - 2) / kTile)));
      tx1 = std::min(tiles_x_ - 1, static_cast<int>(std::floor((x1 + 2) / kTile)));
      ty1 = std::min(tiles_y_ - 1, static_cast<int>(std::floor((y1 + 2) / kTile)));
    }
    for (int ty = ty0; ty <= ty1; ++ty) {
      for (int tx = tx0; tx <= tx1; ++tx) {
        tile_masks_[static_cast<std::size_t>(ty) * static_cast<std::size_t>(tiles_x_) +
                    static_cast<std::size_t>(tx)] |= (1ULL << bi);
      }
    }
  }
}

float Renderer::shadePixel(const SE3d& pose, float u, float v, std::uint64_t mask,
                           int* region) const {
  const Eigen::Matrix3d& R = pose.so3().matrix();
  const Eigen::Vector3d& t = pose.translation();
  const double xn = (static_cast<double>(u) - k_.cx) / k_.fx;
  const double yn = (static_cast<double>(v) - k_.cy) / k_.fy;
  const Eigen::Vector3d dw = R.col(0) * xn + R.col(1) * yn + R.col(2);
  const float o[3] = {static_cast<float>(t.x()), static_cast<float>(t.y()),
                      static_cast<float>(t.z())};
  const float d[3] = {static_cast<float>(dw.x()), static_cast<float>(dw.y()),
                      static_cast<float>(dw.z())};
  const Hit hit = scene_.trace(o, d, mask);
  const float len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
  const float cosine = std::abs(d[hit.axis]) / len;
  const float stretch = std::min(1.0F / std::max(cosine, 1e-3F), kMaxElongation);
  const float footprint = hit.t * len / static_cast<float>(k_.fx) * stretch;
  return scene_.shade(hit, o, d, footprint, region);
}

void Renderer::pass(const SE3d* fixed_pose, float jx, float jy, float w, bool record_regions,
                    ImageF32& acc) {
  const int W = k_.width;
  const int H = k_.height;
  const ImageView<float> out = acc.view();
  for (int y = 0; y < H; ++y) {
    const SE3d& pose =
        fixed_pose != nullptr ? *fixed_pose : row_poses_[static_cast<std::size_t>(y)];
    const Eigen::Matrix3d& R = pose.so3().matrix();
    const Eigen::Vector3d& tr = pose.translation();
    const float o[3] = {static_cast<float>(tr.x()), static_cast<float>(tr.y()),
                        static_cast<float>(tr.z())};
    const double yn = (y + static_cast<double>(jy) - k_.cy) / k_.fy;
    const Eigen::Vector3d base = R.col(1) * yn + R.col(2);
    const Eigen::Vector3d step = R.col(0) / k_.fx;
    const float b[3] = {static_cast<float>(base.x()), static_cast<float>(base.y()),
                        static_cast<float>(base.z())};
    const float s[3] = {static_cast<float>(step.x()), static_cast<float>(step.y()),
                        static_cast<float>(step.z())};
    const float inv_fx = 1.0F / static_cast<float>(k_.fx);
    float* row = out.row(y);
    int* reg = regions_.data() + static_cast<std::ptrdiff_t>(y) * W;
    const std::uint64_t* masks =
        tile_masks_.data() + static_cast<std::ptrdiff_t>(y / kTile) * tiles_x_;
    for (int x = 0; x < W; ++x) {
      const float dx = static_cast<float>(x) + jx - static_cast<float>(k_.cx);
      const float d[3] = {b[0] + dx * s[0], b[1] + dx * s[1], b[2] + dx * s[2]};
      const Hit hit = scene_.trace(o, d, masks[x / kTile]);
      const float len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
      const float cosine = std::abs(d[hit.axis]) / len;
      const float stretch = std::min(1.0F / std::max(cosine, 1e-3F), kMaxElongation);
      int region = 0;
      const float L = scene_.shade(hit, o, d, hit.t * len * inv_fx * stretch, &region);
      row[x] += w * L;
      if (record_regions) {
        reg[x] = region;
      }
    }
  }
}

int Renderer::render(const CameraPath& path, double t, double exposure_s, ImageF32& out) {
  const int W = k_.width;
  const int H = k_.height;
  out.resize(W, H);
  out.fill(0.0F);
  const bool rolling = settings_.line_time_s > 0.0;
  const double row_centre = 0.5 * (H - 1);

  // Sub-frames: enough that the image moves <= ~1.5 px between them (the sub-pixel jitter
  // fills in between).
  int samples = 1;
  if (settings_.motion_blur && exposure_s > 0.0) {
    const SE3d a = path.pose(t - 0.5 * exposure_s);
    const SE3d b = path.pose(t + 0.5 * exposure_s);
    double motion = 0.0;
    for (const double u : {0.0, 0.5, 1.0}) {
      for (const double v : {0.0, 0.5, 1.0}) {
        const Eigen::Vector3d pc((u * W - k_.cx) / k_.fx * 2.0, (v * H - k_.cy) / k_.fy * 2.0,
                                 2.0);  // a point 2 m in front
        const Eigen::Vector3d pw = a * pc;
        const Eigen::Vector3d pb = b.inverse() * pw;
        if (pb.z() > 0.1) {
          const double du = k_.fx * pb.x() / pb.z() + k_.cx - u * W;
          const double dv = k_.fy * pb.y() / pb.z() + k_.cy - v * H;
          motion = std::max(motion, std::hypot(du, dv));
        }
      }
    }
    samples = std::clamp(static_cast<int>(std::ceil(motion / 1.5)), 1, settings_.max_blur_samples);
    if (samples > 1) {
      samples = std::max(samples, 4);  // enough jittered samples to anti-alias edges too
    }
  }
  // Stratified sub-pixel jitter (rotated grid) for the blurred case.
  static constexpr float kJitter[4][2] = {
      {-0.125F, -0.375F}, {0.375F, -0.125F}, {0.125F, 0.375F}, {-0.375F, 0.125F}};
  const float w = 1.0F / static_cast<float>(samples);
  for (int s = 0; s < samples; ++s) {
    const double ts = samples == 1 ? t : t + ((s + 0.5) / samples - 0.5) * exposure_s;
    SE3d centre_pose = path.pose(ts);
    if (rolling) {
      for (int y = 0; y < H; ++y) {
        row_poses_[static_cast<std::size_t>(y)] =
            path.pose(ts + (y - row_centre) * settings_.line_time_s);
      }
      computeTileMasks(row_poses_.front(), row_poses_.back());
    } else {
      computeTileMasks(centre_pose, centre_pose);
    }
    const float jx = samples == 1 ? 0.0F : kJitter[s % 4][0];
    const float jy = samples == 1 ? 0.0F : kJitter[s % 4][1];
    pass(rolling ? nullptr : &centre_pose, jx, jy, w, samples == 1, out);
  }

  // Edge supersampling (single sub-frame only; blurred frames are jittered already).
  if (samples == 1 && settings_.edge_supersampling) {
    const ImageView<float> img = out.view();
    const SE3d centre_pose = path.pose(t);
    for (int y = 0; y < H; ++y) {
      const int* reg = regions_.data() + static_cast<std::ptrdiff_t>(y) * W;
      for (int x = 0; x < W; ++x) {
        const int r = reg[x];
        const bool edge = (x + 1 < W && reg[x + 1] != r) || (x > 0 && reg[x - 1] != r) ||
                          (y + 1 < H && reg[x + W] != r) || (y > 0 && reg[x - W] != r);
        if (!edge) {
          continue;
        }
        const SE3d& pose = rolling ? row_poses_[static_cast<std::size_t>(y)] : centre_pose;
        const std::uint64_t mask = ~0ULL;
        float sum = 0.0F;
        for (const auto& j : kJitter) {
          sum += shadePixel(pose, static_cast<float>(x) + j[0], static_cast<float>(y) + j[1], mask,
                            nullptr);
        }
        img(x, y) = 0.25F * sum;
      }
    }
  }
  return samples;
}

Eigen::Vector3d Renderer::pointAt(const SE3d& T_world_cam, double u, double v) const {
  const Eigen::Matrix3d& R = T_world_cam.so3().matrix();
  const Eigen::Vector3d& t = T_world_cam.translation();
  const Eigen::Vector3d dw = R * Eigen::Vector3d((u - k_.cx) / k_.fx, (v - k_.cy) / k_.fy, 1.0);
  const float o[3] = {static_cast<float>(t.x()), static_cast<float>(t.y()),
                      static_cast<float>(t.z())};
  const float d[3] = {static_cast<float>(dw.x()), static_cast<float>(dw.y()),
                      static_cast<float>(dw.z())};
  const Hit hit = scene_.trace(o, d, ~0ULL);
  return t + static_cast<double>(hit.t) * dw;
}

}  // namespace lumaslam::sim
