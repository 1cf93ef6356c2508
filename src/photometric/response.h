#pragma once
// Camera response models (DESIGN.md §4): the response f maps normalised sensor irradiance
// E in [0, 1] (radiance x vignette x exposure x gain, saturating at 1) to a pixel value in
// [0, 255]; the inverse response g = f^-1 is what DSO's pcalib.txt stores.
//
// The canonical representation is g sampled at the 256 integer pixel values, strictly
// increasing, normalised to g(0) = 0 and g(255) = 1; between integers g is linear and f is its
// exact inverse. Rendering (forward), calibration (inverse) and the files therefore agree
// exactly: inverting a rendered, quantised pixel with the written pcalib.txt recovers E to
// within half a step of g.
//
// Sources of curves: a pcalib.txt-style table (e.g. a real camera's), the EMoR basis of
// Grossberg & Nayar (emor.txt: f = f0 + sum c_n h_n on 1024 samples of E), or a built-in
// analytic curve for machines without data files.
//
// Thread-safety: immutable after construction; const methods may be called concurrently.

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "core/error.h"

namespace lumaslam::photometric {

// The EMoR model: E (irradiance samples), f0 (mean response) and the principal components h_n.
struct EmorModel {
  std::vector<double> e;               // 1024 samples in [0, 1]
  std::vector<double> f0;              // mean response at e
  std::vector<std::vector<double>> h;  // basis functions at e (25 in the original file)
};

// Reads Grossberg & Nayar's emor.txt ("E =", "f0 =", "h(1)=" ... sections of numbers).
Result<EmorModel> parseEmor(const std::string& text, const std::string& name);
Result<EmorModel> readEmor(const std::string& path);

// The inverse EMoR model (invemor.txt): g = g0 + sum c_n hinv_n sampled at B, the normalised
// pixel values (1024 samples in [0, 1]). What the calibration fits: it is linear in c and
// g(M1) = k g(M2) is linear in g.
struct InvEmorModel {
  std::vector<double> b;                  // 1024 samples of M / 255 in [0, 1]
  std::vector<double> g0;                 // mean inverse response at b
  std::vector<std::vector<double>> hinv;  // basis functions at b (25 in the original file)
};

// Reads invemor.txt ("B =", "g0 =", "hinv(1)=" ... sections); same parser as parseEmor.
Result<InvEmorModel> parseInvEmor(const std::string& text, const std::string& name);
Result<InvEmorModel> readInvEmor(const std::string& path);

class Response {
 public:
  // Identity (linear camera).
  Response();

  // From g(M), M = 0..255, in any units (pcalib.txt); must be strictly increasing and finite.
  static Result<Response> fromInverse(std::span<const float> g, const std::string& name);
  // f = f0 + sum_n coeffs[n] * h_n; coeffs.size() <= model.h.size(). Fails when the result is
  // not strictly increasing from f(0) = 0 to f(1) = 1 within the 8-bit range.
  static Result<Response> fromEmor(const EmorModel& model, std::span<const double> coeffs);
  // Built-in fallback: a filmic curve, f(E) = (1 + a) E^(1/gamma) / (E^(1/gamma) + a), with a
  // toe; roughly what a consumer sensor's default tone curve does (mid-grey 0.18 -> 0.63).
  static Response builtin(double gamma = 2.2, double shoulder = 1.0);

  // Continuous pixel value in [0, 255] for normalised irradiance e (clamped to [0, 1]): the
  // exact inverse of the piecewise-linear g (a coarse table finds the segment).
  [[nodiscard]] float forward(float e) const {
    const float x = e <= 0.0F ? 0.0F : (e >= 1.0F ? 1.0F : e);
    auto m = static_cast<std::size_t>(
        segment_[static_cast<std::size_t>(x * static_cast<float>(kSegmentBins - 1))]);
    while (m < 254 && g_[m + 1] <= x) {
      ++m;
    }
    return static_cast<float>(m) + (x - g_[m]) / (g_[m + 1] - g_[m]);
  }
  // Normalised irradiance for a (possibly fractional) pixel value in [0, 255].
  [[nodiscard]] float inverse(float m) const;
  // g at the integer pixel values, normalised to [0, 1].
  [[nodiscard]] const std::array<float, 256>& inverseTable() const { return g_; }
  // pcalib.txt contents in DSO's convention (g scaled to 0..255).
  [[nodiscard]] std::array<float, 256> pcalib() const;

 private:
  static constexpr int kSegmentBins = 4096;
  explicit Response(const std::array<double, 256>& g_normalised);

  std::array<float, 256> g_{};
  // For E in bin i (E = i / (kSegmentBins - 1)): the g segment [m, m + 1] that contains it.
  std::vector<std::uint8_t> segment_;
};

}  // namespace lumaslam::photometric
