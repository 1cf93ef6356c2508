#include "photometric/hdr_consistency.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>

#include <fmt/format.h>

namespace lumaslam::photometric {
namespace {

// SplitMix64: enough for picking pixel positions reproducibly.
std::uint64_t nextRandom(std::uint64_t& state) {
  std::uint64_t z = (state += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30U)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27U)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31U);
}

Result<void> checkStack(std::span<const ImageView<const std::uint8_t>> images,
                        std::span<const double> exposures) {
  if (images.size() < 2 || images.size() != exposures.size()) {
    return usageError(fmt::format("exposure stack: {} images and {} exposures (need >= 2, equal)",
                                  images.size(), exposures.size()));
  }
  for (std::size_t i = 0; i < images.size(); ++i) {
    if (images[i].empty() || images[i].width() != images[0].width() ||
        images[i].height() != images[0].height()) {
      return usageError(fmt::format("exposure stack: image {} is empty or of another size", i));
    }
    if (!(std::isfinite(exposures[i]) && exposures[i] > 0.0)) {
      return usageError(fmt::format("exposure stack: exposure {} is not positive", i));
    }
  }
  return ok();
}

// Pixel positions (x, y) drawn uniformly.
void drawPixel(std::uint64_t& state, int width, int height, int& x, int& y) {
  x = static_cast<int>((nextRandom(state) >> 33U) % static_cast<std::uint64_t>(width));
  y = static_cast<int>((nextRandom(state) >> 33U) % static_cast<std::uint64_t>(height));
}

}  // namespace

Result<std::vector<StackEntry>> parseImageList(const std::string& text, const std::string& name) {
  std::vector<StackEntry> out;
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') {
      continue;
    }
    std::istringstream ls(line);
    StackEntry e;
    std::string exposure;
    if (!(ls >> e.file >> exposure)) {
      return inputError(fmt::format("{}:{}: expected '<file> <exposure>'", name, line_no));
    }
    char* end = nullptr;
    e.exposure = std::strtod(exposure.c_str(), &end);
    if (end == exposure.c_str() || *end != '\0' || !(e.exposure > 0.0) ||
        !std::isfinite(e.exposure)) {
      return inputError(
          fmt::format("{}:{}: '{}' is not a positive exposure time", name, line_no, exposure));
    }
    out.push_back(std::move(e));
  }
  if (out.size() < 2) {
    return inputError(
        fmt::format("{}: {} images listed, a stack needs at least 2", name, out.size()));
  }
  return out;
}

Result<StackSamples> sampleExposureStack(std::span<const ImageView<const std::uint8_t>> images,
                                         std::span<const double> exposures,
                                         const StackSamplingOptions& options) {
  if (auto checked = checkStack(images, exposures); !checked) {
    return tl::unexpected(checked.error());
  }
  std::vector<std::size_t> order(images.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(),
            [&](std::size_t a, std::size_t b) { return exposures[a] < exposures[b]; });
  const int w = images[0].width();
  const int h = images[0].height();
  std::vector<int> xs(options.pixels);
  std::vector<int> ys(options.pixels);
  std::uint64_t state = options.seed;
  for (std::size_t p = 0; p < options.pixels; ++p) {
    drawPixel(state, w, h, xs[p], ys[p]);
  }
  StackSamples out;
  // Pairs first (so that the vector never reallocates under the spans), then the sets.
  struct Range {
    std::size_t begin;
    std::size_t end;
    std::size_t i;
    std::size_t j;
  };
  std::vector<Range> ranges;
  const auto lo = static_cast<std::uint8_t>(std::clamp(options.black_level, 0, 255));
  const auto hi = static_cast<std::uint8_t>(std::clamp(options.saturation_level, 0, 255));
  for (int step = 1; step <= std::max(options.max_step, 1); ++step) {
    for (std::size_t a = 0; a + static_cast<std::size_t>(step) < order.size(); ++a) {
      const std::size_t i = order[a];
      const std::size_t j = order[a + static_cast<std::size_t>(step)];
      const std::size_t begin = out.pairs.size();
      for (std::size_t p = 0; p < options.pixels; ++p) {
        const std::uint8_t m1 = images[i](xs[p], ys[p]);
        const std::uint8_t m2 = images[j](xs[p], ys[p]);
        if (m1 <= lo || m1 >= hi || m2 <= lo || m2 >= hi) {
          continue;
        }
        out.pairs.push_back({static_cast<float>(m1), static_cast<float>(m2), 0.0F, 0.0F});
      }
      ranges.push_back({begin, out.pairs.size(), i, j});
    }
  }
  for (const Range& r : ranges) {
    PairSet set;
    set.frame1 = r.i;
    set.frame2 = r.j;
    set.k = exposures[r.i] / exposures[r.j];
    set.pairs = std::span<const PixelPair>(out.pairs.data() + r.begin, r.end - r.begin);
    out.sets.push_back(set);
  }
  return out;
}

Result<ExposureRun> consistentExposureRun(std::span<const ImageView<const std::uint8_t>> images,
                                          std::span<const double> exposures,
                                          const StackSamplingOptions& sampling,
                                          const ResponseEstimationOptions& response) {
  StackSamplingOptions adjacent = sampling;
  adjacent.max_step = 1;
  auto samples = sampleExposureStack(images, exposures, adjacent);
  if (!samples) {
    return tl::unexpected(samples.error());
  }
  // With max_step 1 the sets are the adjacent pairs in exposure order, in that order, each
  // naming its two images (frame1 the shorter exposure): the order is read off them.
  ExposureRun run;
  run.order.push_back(static_cast<std::size_t>(samples->sets.front().frame1));
  for (const PairSet& set : samples->sets) {
    run.order.push_back(static_cast<std::size_t>(set.frame2));
  }
  std::size_t best_begin = 0;
  std::size_t best_len = 1;  // in images
  std::size_t begin = 0;
  for (std::size_t s = 0; s < samples->sets.size(); ++s) {
    const PairSet& set = samples->sets[s];
    run.step_scores.push_back(orderAgreement(set, response).score());
    run.step_passes.push_back(usableResponseSet(set, response));
    if (!run.step_passes.back()) {
      begin = s + 1;
    } else if (s + 2 - begin > best_len) {
      best_begin = begin;
      best_len = s + 2 - begin;
    }
  }
  run.images.assign(run.order.begin() + static_cast<std::ptrdiff_t>(best_begin),
                    run.order.begin() + static_cast<std::ptrdiff_t>(best_begin + best_len));
  return run;
}

namespace {

// log of the irradiance ratio image b shows over image a under `response`: the median over the
// sampled pixels unclipped in both (NaN when fewer than 30: no evidence, the step is kept).
double shownLogRatio(const ImageView<const std::uint8_t>& a, const ImageView<const std::uint8_t>& b,
                     const Response& response, const StackSamplingOptions& o,
                     std::vector<double>& scratch) {
  scratch.clear();
  std::uint64_t state = o.seed;
  const auto& g = response.inverseTable();
  for (std::size_t p = 0; p < o.pixels; ++p) {
    int x = 0;
    int y = 0;
    drawPixel(state, a.width(), a.height(), x, y);
    const int m1 = a(x, y);
    const int m2 = b(x, y);
    if (m1 <= o.black_level || m1 >= o.saturation_level || m2 <= o.black_level ||
        m2 >= o.saturation_level) {
      continue;
    }
    const auto g1 = static_cast<double>(g[static_cast<std::size_t>(m1)]);
    const auto g2 = static_cast<double>(g[static_cast<std::size_t>(m2)]);
    if (g1 > 0.0 && g2 > 0.0) {
      scratch.push_back(std::log(g2 / g1));
    }
  }
  if (scratch.size() < 30) {
    return std::numeric_limits<double>::quiet_NaN();
  }
  const auto mid = scratch.begin() + static_cast<std::ptrdiff_t>(scratch.size() / 2);
  std::nth_element(scratch.begin(), mid, scratch.end());
  return *mid;
}

}  // namespace

Result<StackFit> fitExposureStack(std::span<const ImageView<const std::uint8_t>> images,
                                  std::span<const double> exposures, const EmorModel& model,
                                  const StackFitOptions& options) {
  auto run = consistentExposureRun(images, exposures, options.sampling, options.response);
  if (!run) {
    return tl::unexpected(run.error());
  }
  StackFit out;
  out.run = std::move(*run);
  out.images = out.run.images;
  std::vector<double> scratch;
  for (;;) {
    if (out.images.size() < std::max<std::size_t>(options.min_images, 2)) {
      return inputError(fmt::format(
          "exposure stack: only {} consistently exposed images (need {}): the listed exposures "
          "do not match the pictures",
          out.images.size(), options.min_images));
    }
    std::vector<ImageView<const std::uint8_t>> views;
    std::vector<double> e;
    for (const std::size_t i : out.images) {
      views.push_back(images[i]);
      e.push_back(exposures[i]);
    }
    auto samples = sampleExposureStack(views, e, options.sampling);
    if (!samples) {
      return tl::unexpected(samples.error());
    }
    auto fit = estimateForwardEmorResponse(samples->sets, model, options.response);
    if (!fit) {
      return tl::unexpected(fit.error());
    }
    out.fit = std::move(*fit);
    out.step_log_errors.clear();
    std::size_t worst = 0;
    double worst_abs = 0.0;
    for (std::size_t s = 0; s + 1 < views.size(); ++s) {
      const double shown =
          shownLogRatio(views[s], views[s + 1], out.fit.response, options.sampling, scratch);
      const double err = std::isfinite(shown) ? shown - std::log(e[s + 1] / e[s]) : 0.0;
      out.step_log_errors.push_back(err);
      if (std::abs(err) > worst_abs) {
        worst_abs = std::abs(err);
        worst = s;
      }
    }
    if (worst_abs <= options.max_step_log_error) {
      return out;
    }
    // Cut between images worst and worst + 1; keep the longer side (the lower on a tie).
    const auto cut = static_cast<std::ptrdiff_t>(worst + 1);
    if (worst + 1 >= out.images.size() - (worst + 1)) {
      out.images.erase(out.images.begin() + cut, out.images.end());
    } else {
      out.images.erase(out.images.begin(), out.images.begin() + cut);
    }
    ++out.cuts;
  }
}

Result<ConsistencyScore> responseConsistency(std::span<const ImageView<const std::uint8_t>> images,
                                             std::span<const double> exposures,
                                             const Response& response,
                                             const ConsistencyOptions& options) {
  if (auto checked = checkStack(images, exposures); !checked) {
    return tl::unexpected(checked.error());
  }
  const int w = images[0].width();
  const int h = images[0].height();
  std::uint64_t state = options.seed;
  std::vector<double> x(images.size());
  double sum_sq = 0.0;
  std::size_t dof = 0;
  ConsistencyScore score;
  for (std::size_t p = 0; p < options.pixels; ++p) {
    int px = 0;
    int py = 0;
    drawPixel(state, w, h, px, py);
    std::size_t n = 0;
    for (std::size_t i = 0; i < images.size(); ++i) {
      const int m = images[i](px, py);
      if (m <= options.black_level || m >= options.saturation_level) {
        continue;
      }
      const auto g = static_cast<double>(response.inverseTable()[static_cast<std::size_t>(m)]);
      if (!(g > 0.0)) {
        continue;
      }
      x[n++] = std::log(g / exposures[i]);
    }
    if (n < 2) {
      continue;
    }
    double mean = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      mean += x[i];
    }
    mean /= static_cast<double>(n);
    for (std::size_t i = 0; i < n; ++i) {
      sum_sq += (x[i] - mean) * (x[i] - mean);
    }
    dof += n - 1;
    ++score.pixels_used;
    score.samples_used += n;
  }
  if (dof == 0) {
    return inputError("exposure stack: no pixel is unclipped in two or more exposures");
  }
  score.rms_log = std::sqrt(sum_sq / static_cast<double>(dof));
  return score;
}

}  // namespace lumaslam::photometric
