#pragma once
// The simulated world: a closed room (an axis-aligned box seen from inside) with furniture boxes
// and pillars (axis-aligned boxes), textured by procedural mip-mapped textures, lit by an ambient
// term and point lights (Lambertian, cos/d^2 falloff, no shadows), with emissive rectangles on
// the room's faces (a window, a ceiling lamp) 10-30x brighter than the walls.
//
// World frame: z up, metres. Faces are numbered 2 * axis + side (side 1 = the max face); the
// room's faces are surfaces 0..5, box b's faces are 6 + 6 b + face. Surface coordinates (u, v)
// in metres: x-faces (y, z), y-faces (x, z), z-faces (x, y).
//
// Thread-safety: immutable after build; trace()/shade() may be called concurrently.

#include <array>
#include <cstdint>
#include <nlohmann/json_fwd.hpp>
#include <string>
#include <vector>

#include "sim/texture.h"

namespace lumaslam::sim {

struct Box {
  float lo[3] = {0, 0, 0};
  float hi[3] = {0, 0, 0};
};

struct Material {
  int texture = 0;        // index into Scene::textures
  float inv_texel = 250;  // texels per metre
  float u_offset = 0;     // metres
  float v_offset = 0;
  float gain = 1;  // albedo = bias + gain * texture
  float bias = 0;
};

struct Emitter {
  int face = 0;  // room face 0..5
  float u0 = 0, u1 = 0, v0 = 0, v1 = 0;
  float radiance = 10;  // mean radiance of the bright part
  float bar = 0;        // half-width of window bars (metres); 0: none
  int texture = 0;      // modulation (clouds, diffuser)
};

struct PointLight {
  float pos[3] = {0, 0, 0};
  float intensity = 1;  // irradiance at 1 m, normal incidence
};

struct SceneConfig {
  double room[3] = {8.0, 6.0, 3.0};
  int texture_size = 1024;  // texels per side (power of two)
  double texel_m = 0.004;   // physical texel size
  int boxes = 6;            // furniture along the walls
  int pillars = 2;          // floor-to-ceiling pillars inside
  bool window = true;
  double window_ratio = 20;            // window radiance / typical wall radiance
  double window_size[2] = {1.6, 1.2};  // width, height (m); bottom edge at 0.9 m or lower
  bool lamp = true;
  double light_scale = 1;        // scales all lighting and emitters (dark scenes)
  std::vector<int> plain_faces;  // room faces painted nearly textureless
  // Walls and boxes draw from this (the soft Noise texture covers the ceiling and emitters).
  std::vector<TextureKind> palette = {TextureKind::DeadLeaves, TextureKind::Bricks,
                                      TextureKind::Poster};
  double pillar_region[4] = {0.35, 0.65, 0.35, 0.65};  // fraction of room x, y for pillars
};

struct Hit {
  float t = 0;       // ray parameter (camera depth for rays with camera-frame z = 1)
  int surface = -1;  // -1: nothing (cannot happen from inside the room)
  int axis = 0;      // normal axis
  float u = 0, v = 0;
};

class Scene {
 public:
  static Scene build(const SceneConfig& config, std::uint64_t seed);

  // Nearest hit along o + t d, t > 0. `box_mask` bit b set: box b may be hit (b < 64).
  [[nodiscard]] inline Hit trace(const float o[3], const float d[3], std::uint64_t box_mask) const {
    Hit hit;
    const float inv[3] = {1.0F / d[0], 1.0F / d[1], 1.0F / d[2]};
    // Room (seen from inside): exit distances per axis.
    hit.t = 3.4e38F;
    for (int a = 0; a < 3; ++a) {
      const bool up = d[a] > 0.0F;
      const float t = ((up ? room_.hi[a] : room_.lo[a]) - o[a]) * inv[a];
      if (t < hit.t && d[a] != 0.0F) {
        hit.t = t;
        hit.axis = a;
        hit.surface = 2 * a + (up ? 1 : 0);
      }
    }
    std::uint64_t m = box_mask & box_bits_;
    while (m != 0) {
      const int b = __builtin_ctzll(m);
      m &= m - 1;
      const Box& bx = boxes_[static_cast<std::size_t>(b)];
      float tn = 0.0F;
      float tf = hit.t;
      int axis = -1;
      for (int a = 0; a < 3; ++a) {
        float t0 = (bx.lo[a] - o[a]) * inv[a];
        float t1 = (bx.hi[a] - o[a]) * inv[a];
        if (t0 > t1) {
          std::swap(t0, t1);
        }
        if (t0 > tn) {
          tn = t0;
          axis = a;
        }
        tf = t1 < tf ? t1 : tf;
      }
      if (axis >= 0 && tn < tf) {
        hit.t = tn;
        hit.axis = axis;
        hit.surface = 6 + 6 * b + 2 * axis + (d[axis] > 0.0F ? 0 : 1);
      }
    }
    const float p[3] = {o[0] + hit.t * d[0], o[1] + hit.t * d[1], o[2] + hit.t * d[2]};
    const int ua = hit.axis == 0 ? 1 : 0;
    const int va = hit.axis == 2 ? 1 : 2;
    hit.u = p[ua];
    hit.v = p[va];
    return hit;
  }

  // Radiance leaving the hit point towards the camera. `footprint_m`: the pixel's size on the
  // surface (selects the mip level). Emitter hits return their (much larger) radiance.
  // `region` (optional) receives an id that differs across every radiance discontinuity the
  // textures do not filter (surface boundaries, window edges and bars): the renderer
  // supersamples pixels where it changes.
  [[nodiscard]] float shade(const Hit& hit, const float o[3], const float d[3], float footprint_m,
                            int* region = nullptr) const;

  [[nodiscard]] const std::vector<Box>& boxes() const { return boxes_; }
  [[nodiscard]] const Box& room() const { return room_; }
  [[nodiscard]] const std::vector<Emitter>& emitters() const { return emitters_; }
  // Removes boxes closer than `clearance` to any of the points (keeps indices of the rest
  // contiguous; materials follow).
  void removeBoxesNear(const std::vector<std::array<float, 3>>& points, float clearance);
  // Typical wall radiance (albedo 0.5 under the mean lighting): the unit the emitters scale.
  [[nodiscard]] float typicalRadiance() const { return typical_radiance_; }

  [[nodiscard]] nlohmann::json describe() const;

 private:
  Box room_;
  std::vector<Box> boxes_;
  std::uint64_t box_bits_ = 0;
  std::vector<Material> materials_;  // per surface
  std::vector<Emitter> emitters_;
  std::vector<PointLight> lights_;
  float ambient_ = 0.3F;
  float typical_radiance_ = 0.5F;
  std::vector<MipTexture> textures_;
  std::vector<TextureKind> texture_kinds_;
  std::uint64_t seed_ = 0;
};

}  // namespace lumaslam::sim
