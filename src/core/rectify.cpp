#include "core/rectify.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <string>

namespace lumaslam {

namespace {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;

// A rectangle on the normalised image plane (x = X/Z, y = Y/Z).
struct PlaneRect {
  double x0;
  double x1;
  double y0;
  double y1;
};

// The pinhole that maps the rectangle's corners onto the centres of the corner pixels.
PinholeModel<double> pinholeForRect(const PlaneRect& r, int width, int height) {
  const double fx = (width - 1) / (r.x1 - r.x0);
  const double fy = (height - 1) / (r.y1 - r.y0);
  return {width, height, Eigen::Vector4d(fx, fy, -r.x0 * fx, -r.y0 * fy)};
}

// Normalised-plane point seen by input pixel (u, v), or nothing when the ray is not in front of
// the camera (fisheye beyond 90 degrees) or the model cannot unproject it.
std::optional<Vec2> planePoint(const Camera& cam, double u, double v) {
  Vec3 b;
  if (!cam.unproject(Vec2(u, v), &b) || !(b.z() > 1e-9)) {
    return std::nullopt;
  }
  return Vec2(b.x() / b.z(), b.y() / b.z());
}

// Whether every pixel on the border of `out` sees an input pixel.
bool borderIsValid(const Camera& in, const PinholeModel<double>& out) {
  const auto sees = [&](int u, int v) {
    const Vec3 p((u - out.cx()) / out.fx(), (v - out.cy()) / out.fy(), 1.0);
    Vec2 uv;
    return in.project(p, &uv) && in.isInImage(uv);
  };
  for (int u = 0; u < out.width(); ++u) {
    if (!sees(u, 0) || !sees(u, out.height() - 1)) {
      return false;
    }
  }
  for (int v = 0; v < out.height(); ++v) {
    if (!sees(0, v) || !sees(out.width() - 1, v)) {
      return false;
    }
  }
  return true;
}

Result<PlaneRect> fullRect(const Camera& cam) {
  PlaneRect r{std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(),
              std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()};
  const auto add = [&](int u, int v) -> bool {
    const auto m = planePoint(cam, u, v);
    if (!m) {
      return false;
    }
    r.x0 = std::min(r.x0, m->x());
    r.x1 = std::max(r.x1, m->x());
    r.y0 = std::min(r.y0, m->y());
    r.y1 = std::max(r.y1, m->y());
    return true;
  };
  // The image border encloses the image, so its bounding box on the plane contains every pixel.
  const int w = cam.width();
  const int h = cam.height();
  for (int u = 0; u < w; ++u) {
    for (const int v : {0, h - 1}) {
      if (!add(u, v)) {
        return inputError("rectify: Full mode impossible: input pixel (" + std::to_string(u) +
                          ", " + std::to_string(v) +
                          ") has no pinhole image (lens sees 90 degrees or more off-axis)");
      }
    }
  }
  for (int v = 0; v < h; ++v) {
    for (const int u : {0, w - 1}) {
      if (!add(u, v)) {
        return inputError("rectify: Full mode impossible: input pixel (" + std::to_string(u) +
                          ", " + std::to_string(v) +
                          ") has no pinhole image (lens sees 90 degrees or more off-axis)");
      }
    }
  }
  return r;
}

// Largest rectangle inside the undistorted image: bounded by the innermost point of each image
// edge (exact for radially symmetric barrel or pincushion distortion), then shrunk about its
// centre until the whole output border sees the input (for decentred or tangential distortion).
Result<PlaneRect> cropRect(const Camera& cam, int out_w, int out_h) {
  const double inf = std::numeric_limits<double>::infinity();
  PlaneRect r{-inf, inf, -inf, inf};
  const int w = cam.width();
  const int h = cam.height();
  for (int v = 0; v < h; ++v) {
    if (const auto m = planePoint(cam, 0, v)) {
      r.x0 = std::max(r.x0, m->x());
    }
    if (const auto m = planePoint(cam, w - 1, v)) {
      r.x1 = std::min(r.x1, m->x());
    }
  }
  for (int u = 0; u < w; ++u) {
    if (const auto m = planePoint(cam, u, 0)) {
      r.y0 = std::max(r.y0, m->y());
    }
    if (const auto m = planePoint(cam, u, h - 1)) {
      r.y1 = std::min(r.y1, m->y());
    }
  }
  if (!(r.x0 < r.x1 && r.y0 < r.y1) || !std::isfinite(r.x1 - r.x0) || !std::isfinite(r.y1 - r.y0)) {
    return inputError("rectify: Crop mode found no valid pinhole area for this camera");
  }
  constexpr int kMaxShrinks = 2000;
  constexpr double kShrink = 0.999;
  for (int i = 0; i < kMaxShrinks; ++i) {
    if (borderIsValid(cam, pinholeForRect(r, out_w, out_h))) {
      return r;
    }
    const double cx = 0.5 * (r.x0 + r.x1);
    const double cy = 0.5 * (r.y0 + r.y1);
    r = {cx + kShrink * (r.x0 - cx), cx + kShrink * (r.x1 - cx), cy + kShrink * (r.y0 - cy),
         cy + kShrink * (r.y1 - cy)};
  }
  return inputError("rectify: Crop mode could not fit a valid pinhole image");
}

}  // namespace

Result<PinholeModel<double>> computeRectifiedPinhole(
    const Camera& input, RectifyMode mode, int out_width, int out_height,
    const std::optional<std::array<double, 4>>& explicit_k) {
  const int w = out_width > 0 ? out_width : input.width();
  const int h = out_height > 0 ? out_height : input.height();
  if (w < 2 || h < 2 || input.width() < 2 || input.height() < 2) {
    return inputError("rectify: images must be at least 2x2, got input " +
                      std::to_string(input.width()) + "x" + std::to_string(input.height()) +
                      ", output " + std::to_string(w) + "x" + std::to_string(h));
  }
  switch (mode) {
    case RectifyMode::None: {
      // The input's intrinsics, rescaled when the output size differs (pixel-centre aware).
      const double sx = static_cast<double>(w) / input.width();
      const double sy = static_cast<double>(h) / input.height();
      return PinholeModel<double>(
          w, h,
          Eigen::Vector4d(input.fx() * sx, input.fy() * sy, (input.cx() + 0.5) * sx - 0.5,
                          (input.cy() + 0.5) * sy - 0.5));
    }
    case RectifyMode::Explicit: {
      if (!explicit_k) {
        return inputError("rectify: Explicit mode needs the output fx fy cx cy");
      }
      const auto& k = *explicit_k;
      if (!(k[0] > 0.0 && k[1] > 0.0 && std::isfinite(k[0]) && std::isfinite(k[1]) &&
            std::isfinite(k[2]) && std::isfinite(k[3]))) {
        return inputError("rectify: Explicit output needs finite fx, fy > 0");
      }
      return PinholeModel<double>(w, h, Eigen::Vector4d(k[0], k[1], k[2], k[3]));
    }
    case RectifyMode::Full: {
      const auto r = fullRect(input);
      if (!r) {
        return tl::unexpected(r.error());
      }
      return pinholeForRect(*r, w, h);
    }
    case RectifyMode::Crop: {
      const auto r = cropRect(input, w, h);
      if (!r) {
        return tl::unexpected(r.error());
      }
      return pinholeForRect(*r, w, h);
    }
  }
  return inputError("rectify: unknown mode");
}

Result<Rectifier> Rectifier::create(const CameraSpec& spec) {
  auto cam = makeCamera(spec);
  if (!cam) {
    return tl::unexpected(cam.error());
  }
  std::optional<std::array<double, 4>> k;
  if (spec.rectify == RectifyMode::Explicit) {
    if (spec.output_params.size() != 4) {
      return inputError("rectify: Explicit output needs 4 values (fx fy cx cy), got " +
                        std::to_string(spec.output_params.size()));
    }
    k = std::array<double, 4>{spec.output_params[0], spec.output_params[1], spec.output_params[2],
                              spec.output_params[3]};
  }
  return create(*cam, spec.rectify, spec.output_width, spec.output_height, k);
}

Result<Rectifier> Rectifier::create(const Camera& input, RectifyMode mode, int out_width,
                                    int out_height,
                                    const std::optional<std::array<double, 4>>& explicit_k) {
  auto out = computeRectifiedPinhole(input, mode, out_width, out_height, explicit_k);
  if (!out) {
    return tl::unexpected(out.error());
  }
  return Rectifier(input, *out);
}

Result<Rectifier> Rectifier::create(const Camera& input, const PinholeModel<double>& output) {
  if (output.width() < 2 || output.height() < 2 || input.width() < 2 || input.height() < 2) {
    return inputError("rectify: images must be at least 2x2");
  }
  return Rectifier(input, output);
}

Rectifier::Rectifier(const Camera& input, const PinholeModel<double>& output)
    : input_(input), output_(output) {
  const int w = output.width();
  const int h = output.height();
  map_x_.resize(w, h);
  map_y_.resize(w, h);
  valid_.resize(w, h);
  taps_.resize(static_cast<std::size_t>(w) * static_cast<std::size_t>(h));
  const int in_w = input.width();
  const int in_h = input.height();
  const double max_u = in_w - 1;
  const double max_v = in_h - 1;
  // Rays that land this close outside the image are pulled onto its edge: the identity map of
  // a Pinhole in None mode must keep its last row and column despite rounding.
  constexpr double kEdgeSlack = 1e-6;
  constexpr float kNan = std::numeric_limits<float>::quiet_NaN();
  input.visit([&](const auto& model) {
    for (int v = 0; v < h; ++v) {
      for (int u = 0; u < w; ++u) {
        const std::size_t i =
            static_cast<std::size_t>(v) * static_cast<std::size_t>(w) + static_cast<std::size_t>(u);
        const Vec3 p((u - output.cx()) / output.fx(), (v - output.cy()) / output.fy(), 1.0);
        Vec2 uv;
        bool ok = model.project(p, &uv) && uv.x() >= -kEdgeSlack && uv.y() >= -kEdgeSlack &&
                  uv.x() <= max_u + kEdgeSlack && uv.y() <= max_v + kEdgeSlack;
        if (ok) {
          uv.x() = std::clamp(uv.x(), 0.0, max_u);
          uv.y() = std::clamp(uv.y(), 0.0, max_v);
          // The bilinear 2x2 footprint must stay inside: at the last column use x0 = w-2, a = 1.
          const int x0 = std::min(static_cast<int>(uv.x()), in_w - 2);
          const int y0 = std::min(static_cast<int>(uv.y()), in_h - 2);
          taps_[i] = Tap{x0, y0, static_cast<float>(uv.x() - x0), static_cast<float>(uv.y() - y0)};
          map_x_(u, v) = static_cast<float>(uv.x());
          map_y_(u, v) = static_cast<float>(uv.y());
          valid_(u, v) = 1;
          ++valid_count_;
        } else {
          taps_[i] = Tap{-1, -1, 0.0F, 0.0F};
          map_x_(u, v) = kNan;
          map_y_(u, v) = kNan;
          valid_(u, v) = 0;
        }
      }
    }
  });
}

namespace {

template <typename Out>
Out invalidValue() {
  if constexpr (std::is_same_v<Out, float>) {
    return std::numeric_limits<float>::quiet_NaN();
  } else {
    return Out{0};
  }
}

template <typename Out>
Out fromFloat(float v) {
  if constexpr (std::is_same_v<Out, float>) {
    return v;
  } else {
    // Inputs are uint8, so v is in [0, 255]: adding 0.5 and truncating rounds half up without a
    // clamp or a libm call on the per-pixel path.
    return static_cast<Out>(v + 0.5F);  // NOLINT(bugprone-incorrect-roundings)
  }
}

}  // namespace

template <typename In, typename Out>
void Rectifier::remapImpl(ImageView<const In> in, ImageView<Out> out) const {
  assert(in.width() == input_.width() && in.height() == input_.height());
  assert(out.width() == output_.width() && out.height() == output_.height());
  const Tap* tap = taps_.data();
  const In* base = in.data();
  const std::ptrdiff_t stride = in.stride();
  const Out invalid = invalidValue<Out>();
  for (int y = 0; y < out.height(); ++y) {
    Out* o = out.row(y);
    for (int x = 0; x < out.width(); ++x, ++tap) {
      if (tap->x0 < 0) {
        o[x] = invalid;
        continue;
      }
      const In* r0 = base + static_cast<std::ptrdiff_t>(tap->y0) * stride + tap->x0;
      const In* r1 = r0 + stride;
      const float p00 = static_cast<float>(r0[0]);
      const float p01 = static_cast<float>(r0[1]);
      const float p10 = static_cast<float>(r1[0]);
      const float p11 = static_cast<float>(r1[1]);
      const float top = p00 + tap->ax * (p01 - p00);
      const float bottom = p10 + tap->ax * (p11 - p10);
      o[x] = fromFloat<Out>(top + tap->ay * (bottom - top));
    }
  }
}

void Rectifier::remap(ImageView<const std::uint8_t> in, ImageView<std::uint8_t> out) const {
  remapImpl<std::uint8_t, std::uint8_t>(in, out);
}
void Rectifier::remap(ImageView<const std::uint8_t> in, ImageView<float> out) const {
  remapImpl<std::uint8_t, float>(in, out);
}
void Rectifier::remap(ImageView<const float> in, ImageView<float> out) const {
  remapImpl<float, float>(in, out);
}

}  // namespace lumaslam
