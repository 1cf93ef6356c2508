#pragma once
// Online sequential photometric calibration (OSPC, DESIGN.md §4; the paper's eqs. 1-3), the
// algorithm without threads: frames (raw 8-bit image, exposure, the tracker's feature tracks)
// go in one at a time; the calibrator keeps a bounded history, forms frame pairs from tracks the
// tracker kept across them, and sequentially estimates
//   1. the inverse response g from pairs with an exposure change and small radial motion
//      (g(M1) = k g(M2), the vignette cancels),
//   2. the vignette V(R) from pairs `vignette_gap` frames apart with radial motion, given g
//      (g(M1) / g(M2) = k V(R1) / V(R2)),
//   3. validates: re-predicts each new pair's exposure ratio with g and V (eq. 3) and compares it
//      with the metadata; a run of `validation.required_consecutive` pairs under the threshold
//      (`validation.allowed_misses` of them may be over it) freezes the calibration (the caller
//      bakes the LUT); afterwards every pair is still checked and a persistent failure re-opens
//      estimation (a changed lens or camera).
// A calibration loaded from a file (the service's state directory) starts in Rechecking: it is
// used at once and validated against the first pairs, and re-opened if it fails.
//
// Exposure metadata missing: pair ratios are estimated from the correspondences with the
// current model (robust mean of g(M1) V(R2) / (g(M2) V(R1)) near the centre) and the result is
// flagged weaker: without a measured ratio the response is only determined up to g -> g^gamma,
// and the initial model (`Response::builtin()`) fixes that gamma (see docs/CALIBRATION.md).
//
// Memory: everything is allocated by configure() from the config (history images, track
// arrays, sample stores); process() does not allocate except inside the estimators, which run
// every `estimate_every` frames until the calibration is frozen (the calibration thread is off
// the frame path; see docs/CALIBRATION.md for the measured figures).
//
// Thread-safety: thread-bound (the calibration thread, or the tracking thread in sync mode).

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/image.h"
#include "photometric/correspondences.h"
#include "photometric/detail/level_coverage.h"
#include "photometric/response.h"
#include "photometric/response_estimation.h"
#include "photometric/samples.h"
#include "photometric/validation.h"
#include "photometric/vignette.h"
#include "photometric/vignette_estimation.h"

namespace lumaslam::photometric {

// One feature track's position in a frame (from features::FeatureTracker).
struct TrackObservation {
  std::uint32_t track_id = 0;
  float x = 0.0F;
  float y = 0.0F;
  std::int32_t level = 0;  // pyramid level the feature was found at (its position accuracy)
};

// What the tracking side hands over per frame. Preallocated by reserve(); filled in place.
struct CalibrationFrame {
  std::uint64_t sequence = 0;
  double t_s = 0.0;
  double exposure_ms = 0.0;  // exposure x analogue gain; valid when exposure_known
  bool exposure_known = false;
  ImageU8 raw;
  std::vector<TrackObservation> tracks;  // capacity reserved, size = this frame's tracks

  void reserve(int width, int height, std::size_t max_tracks) {
    raw.resize(width, height);
    tracks.reserve(max_tracks);
  }
};

// The vignette pairs' exposure bound under lumaslam's calibration sweep (|ln k| <= 0.35, a
// factor 1.42): CalibratorConfig::vignette_max_log_ratio for photometric.vignette_max_ratio:
// auto, and what the probe and the closed-loop test use.
inline constexpr double kSweepVignetteMaxLogRatio = 0.35;

struct CalibratorConfig {
  int width = 0;
  int height = 0;
  std::size_t max_tracks = 1000;
  int history = 36;           // frames kept (images + tracks); > vignette_gap
  int vignette_gap = 30;      // frames between the two frames of a vignette pair (at most; the
                              // furthest frame down to gap / 3 that shares enough tracks)
  int response_max_gap = 8;   // a response pair's partner is searched this far back
  int estimate_every = 10;    // frames between re-estimations while not frozen
  int min_pair_matches = 20;  // tracks two frames must share to form a pair
  // Features found on coarser pyramid levels are located to a few level-0 pixels only; their
  // patches would compare different scene points. Only levels <= this are sampled.
  int max_feature_level = 7;
  std::size_t response_sets = 48;  // frame pairs kept for the response fit
  // Once full, a new response pair replaces the stored one whose levels the others cover best
  // (detail/level_coverage.h) rather than the oldest: what a scene showed of the bright end of
  // the curve is kept (docs/CALIBRATION.md, "Which pairs the response store keeps").
  bool response_store_by_coverage = true;
  // ... for the vignette fit: its samples are dark and its radial motion small, so it is noise-
  // bound; three times the response's (docs/CALIBRATION.md: 0.3-1.5 % instead of 0.3-2.3 %)
  std::size_t vignette_sets = 144;
  // A vignette pair's frames may differ in exposure by at most this |ln k| (0: any ratio).
  // For the calibration sweep of lumaslam's exposure control (docs/CALIBRATION.md): its pairs of
  // very different exposure made worse vignette samples (seed 3: 1.82 -> 0.76 % with 0.35 and a
  // stepped sweep). Not for a camera's own auto-exposure: there it cost the calibrate CLI test's
  // sequence 0.27 -> 1.17 %.
  double vignette_max_log_ratio = 0.0;
  // PixelPairs per stored pair; 0: room for every track's samples, max_tracks x
  // samplesPerMatch(correspondences).
  std::size_t pairs_per_set = 0;
  CorrespondenceOptions correspondences;
  ResponseEstimationOptions response;
  VignetteEstimationOptions vignette;
  ValidatorConfig validation;
  // Validation may freeze an estimate only once this many frame pairs were stored for each fit
  // (a run of good ratio predictions early in a sequence says little: measured on autoexp
  // seed 2, validation at frame 95 on 2 response pairs froze a vignette 4.4 % off).
  std::size_t min_sets_to_validate = 24;
  bool estimate_vignette = true;
  // While no response pair has been stored (no exposure change yet: a fixed exposure, or an
  // auto-exposure that barely moves), fit the vignette alone on the raw values (a linear
  // response, M1 / W(R1) = M2 / W(R2)) and publish that: a linear LUT and 1/W. At a fixed
  // exposure the response does not affect brightness constancy, the vignette does, and W is
  // the attenuation in the domain the tables then correct (exact when the response is a power
  // law, W = V^(1/gamma)). Measured on `const` (docs/DIRECT.md), the built-in prior response
  // in its place was worse than no correction. Such an estimate never validates (validation
  // needs response pairs) and the first response fit replaces it. Not used when exposure
  // ratios are chained estimates (no metadata): there the prior response fixes their scale.
  bool vignette_before_response = true;
  // Response model Emor: fit the forward EMoR model (emor.txt, see estimateForwardEmorResponse)
  // instead of the inverse basis given to configure(). Path "" = <shared data>/emor/emor.txt;
  // when it cannot be read the inverse fit is used.
  bool forward_emor = true;
  std::string forward_emor_path;
  // Alternations of response and vignette fits per estimate (each fit given the other's latest).
  int estimate_rounds = 2;
  // The per-frame exposure ratio (exposures.txt) from refined correspondences. Off: measured
  // on autoexp, the refined consecutive-frame ratios drift when chained (cause not found yet).
  bool refine_exposure_pairs = false;
  // The vignette pairs (and the validation pair, the same partner) refine a similarity instead
  // of a shift (CorrespondenceOptions::refine_similarity): ~1 s apart with large radial motion,
  // a feature is often magnified. The response pairs, a few frames apart, keep the shift.
  bool vignette_refine_similarity = true;
};

enum class CalibrationState {
  Estimating,  // collecting pairs and re-estimating; not validated
  Rechecking,  // a loaded calibration in use, being validated against the first pairs
  Validated,   // frozen (baked); every pair still checked in the background
};
const char* toString(CalibrationState s);

// The current model and where it came from.
struct CalibrationModel {
  Response response;
  VignetteModel vignette;
  ResponseModelKind model = ResponseModelKind::Quadratic;
  std::vector<double> coefficients;
  // The levels the response fit's samples covered (observedResponseLevels): outside them g is
  // the model's extrapolation. -1: unknown (nothing fitted, a vignette-only estimate, or loaded
  // from a file that does not say).
  int observed_min_level = -1;
  int observed_max_level = -1;
  // The radius the vignette fit's samples reached (VignetteFit::observed_radius); beyond it V
  // is extrapolated. < 0: unknown.
  double observed_radius = -1.0;
  // VignetteFit::terms: 3, or 2 when the samples stopped short of the corners (v3 = 0). 0: unknown.
  int vignette_terms = 0;
  bool has_estimate = false;  // false: nothing estimated or loaded yet (identity)
};

struct CalibratorStats {
  std::uint64_t frames = 0;
  std::uint64_t response_pairs = 0;  // frame pairs stored for the response fit
  // Of the pairs stored at the last response fit: dropped by its sign test (metadata that
  // contradicts the pictures; ResponseEstimationOptions::min_order_agreement).
  std::uint64_t response_pairs_order_rejected = 0;
  std::uint64_t vignette_pairs = 0;
  std::uint64_t validation_pairs = 0;
  std::uint64_t estimates = 0;                // successful (re-)estimations
  std::uint64_t estimate_failures = 0;        // estimator errors (too few samples, ...)
  std::uint64_t vignette_only_estimates = 0;  // of `estimates`: vignette_before_response ones
  std::uint64_t reopened = 0;                 // times a validated / loaded calibration failed
  std::int64_t validated_at_frame = -1;       // sequence number of the first validation
  std::uint64_t validated_frames_used = 0;    // frames seen when validated
  double last_validation_error = -1.0;        // |k^/k - 1| of the last checked pair
  double median_validation_error = -1.0;
  bool exposure_estimated = false;      // some pairs had no metadata: ratios were estimated
  CorrespondenceStats correspondences;  // summed over all pairs
  std::string last_error;               // last estimator error message
};

// What process() reports to the caller (the thread glue publishes tables on changes).
struct CalibratorUpdate {
  bool model_changed = false;  // a new estimate (publish it as the best estimate so far)
  bool validated = false;      // froze on this frame (bake and publish as validated)
  bool reopened = false;       // a persistent validation failure re-opened estimation
};

// Per-frame exposure record for exposures.txt: the ratio to the previous frame predicted from
// the correspondences with the model current at that frame.
struct ExposureRecord {
  std::uint64_t sequence = 0;
  double t_s = 0.0;
  double exposure_ms_metadata = 0.0;   // <= 0 when unknown
  double log_ratio_to_previous = 0.0;  // log(e_i / e_{i-1}) estimated; NaN when unavailable
};

class OnlineCalibrator {
 public:
  // basis: the inverse EMoR model for ResponseModelKind::Emor (else the quadratic is used).
  Result<void> configure(const CalibratorConfig& config, std::optional<InvEmorModel> basis);

  // Starts from a known calibration (Rechecking) instead of nothing (Estimating).
  void load(const CalibrationModel& model);

  // One frame. Uses the frame's contents during the call only (it copies what it keeps).
  CalibratorUpdate process(const CalibrationFrame& frame);

  [[nodiscard]] CalibrationState state() const { return state_; }
  [[nodiscard]] const CalibrationModel& model() const { return model_; }
  // The model is a vignette_before_response estimate (linear response, not estimated).
  [[nodiscard]] bool vignetteOnly() const { return vignette_only_; }
  [[nodiscard]] const CalibratorStats& stats() const { return stats_; }
  [[nodiscard]] const CalibratorConfig& config() const { return config_; }
  [[nodiscard]] std::span<const ExposureRecord> exposures() const { return exposures_; }
  // The frame pairs currently stored for the response / vignette fits (diagnostics and tests;
  // valid until the next process()).
  [[nodiscard]] std::span<const PairSet> responseSets() const { return response_store_.sets; }
  [[nodiscard]] std::span<const PairSet> vignetteSets() const { return vignette_store_.sets; }
  // Keep at most this many exposure records (oldest kept; later frames are not logged).
  void setExposureLogCapacity(std::size_t n);

 private:
  struct HistoryEntry {
    CalibrationFrame frame;
    std::vector<std::uint32_t> order;  // track indices sorted by id (merge join)
    bool valid = false;
  };
  struct SampleStore {
    std::vector<PixelPair> pixels;  // sets x pairs_per_set
    std::vector<PairSet> sets;      // .pairs point into pixels; size = stored sets
    std::size_t next = 0;           // full: the oldest set (FIFO replaces it; coverage: ties)
    std::size_t capacity = 0;
    // Full: replace the set that costs the least level coverage (detail/level_coverage.h)
    // instead of the oldest. bins[i] are sets[i]'s level counts, total their sum.
    bool by_coverage = false;
    std::vector<detail::LevelBins> bins;  // capacity entries
    detail::LevelBins total{};
    void clear() {
      sets.clear();
      next = 0;
      total = {};
    }
  };

  const HistoryEntry* entryBack(int back) const;  // 0 = newest
  std::size_t matchTracks(const HistoryEntry& a, const HistoryEntry& b);
  // Filters matches_ between a (frame 1) and b (frame 2) into the store's next set; false when
  // too few samples survive.
  bool addPairSet(const HistoryEntry& a, const HistoryEntry& b, double k, SampleStore& store);
  std::size_t filterInto(const HistoryEntry& a, const HistoryEntry& b, double k,
                         std::span<PixelPair> out, bool refine = true, bool similarity = false);
  // Exposure ratio of a frame pair estimated from its samples with the current model (NaN: none).
  double pairRatio(std::span<const PixelPair> px);
  // Frames back of the vignette / validation partner of cur (0: none).
  int farPartner(const HistoryEntry& cur);
  bool estimate();
  [[nodiscard]] bool enoughSetsToValidate() const;
  bool estimateVignetteOnly();  // vignette_before_response; true: model_ changed
  void reopen();

  CalibratorConfig config_;
  std::optional<InvEmorModel> basis_;
  std::optional<EmorModel> forward_;
  CalibrationState state_ = CalibrationState::Estimating;
  CalibrationModel model_;
  Response linear_;             // the identity (linear camera), for vignette-only estimates
  bool vignette_only_ = false;  // model_ is a vignette_before_response estimate
  CalibratorStats stats_;
  Validator validator_;

  std::vector<HistoryEntry> history_;
  std::size_t newest_ = 0;
  std::size_t filled_ = 0;
  std::vector<KeypointMatch> matches_;
  CorrespondenceWorkspace corr_ws_;
  std::vector<PixelPair> scratch_pairs_;
  std::vector<double> ratio_ws_;
  SampleStore response_store_;
  SampleStore vignette_store_;
  std::vector<ExposureRecord> exposures_;
  std::size_t exposure_capacity_ = 0;
  int frames_since_estimate_ = 0;
};

}  // namespace lumaslam::photometric
