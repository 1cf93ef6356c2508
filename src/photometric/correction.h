#pragma once
// The baked photometric correction (DESIGN.md §4): a 256-entry inverse-response LUT and a
// per-pixel inverse-vignette map at the working resolution, and the kernel that rectifies a raw
// 8-bit frame with them:
//
//   I'(x) = scale * g[M(x)] * invV(x)
//
// Representation (what the SLAM reads): float, in "grey levels of a linear camera": g is
// normalised to [0, 1] (response.h), so the LUT holds 255 * g[M] and I' stays in [0, 255] at
// the image centre (up to 255 / V_min at the corners). Exposure normalisation (the /e of the
// equation) is the per-frame `scale` = e_ref / e: it scales 256 LUT entries per frame instead of
// touching every pixel, and e_ref (the first frame's exposure) keeps values in that range.
//
// Why the map is stored and not the polynomial: one multiply per pixel instead of a radius and
// a polynomial, and the map may come from a file (vignette.png) that no polynomial describes.
// Why 16-bit fixed point (kInverseVignetteOne = 1.0, i.e. 4.12: 1/V up to 16, steps of 2.4e-4):
// the kernel is bound by memory traffic and the one table gather per pixel; a float map made it
// 1.5x slower (bench/photometric_bench.cpp) for a precision far below the input's 8-bit step.
// A vignette darker than 1/16 at some pixel is clamped there (reported by bake()).
//
// Clipped levels (saturated_from): a pixel at the sensor's clip level says only that its
// radiance is above what that level means at this exposure. Scaling it by e_ref / e like the
// others would make a bright window that stays clipped change its corrected brightness with
// every exposure change (darker when the exposure rises), which no scene does; these levels
// keep the value they have at the reference exposure instead (scale 1), so a clipped surface
// stays one constant brightness (times invV) from frame to frame. 256: no level is treated so.
//
// Thread-safety: CorrectionTables is a value; rectify() is reentrant (reads tables, writes out).

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/error.h"
#include "core/image.h"
#include "photometric/response.h"
#include "photometric/vignette.h"

namespace lumaslam::photometric {

// 1 / V = 1.0 in the 16-bit map.
inline constexpr float kInverseVignetteOne = 4096.0F;

struct CorrectionTables {
  std::array<float, 256> lut{};  // 255 * g[M]
  bool has_vignette = false;
  // kInverseVignetteOne / V(x) at the working resolution (when has_vignette).
  ImageU16 inverse_vignette;
  std::uint64_t version = 0;  // set by whoever publishes the tables; increases (stats, logs)
  std::uint32_t flags = 0;    // CorrectionFlag bits
  // Raw levels >= this are not exposure-scaled by rectify() (see above); 256: none. A property
  // of the camera, set once by the owner of the tables (the bake functions leave it alone).
  int saturated_from = 256;

  // Allocates the map (start-up); the bake functions below then never allocate.
  void reserve(int width, int height) { inverse_vignette.resize(width, height); }
};

enum CorrectionFlag : std::uint32_t {
  CorrectionIdentity = 1U << 0,   // uncorrected: linear LUT, no vignette
  CorrectionEstimate = 1U << 1,   // best estimate so far, not validated
  CorrectionValidated = 1U << 2,  // frozen after validation
  CorrectionFromFile = 1U << 3,   // given by files (--photometric file) or the state directory
};

// Identity LUT (g[M] = M / 255) and no vignette.
void bakeIdentity(CorrectionTables& out);
// LUT from the response and, when given, 1 / V at every pixel of the reserved map. Fails when
// the map was not reserved at width x height. Returns the number of pixels clamped (V < 1/16).
Result<std::size_t> bake(const Response& response, const VignetteModel* vignette, int width,
                         int height, CorrectionTables& out);
// LUT and map from tables (e.g. pcalib.txt and vignette.png read by io): g in any units,
// strictly increasing, normalised here; v: V(x) (max 1), or empty for none.
Result<std::size_t> bakeTables(const std::array<float, 256>& g, const ImageView<const float>& v,
                               CorrectionTables& out);
// dst = src without allocating: dst's map reserved at src's size (when src has a vignette).
void copyTables(const CorrectionTables& src, CorrectionTables& dst);
// How far corrected images move when calibration (g_a, v_a) is replaced by (g_b, v_b), beyond a
// common brightness scale (which the affine brightness absorbs): the RMS of log(g_b / g_a) over
// the levels 8..247 about its mean, and of log(v_a / v_b) over the image area about its mean,
// added in quadrature. g in any units (strictly positive there); a relative change, 0.01 ~ 1 %.
double correctionChange(const std::array<float, 256>& g_a, const VignetteModel& v_a,
                        const std::array<float, 256>& g_b, const VignetteModel& v_b);
// The map entry for 1 / V (clamped to the 16-bit range).
std::uint16_t inverseVignetteEntry(double v);

// out(x) = lut[in(x)] * scale * invV(x), with scale 1 for in(x) >= tables.saturated_from.
// Sizes must agree (checked by the caller); no
// allocation, no branches in the inner loop; portable C++ the compiler can unroll.
void rectify(const ImageView<const std::uint8_t>& in, const CorrectionTables& tables, float scale,
             const ImageView<float>& out);

}  // namespace lumaslam::photometric
