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
#include "photometric/response_estimation.h"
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

// Real stacks can hold images whose exposure did not take effect (desktop, street and
// living_room1 in ../shared/data/hdr: 3-4 consecutive images of the same brightness, listed
// 2x apart, the camera at a shutter or auto-ISO limit). No response makes such labels
// consistent, and a fit on them is pulled towards g(M) = k g(M). This finds, in exposure
// order, the longest run of images whose every adjacent pair passes the estimator's sign test
// (orderAgreement / usableResponseSet with `response`'s thresholds, on the same sampled pixels
// as sampleExposureStack with max_step 1): each image of the run is brighter than the last.
struct ExposureRun {
  std::vector<std::size_t> order;   // the whole stack's indices, by increasing exposure
  std::vector<double> step_scores;  // score() of each adjacent pair of `order`
  std::vector<bool> step_passes;    // the sign test's verdict on each of them
  std::vector<std::size_t> images;  // the run: indices into the input, increasing exposure
};
Result<ExposureRun> consistentExposureRun(std::span<const ImageView<const std::uint8_t>> images,
                                          std::span<const double> exposures,
                                          const StackSamplingOptions& sampling = {},
                                          const ResponseEstimationOptions& response = {});

// The sign test cannot see an exposure that changed, but not by the listed factor (the image
// next to such a plateau). fitExposureStack closes that gap with the fitted response: for each
// adjacent step of the run, the ratio the images show, exp(median of log(g(M_j) / g(M_i))) over
// the sampled pixels unclipped in both, is compared with the listed e_j / e_i; while a step is
// off by more than max_step_log_error, the run is cut at the worst step (the longer side kept)
// and the response refitted (forward EMoR, the calibrator's default).
struct StackFitOptions {
  StackSamplingOptions sampling;
  ResponseEstimationOptions response;
  double max_step_log_error = 0.15;  // |log(shown / listed)|, ~16 %
  std::size_t min_images = 3;        // a shorter run is an error
};
struct StackFit {
  ExposureRun run;                      // after the sign test (run.images: before any cut)
  std::vector<std::size_t> images;      // the images the response was finally fitted on
  std::vector<double> step_log_errors;  // log(shown / listed) of each adjacent step of `images`
  std::size_t cuts = 0;                 // steps cut for their ratio
  ResponseFit fit;
};
Result<StackFit> fitExposureStack(std::span<const ImageView<const std::uint8_t>> images,
                                  std::span<const double> exposures, const EmorModel& model,
                                  const StackFitOptions& options = {});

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
