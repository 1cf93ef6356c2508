#include "photometric/response.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include <fmt/format.h>

namespace lumaslam::photometric {
namespace {

// g at the 256 integer pixel values from a monotone sampled forward curve (xs -> ys, ys in
// [0, 255], both increasing): the exact inverse of its piecewise-linear interpolation.
std::array<double, 256> invertSampled(const std::vector<double>& xs,
                                      const std::vector<double>& ys) {
  std::array<double, 256> g{};
  std::size_t j = 0;
  for (int m = 0; m < 256; ++m) {
    const double y = m;
    while (j + 2 < ys.size() && ys[j + 1] < y) {
      ++j;
    }
    const double y0 = ys[j];
    const double y1 = ys[j + 1];
    const double w = y1 > y0 ? std::clamp((y - y0) / (y1 - y0), 0.0, 1.0) : 0.0;
    g[static_cast<std::size_t>(m)] = xs[j] + w * (xs[j + 1] - xs[j]);
  }
  return g;
}

}  // namespace

namespace {

// The three sections of an EMoR-style file: samples, mean curve and basis functions.
struct BasisSections {
  std::vector<double> samples;
  std::vector<double> mean;
  std::vector<std::vector<double>> basis;
};

// Parses "KEY =" sections of whitespace-separated numbers: sample_key, mean_key, and any
// number of basis_prefix + "n)" sections, all of the same length.
Result<BasisSections> parseBasisFile(const std::string& text, const std::string& name,
                                     const std::string& sample_key, const std::string& mean_key,
                                     const std::string& basis_prefix) {
  BasisSections out;
  std::vector<double>* current = nullptr;
  std::istringstream in(text);
  std::string token;
  int line_count = 0;
  std::string line;
  while (std::getline(in, line)) {
    ++line_count;
    const auto eq = line.find('=');
    if (eq != std::string::npos) {
      const std::string key = line.substr(0, line.find_first_of(" =\t"));
      if (key == sample_key) {
        current = &out.samples;
      } else if (key == mean_key) {
        current = &out.mean;
      } else if (key.rfind(basis_prefix, 0) == 0) {
        out.basis.emplace_back();
        current = &out.basis.back();
      } else {
        return inputError(fmt::format("{}:{}: unknown section '{}'", name, line_count, key));
      }
      continue;
    }
    if (current == nullptr) {
      if (line.find_first_not_of(" \t\r") == std::string::npos) {
        continue;
      }
      return inputError(fmt::format("{}:{}: numbers before the first section", name, line_count));
    }
    std::istringstream ls(line);
    while (ls >> token) {
      char* end = nullptr;
      const double v = std::strtod(token.c_str(), &end);
      if (end == token.c_str() || *end != '\0' || !std::isfinite(v)) {
        return inputError(fmt::format("{}:{}: '{}' is not a number", name, line_count, token));
      }
      current->push_back(v);
    }
  }
  const std::size_t n = out.samples.size();
  if (n < 16) {
    return inputError(fmt::format("{}: no '{} =' section with samples", name, sample_key));
  }
  if (out.mean.size() != n) {
    return inputError(fmt::format("{}: {} has {} samples, {} has {}", name, mean_key,
                                  out.mean.size(), sample_key, n));
  }
  for (std::size_t k = 0; k < out.basis.size(); ++k) {
    if (out.basis[k].size() != n) {
      return inputError(fmt::format("{}: {}{}) has {} samples, {} has {}", name, basis_prefix,
                                    k + 1, out.basis[k].size(), sample_key, n));
    }
  }
  return out;
}

Result<std::string> readText(const std::string& path, const char* what) {
  std::ifstream f(path, std::ios::binary);
  if (!f) {
    return inputError(fmt::format("{}: cannot open the {}", path, what));
  }
  std::ostringstream ss;
  ss << f.rdbuf();
  return std::move(ss).str();
}

}  // namespace

Result<EmorModel> parseEmor(const std::string& text, const std::string& name) {
  auto sections = parseBasisFile(text, name, "E", "f0", "h(");
  if (!sections) {
    return tl::unexpected(sections.error());
  }
  return EmorModel{std::move(sections->samples), std::move(sections->mean),
                   std::move(sections->basis)};
}

Result<EmorModel> readEmor(const std::string& path) {
  auto text = readText(path, "EMoR model");
  if (!text) {
    return tl::unexpected(text.error());
  }
  return parseEmor(*text, path);
}

Result<InvEmorModel> parseInvEmor(const std::string& text, const std::string& name) {
  auto sections = parseBasisFile(text, name, "B", "g0", "hinv(");
  if (!sections) {
    return tl::unexpected(sections.error());
  }
  return InvEmorModel{std::move(sections->samples), std::move(sections->mean),
                      std::move(sections->basis)};
}

Result<InvEmorModel> readInvEmor(const std::string& path) {
  auto text = readText(path, "inverse EMoR model");
  if (!text) {
    return tl::unexpected(text.error());
  }
  return parseInvEmor(*text, path);
}

Response::Response() {
  std::array<double, 256> g{};
  for (int m = 0; m < 256; ++m) {
    g[static_cast<std::size_t>(m)] = m / 255.0;
  }
  *this = Response(g);
}

Response::Response(const std::array<double, 256>& g_normalised) : segment_(kSegmentBins) {
  for (std::size_t m = 0; m < 256; ++m) {
    g_[m] = static_cast<float>(g_normalised[m]);
  }
  std::size_t m = 0;
  for (int i = 0; i < kSegmentBins; ++i) {
    const float e = static_cast<float>(i) / static_cast<float>(kSegmentBins - 1);
    while (m < 254 && g_[m + 1] <= e) {
      ++m;
    }
    segment_[static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(m);
  }
}

Result<Response> Response::fromInverse(std::span<const float> g, const std::string& name) {
  if (g.size() != 256) {
    return inputError(fmt::format("{}: {} values, an inverse response needs 256", name, g.size()));
  }
  for (std::size_t m = 0; m < 256; ++m) {
    if (!std::isfinite(g[m])) {
      return inputError(fmt::format("{}: value {} is not finite", name, m));
    }
    if (m > 0 && !(g[m] > g[m - 1])) {
      return inputError(fmt::format("{}: not strictly increasing at value {} ({} after {})", name,
                                    m, g[m], g[m - 1]));
    }
  }
  std::array<double, 256> n{};
  const double lo = g[0];
  const double range = static_cast<double>(g[255]) - lo;
  for (std::size_t m = 0; m < 256; ++m) {
    n[m] = (static_cast<double>(g[m]) - lo) / range;
  }
  n[0] = 0.0;
  n[255] = 1.0;
  return Response(n);
}

Result<Response> Response::fromEmor(const EmorModel& model, std::span<const double> coeffs) {
  if (coeffs.size() > model.h.size()) {
    return usageError(fmt::format("EMoR: {} coefficients but the model has {} basis functions",
                                  coeffs.size(), model.h.size()));
  }
  const std::size_t n = model.e.size();
  std::vector<double> f(n);
  for (std::size_t i = 0; i < n; ++i) {
    double v = model.f0[i];
    for (std::size_t k = 0; k < coeffs.size(); ++k) {
      v += coeffs[k] * model.h[k][i];
    }
    f[i] = v * 255.0;
  }
  if (std::abs(f.front()) > 1e-6 || std::abs(f.back() - 255.0) > 1e-6) {
    return usageError(fmt::format("EMoR: curve does not run from 0 to 1 (f(0) = {}, f(1) = {})",
                                  f.front() / 255.0, f.back() / 255.0));
  }
  for (std::size_t i = 1; i < n; ++i) {
    if (!(f[i] > f[i - 1])) {
      return usageError(fmt::format("EMoR: curve not strictly increasing at E = {}", model.e[i]));
    }
  }
  auto g = invertSampled(model.e, f);
  // g must be strictly increasing at the integers: one 8-bit step must be resolvable.
  for (std::size_t m = 1; m < 256; ++m) {
    if (!(g[m] > g[m - 1])) {
      return usageError(fmt::format("EMoR: inverse flat at pixel value {}", m));
    }
  }
  g[0] = 0.0;
  g[255] = 1.0;
  return Response(g);
}

Response Response::builtin(double gamma, double shoulder) {
  // Forward curve on a fine grid, then its exact inverse at the integers.
  constexpr int kN = 4096;
  std::vector<double> xs(kN);
  std::vector<double> ys(kN);
  const double a = shoulder;
  for (int i = 0; i < kN; ++i) {
    const double e = static_cast<double>(i) / (kN - 1);
    const double p = std::pow(e, 1.0 / gamma);
    xs[static_cast<std::size_t>(i)] = e;
    ys[static_cast<std::size_t>(i)] = 255.0 * (1.0 + a) * p / (p + a);
  }
  auto g = invertSampled(xs, ys);
  g[0] = 0.0;
  g[255] = 1.0;
  return Response(g);
}

float Response::inverse(float m) const {
  const float x = std::clamp(m, 0.0F, 255.0F);
  const int i = std::min(static_cast<int>(x), 254);
  const float w = x - static_cast<float>(i);
  return g_[static_cast<std::size_t>(i)] +
         w * (g_[static_cast<std::size_t>(i) + 1] - g_[static_cast<std::size_t>(i)]);
}

std::array<float, 256> Response::pcalib() const {
  std::array<float, 256> out{};
  for (std::size_t m = 0; m < 256; ++m) {
    out[m] = g_[m] * 255.0F;
  }
  return out;
}

}  // namespace lumaslam::photometric
