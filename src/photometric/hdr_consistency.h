#pragma once
// A real-data check of the response estimator on static exposure stacks (e.g. the HDR scenes in
// ../shared/data/hdr): pixels at the same position are correspondences with k = e_i / e_j and no
// vignette change, so the stack yields PairSets for estimateResponse; a response is then scored
// by how consistently it maps each pixel's values back to one irradiance:
//   per pixel, x_i = log(g(M_i) / e_i) over the exposures where M_i is neither black nor
//   saturated; the score is the RMS of x_i about its per-pixel mean (pooled over pixels).
// A perfect response gives the noise floor; a wrong one leaves an exposure-dependent bias.
//
// Thread-safety: pure functions.

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/image.h"
#include "photometric/response.h"
#include "photometric/samples.h"

namespace lumaslam::photometric {

struct StackEntry {
  std::string file;
  double exposure = 0.0;  // seconds
};

// image_list.txt: "# comment" lines, then "<file> <exposure seconds> [anything]" per line.
Result<std::vector<StackEntry>> parseImageList(const std::string& text, const std::string& name);

struct StackSamplingOptions {
  std::size_t pixels = 20000;  // random positions
  std::uint64_t seed = 1;
  int max_step = 2;     // pairs (i, i + s) for s = 1..max_step in exposure order
  int black_level = 3;  // a sample with either value outside (black, saturation) is skipped
  int saturation_level = 252;
};

// Owns the samples; sets[i].pairs points into pairs (stable while this object lives or moves).
struct StackSamples {
  std::vector<PixelPair> pairs;
  std::vector<PairSet> sets;
};

// images[i] was taken with exposures[i]; all the same size. Any order of exposures.
Result<StackSamples> sampleExposureStack(std::span<const ImageView<const std::uint8_t>> images,
                                         std::span<const double> exposures,
                                         const StackSamplingOptions& options = {});

struct ConsistencyOptions {
  std::size_t pixels = 20000;
  std::uint64_t seed = 2;  // other pixels than the fit's by default
  int black_level = 10;
  int saturation_level = 245;
};

struct ConsistencyScore {
  double rms_log = 0.0;  // RMS of log(g(M)/e) about the per-pixel mean
  std::size_t pixels_used = 0;
  std::size_t samples_used = 0;
};

Result<ConsistencyScore> responseConsistency(std::span<const ImageView<const std::uint8_t>> images,
                                             std::span<const double> exposures,
                                             const Response& response,
                                             const ConsistencyOptions& options = {});

}  // namespace lumaslam::photometric
