#include "sim/scene.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <nlohmann/json.hpp>

#include "sim/rng.h"

namespace lumaslam::sim {
namespace {

bool overlaps(const Box& a, const Box& b, float margin) {
  for (int k = 0; k < 2; ++k) {
    if (a.hi[k] + margin <= b.lo[k] || b.hi[k] + margin <= a.lo[k]) {
      return false;
    }
  }
  return true;
}

float distanceToBox(const Box& b, const std::array<float, 3>& p) {
  float s = 0.0F;
  for (int a = 0; a < 3; ++a) {
    const float d = std::max(
        {b.lo[a] - p[static_cast<std::size_t>(a)], 0.0F, p[static_cast<std::size_t>(a)] - b.hi[a]});
    s += d * d;
  }
  return std::sqrt(s);
}

nlohmann::json boxJson(const Box& b) {
  return {{"min", {b.lo[0], b.lo[1], b.lo[2]}}, {"max", {b.hi[0], b.hi[1], b.hi[2]}}};
}

// log2 for mip selection: exponent plus a quadratic fit of the mantissa's log2 (|error| < 0.01;
// a mip level off by 0.01 is invisible). std::log2 was 6 % of the render time.
float fastLog2(float x) {
  const auto bits = std::bit_cast<std::uint32_t>(x);
  const auto exponent = static_cast<float>(static_cast<int>((bits >> 23U) & 0xFFU) - 128);
  const float m = std::bit_cast<float>((bits & 0x007FFFFFU) | 0x3F800000U);  // [1, 2)
  return exponent + (-0.34484843F * m + 2.02466578F) * m - 0.67487759F;
}

}  // namespace

Scene Scene::build(const SceneConfig& c, std::uint64_t seed) {
  Scene s;
  s.seed_ = seed;
  Rng rng(seed, 0x5CE7E);
  for (int a = 0; a < 3; ++a) {
    s.room_.lo[a] = 0.0F;
    s.room_.hi[a] = static_cast<float>(c.room[a]);
  }

  // Textures: one per palette kind, plus plain paint, floor tiles and a soft noise for ceiling
  // and emitters.
  auto add_texture = [&](TextureKind kind) {
    for (std::size_t i = 0; i < s.texture_kinds_.size(); ++i) {
      if (s.texture_kinds_[i] == kind) {
        return static_cast<int>(i);
      }
    }
    s.texture_kinds_.push_back(kind);
    s.textures_.emplace_back(generateTexture(kind, c.texture_size, c.texel_m,
                                             seed * 131 + static_cast<std::uint64_t>(kind)));
    return static_cast<int>(s.textures_.size() - 1);
  };
  std::vector<int> palette;
  for (TextureKind k : c.palette) {
    palette.push_back(add_texture(k));
  }
  const int plain = add_texture(TextureKind::Plain);
  const int tiles = add_texture(TextureKind::Tiles);
  const int noise = add_texture(TextureKind::Noise);
  const float period_m = static_cast<float>(c.texture_size * c.texel_m);
  auto material = [&](int tex, float gain, float bias) {
    Material m;
    m.texture = tex;
    m.inv_texel = static_cast<float>(1.0 / c.texel_m);
    m.u_offset = static_cast<float>(rng.uniform(0, period_m));
    m.v_offset = static_cast<float>(rng.uniform(0, period_m));
    m.gain = gain;
    m.bias = bias;
    return m;
  };
  auto random_material = [&]() {
    const int tex = palette[rng.below(static_cast<std::uint32_t>(palette.size()))];
    return material(tex, static_cast<float>(rng.uniform(0.75, 1.1)),
                    static_cast<float>(rng.uniform(-0.03, 0.06)));
  };

  // Room faces 0..5: walls from the palette (or plain), tiled floor, soft ceiling.
  for (int f = 0; f < 4; ++f) {
    const bool is_plain =
        std::find(c.plain_faces.begin(), c.plain_faces.end(), f) != c.plain_faces.end();
    s.materials_.push_back(is_plain ? material(plain, 1.0F, 0.0F) : random_material());
  }
  s.materials_.push_back(material(tiles, 0.9F, 0.0F));
  s.materials_.push_back(material(noise, 0.4F, 0.45F));

  // Furniture along the walls, then pillars inside; no overlaps.
  const int wanted = std::min(c.boxes + c.pillars, 63);
  for (int i = 0; i < wanted; ++i) {
    const bool pillar = i >= c.boxes;
    for (int attempt = 0; attempt < 40; ++attempt) {
      Box b;
      if (pillar) {
        const auto w = static_cast<float>(rng.uniform(0.3, 0.5));
        const auto cx =
            static_cast<float>(c.room[0] * rng.uniform(c.pillar_region[0], c.pillar_region[1]));
        const auto cy =
            static_cast<float>(c.room[1] * rng.uniform(c.pillar_region[2], c.pillar_region[3]));
        b = Box{{cx - w / 2, cy - w / 2, 0.0F},
                {cx + w / 2, cy + w / 2, static_cast<float>(c.room[2])}};
      } else {
        const auto sx = static_cast<float>(rng.uniform(0.4, 1.2));
        const auto sy = static_cast<float>(rng.uniform(0.4, 1.0));
        const auto h = static_cast<float>(rng.uniform(0.4, 1.9));
        const auto gap = static_cast<float>(rng.uniform(0.02, 0.3));
        const int wall = static_cast<int>(rng.below(4));
        const int along = wall < 2 ? 1 : 0;  // x-walls run along y
        const int across = 1 - along;
        const float len = along == 0 ? sx : sy;
        const auto room_along = static_cast<float>(c.room[along]);
        const auto room_across = static_cast<float>(c.room[across]);
        const float depth = along == 0 ? sy : sx;
        const auto pos = static_cast<float>(rng.uniform(0.2, room_along - len - 0.2F));
        b.lo[along] = pos;
        b.hi[along] = pos + len;
        if (wall % 2 == 0) {
          b.lo[across] = gap;
          b.hi[across] = gap + depth;
        } else {
          b.hi[across] = room_across - gap;
          b.lo[across] = b.hi[across] - depth;
        }
        b.lo[2] = 0.0F;
        b.hi[2] = h;
      }
      bool ok = true;
      for (const Box& o : s.boxes_) {
        ok = ok && !overlaps(b, o, 0.1F);
      }
      if (ok) {
        s.boxes_.push_back(b);
        for (int f = 0; f < 6; ++f) {
          s.materials_.push_back(random_material());
        }
        break;
      }
    }
  }
  s.box_bits_ = s.boxes_.size() >= 64 ? ~0ULL : ((1ULL << s.boxes_.size()) - 1);

  // Lighting: ambient plus a lamp under the ceiling; emitters scale with the typical radiance.
  s.ambient_ = static_cast<float>(0.35 * c.light_scale);
  PointLight lamp;
  lamp.pos[0] = static_cast<float>(c.room[0] * rng.uniform(0.3, 0.7));
  lamp.pos[1] = static_cast<float>(c.room[1] * rng.uniform(0.3, 0.7));
  lamp.pos[2] = static_cast<float>(c.room[2] - 0.05);
  lamp.intensity = static_cast<float>(2.5 * c.light_scale);
  s.lights_.push_back(lamp);
  s.typical_radiance_ = 0.5F * (s.ambient_ + lamp.intensity / 4.0F);
  if (c.window) {
    Emitter w;
    w.face = 1;  // the x-max wall
    const auto width = static_cast<float>(std::min(c.window_size[0], c.room[1] * 0.6));
    const double height = std::min(c.window_size[1], c.room[2] - 0.6);
    const auto centre =
        static_cast<float>(rng.uniform(0.2 * c.room[1] + 0.5 * static_cast<double>(width),
                                       0.8 * c.room[1] - 0.5 * static_cast<double>(width)));
    w.u0 = centre - width / 2;
    w.u1 = centre + width / 2;
    w.v0 = static_cast<float>(std::min(0.9, c.room[2] - 0.3 - height));
    w.v1 = w.v0 + static_cast<float>(height);
    w.radiance = static_cast<float>(c.window_ratio) * s.typical_radiance_;
    w.bar = 0.03F;
    w.texture = noise;
    s.emitters_.push_back(w);
  }
  if (c.lamp) {
    Emitter l;
    l.face = 5;
    l.u0 = lamp.pos[0] - 0.3F;
    l.u1 = lamp.pos[0] + 0.3F;
    l.v0 = lamp.pos[1] - 0.3F;
    l.v1 = lamp.pos[1] + 0.3F;
    l.radiance = 30.0F * s.typical_radiance_;
    l.texture = noise;
    s.emitters_.push_back(l);
  }
  return s;
}

float Scene::shade(const Hit& hit, const float o[3], const float d[3], float footprint_m,
                   int* region) const {
  if (region != nullptr) {
    *region = 4 * hit.surface;
  }
  const Material& m = materials_[static_cast<std::size_t>(hit.surface)];
  const MipTexture& tex = textures_[static_cast<std::size_t>(m.texture)];
  const float lod = fastLog2(std::max(footprint_m * m.inv_texel, 1e-6F));
  if (hit.surface < 6) {
    for (const Emitter& e : emitters_) {
      if (e.face == hit.surface && hit.u >= e.u0 && hit.u < e.u1 && hit.v >= e.v0 && hit.v < e.v1) {
        const float du = std::abs(hit.u - 0.5F * (e.u0 + e.u1));
        const float dv = std::abs(hit.v - 0.5F * (e.v0 + e.v1));
        if (region != nullptr) {
          *region = 4 * hit.surface + (du >= e.bar && dv >= e.bar ? 1 : 2);
        }
        if (du >= e.bar && dv >= e.bar) {
          const MipTexture& et = textures_[static_cast<std::size_t>(e.texture)];
          const float k = m.inv_texel * 0.25F;  // large, soft cloud features
          return e.radiance * (0.6F + 0.8F * et.sample(hit.u * k, hit.v * k, lod - 2.0F));
        }
        break;  // a window bar: ordinary lit wall material below
      }
    }
  }
  const float albedo =
      std::max(0.02F, m.bias + m.gain * tex.sample((hit.u + m.u_offset) * m.inv_texel,
                                                   (hit.v + m.v_offset) * m.inv_texel, lod));
  // Normal: room faces point inwards, box faces outwards.
  float n[3] = {0, 0, 0};
  const bool max_side = (hit.surface % 2) == 1;
  n[hit.axis] = (hit.surface < 6) == max_side ? -1.0F : 1.0F;
  const float p[3] = {o[0] + hit.t * d[0], o[1] + hit.t * d[1], o[2] + hit.t * d[2]};
  float irradiance = ambient_;
  for (const PointLight& l : lights_) {
    const float lx = l.pos[0] - p[0];
    const float ly = l.pos[1] - p[1];
    const float lz = l.pos[2] - p[2];
    const float d2 = lx * lx + ly * ly + lz * lz;
    const float cosine = (n[0] * lx + n[1] * ly + n[2] * lz);
    if (cosine > 0.0F) {
      irradiance += l.intensity * cosine / (d2 * std::sqrt(d2));
    }
  }
  return albedo * irradiance;
}

void Scene::removeBoxesNear(const std::vector<std::array<float, 3>>& points, float clearance) {
  std::vector<Box> kept;
  std::vector<Material> mats(materials_.begin(), materials_.begin() + 6);
  for (std::size_t b = 0; b < boxes_.size(); ++b) {
    bool near = false;
    for (const auto& p : points) {
      near = near || distanceToBox(boxes_[b], p) < clearance;
    }
    if (!near) {
      kept.push_back(boxes_[b]);
      for (std::size_t f = 0; f < 6; ++f) {
        mats.push_back(materials_[6 + 6 * b + f]);
      }
    }
  }
  boxes_ = std::move(kept);
  materials_ = std::move(mats);
  box_bits_ = boxes_.size() >= 64 ? ~0ULL : ((1ULL << boxes_.size()) - 1);
}

nlohmann::json Scene::describe() const {
  nlohmann::json j;
  j["room"] = boxJson(room_);
  j["boxes"] = nlohmann::json::array();
  for (const Box& b : boxes_) {
    j["boxes"].push_back(boxJson(b));
  }
  j["textures"] = nlohmann::json::array();
  for (TextureKind k : texture_kinds_) {
    j["textures"].push_back(std::string(textureKindName(k)));
  }
  j["surfaces"] = nlohmann::json::array();
  for (const Material& m : materials_) {
    j["surfaces"].push_back({{"texture", std::string(textureKindName(
                                             texture_kinds_[static_cast<std::size_t>(m.texture)]))},
                             {"offset_m", {m.u_offset, m.v_offset}},
                             {"gain", m.gain},
                             {"bias", m.bias}});
  }
  j["emitters"] = nlohmann::json::array();
  for (const Emitter& e : emitters_) {
    j["emitters"].push_back({{"face", e.face},
                             {"u", {e.u0, e.u1}},
                             {"v", {e.v0, e.v1}},
                             {"radiance", e.radiance},
                             {"bar_half_width_m", e.bar}});
  }
  j["lights"] = nlohmann::json::array();
  for (const PointLight& l : lights_) {
    j["lights"].push_back(
        {{"position", {l.pos[0], l.pos[1], l.pos[2]}}, {"intensity", l.intensity}});
  }
  j["ambient"] = ambient_;
  j["typical_radiance"] = typical_radiance_;
  j["seed"] = seed_;
  return j;
}

}  // namespace lumaslam::sim
