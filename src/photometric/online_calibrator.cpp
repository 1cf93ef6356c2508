#include "photometric/online_calibrator.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <utility>

#include <fmt/format.h>

#include "io/data_dir.h"
#include "photometric/exposure_estimation.h"

namespace lumaslam::photometric {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double ratioOf(const CalibrationFrame& a, const CalibrationFrame& b) {
  if (!a.exposure_known || !b.exposure_known || a.exposure_ms <= 0.0 || b.exposure_ms <= 0.0) {
    return kNaN;
  }
  return a.exposure_ms / b.exposure_ms;
}

}  // namespace

const char* toString(CalibrationState s) {
  switch (s) {
    case CalibrationState::Estimating:
      return "estimating";
    case CalibrationState::Rechecking:
      return "rechecking";
    case CalibrationState::Validated:
      return "validated";
  }
  return "?";
}

Result<void> OnlineCalibrator::configure(const CalibratorConfig& config,
                                         std::optional<InvEmorModel> basis) {
  if (config.width <= 0 || config.height <= 0) {
    return usageError("calibration: image size not set");
  }
  if (config.history <= config.vignette_gap || config.history <= config.response_max_gap) {
    return usageError(fmt::format(
        "calibration: history ({}) must exceed vignette_gap ({}) and response_max_gap ({})",
        config.history, config.vignette_gap, config.response_max_gap));
  }
  if (config.vignette_gap < 1 || config.response_max_gap < 1 || config.estimate_every < 1 ||
      config.response_sets < 1 || config.vignette_sets < 1 || config.max_tracks < 1 ||
      (config.pairs_per_set != 0 && config.pairs_per_set < 9)) {
    return usageError("calibration: gaps, estimate_every and sample stores must be positive");
  }
  config_ = config;
  if (config_.pairs_per_set == 0) {
    config_.pairs_per_set = config_.max_tracks * samplesPerMatch(config_.correspondences);
  }
  basis_ = std::move(basis);
  if (config_.response.model == ResponseModelKind::Emor && !basis_) {
    config_.response.model = ResponseModelKind::Quadratic;
  }
  forward_.reset();
  if (config_.forward_emor && config_.response.model == ResponseModelKind::Emor) {
    const std::string path = config_.forward_emor_path.empty()
                                 ? io::sharedDataDir() + "/emor/emor.txt"
                                 : config_.forward_emor_path;
    auto m = readEmor(path);
    if (m) {
      forward_ = std::move(*m);
    }
  }
  validator_ = Validator(config_.validation);
  history_.clear();
  history_.resize(static_cast<std::size_t>(config_.history));
  for (HistoryEntry& e : history_) {
    e.frame.reserve(config_.width, config_.height, config_.max_tracks);
    e.order.reserve(config_.max_tracks);
  }
  newest_ = 0;
  filled_ = 0;
  matches_.reserve(config_.max_tracks);
  corr_ws_.reserve(config_.max_tracks, config_.correspondences);
  scratch_pairs_.resize(config_.pairs_per_set);
  ratio_ws_.reserve(config_.pairs_per_set);
  for (auto* store : {&response_store_, &vignette_store_}) {
    store->capacity = store == &response_store_ ? config_.response_sets : config_.vignette_sets;
    store->pixels.resize(store->capacity * config_.pairs_per_set);
    store->sets.reserve(store->capacity);
    store->by_coverage = store == &response_store_ && config_.response_store_by_coverage;
    store->bins.assign(store->by_coverage ? store->capacity : 0, detail::LevelBins{});
    store->clear();
  }
  setExposureLogCapacity(exposure_capacity_ > 0 ? exposure_capacity_ : 1U << 16U);
  state_ = CalibrationState::Estimating;
  model_ = CalibrationModel{};
  model_.response = Response::builtin();
  vignette_only_ = false;
  stats_ = CalibratorStats{};
  frames_since_estimate_ = 0;
  return ok();
}

void OnlineCalibrator::setExposureLogCapacity(std::size_t n) {
  exposure_capacity_ = n;
  exposures_.reserve(n);
}

void OnlineCalibrator::load(const CalibrationModel& model) {
  model_ = model;
  model_.has_estimate = true;
  vignette_only_ = false;
  state_ = CalibrationState::Rechecking;
  validator_.reset();
}

const OnlineCalibrator::HistoryEntry* OnlineCalibrator::entryBack(int back) const {
  if (back < 0 || static_cast<std::size_t>(back) >= filled_) {
    return nullptr;
  }
  const std::size_t n = history_.size();
  const HistoryEntry& e = history_[(newest_ + n - static_cast<std::size_t>(back)) % n];
  return e.valid ? &e : nullptr;
}

std::size_t OnlineCalibrator::matchTracks(const HistoryEntry& a, const HistoryEntry& b) {
  // Merge join of the two frames' tracks by id (both orders are sorted by id).
  matches_.clear();
  const auto& ta = a.frame.tracks;
  const auto& tb = b.frame.tracks;
  std::size_t i = 0;
  std::size_t j = 0;
  while (i < a.order.size() && j < b.order.size()) {
    const TrackObservation& oa = ta[a.order[i]];
    const TrackObservation& ob = tb[b.order[j]];
    if (oa.track_id < ob.track_id) {
      ++i;
    } else if (ob.track_id < oa.track_id) {
      ++j;
    } else {
      if (oa.level <= config_.max_feature_level && ob.level <= config_.max_feature_level) {
        matches_.push_back({oa.x, oa.y, ob.x, ob.y});
      }
      ++i;
      ++j;
    }
  }
  return matches_.size();
}

std::size_t OnlineCalibrator::filterInto(const HistoryEntry& a, const HistoryEntry& b, double k,
                                         std::span<PixelPair> out, bool refine, bool similarity) {
  if (matchTracks(a, b) < static_cast<std::size_t>(config_.min_pair_matches)) {
    return 0;
  }
  CorrespondenceOptions co = config_.correspondences;
  co.refine = co.refine && refine;
  co.refine_similarity = co.refine_similarity || similarity;
  const CorrespondenceStats s = filterCorrespondences(matches_, a.frame.raw.view(),
                                                      b.frame.raw.view(), k, out, co, &corr_ws_);
  stats_.correspondences += s;
  return s.accepted >= static_cast<std::size_t>(config_.min_pair_matches) ? s.pairs_written : 0;
}

bool OnlineCalibrator::addPairSet(const HistoryEntry& a, const HistoryEntry& b, double k,
                                  SampleStore& store) {
  const bool full = store.sets.size() >= store.capacity;
  std::size_t slot = store.sets.size();
  if (full) {
    slot = store.by_coverage ? detail::leastCoveringSet(store.bins, store.total, store.next)
                             : store.next;
  }
  const std::span<PixelPair> region(store.pixels.data() + slot * config_.pairs_per_set,
                                    config_.pairs_per_set);
  // A full store's slot still holds a set: filter beside it, so that a pair rejected after
  // writing some samples leaves that set intact.
  const std::span<PixelPair> target = full ? std::span<PixelPair>(scratch_pairs_) : region;
  const bool similarity = config_.vignette_refine_similarity && &store == &vignette_store_;
  const std::size_t n = filterInto(a, b, k, target, true, similarity);
  if (n == 0) {
    return false;
  }
  if (full) {
    std::copy_n(scratch_pairs_.begin(), n, region.begin());
  }
  PairSet set;
  set.frame1 = a.frame.sequence;
  set.frame2 = b.frame.sequence;
  set.k = k;
  set.pairs = region.first(n);
  if (store.by_coverage) {
    const detail::LevelBins bins = detail::levelBins(set.pairs);
    for (std::size_t i = 0; i < detail::kCoverageBins; ++i) {
      store.total[i] = store.total[i] - (full ? store.bins[slot][i] : 0U) + bins[i];
    }
    store.bins[slot] = bins;
  }
  if (!full) {
    store.sets.push_back(set);
  } else {
    store.sets[slot] = set;
    if (slot == store.next) {
      store.next = (store.next + 1) % store.capacity;
    }
  }
  return true;
}

double OnlineCalibrator::pairRatio(std::span<const PixelPair> px) {
  auto r = estimateExposureRatio(px, model_.response, model_.vignette, RatioOptions{}, &ratio_ws_);
  return r ? r->k : kNaN;
}

int OnlineCalibrator::farPartner(const HistoryEntry& cur) {
  // The furthest frame back, up to vignette_gap, that still shares enough tracks: the longer the
  // gap, the larger the radial motion of the shared points.
  const int nearest = std::max(2, config_.vignette_gap / 3);
  for (int back = config_.vignette_gap; back >= nearest; --back) {
    const HistoryEntry* e = entryBack(back);
    if (e != nullptr &&
        matchTracks(cur, *e) >= static_cast<std::size_t>(config_.min_pair_matches)) {
      return back;
    }
  }
  return 0;
}

bool OnlineCalibrator::estimate() {
  // Response and vignette alternate: each response fit corrects its samples' small radial motion
  // with the latest vignette, each vignette fit uses the latest response.
  ResponseEstimationOptions ro = config_.response;
  // (A vignette-only estimate is an attenuation of raw values, not of g: not used here.)
  ro.vignette = model_.has_estimate && !vignette_only_ ? model_.vignette : VignetteModel{};
  VignetteModel vignette = ro.vignette;
  double vignette_radius = model_.has_estimate && !vignette_only_ ? model_.observed_radius : -1.0;
  int vignette_terms = model_.has_estimate && !vignette_only_ ? model_.vignette_terms : 0;
  stats_.response_pairs_order_rejected = countOrderRejectedSets(response_store_.sets, ro);
  std::optional<ResponseFit> best;
  for (int round = 0; round < std::max(config_.estimate_rounds, 1); ++round) {
    ro.vignette = vignette;
    auto fit = forward_ ? estimateForwardEmorResponse(response_store_.sets, *forward_, ro)
                        : estimateResponse(response_store_.sets, ro, basis_ ? &*basis_ : nullptr);
    if (!fit) {
      ++stats_.estimate_failures;
      stats_.last_error = fit.error().message;
      if (!best) {
        return round == 0 && estimateVignetteOnly();
      }
      break;
    }
    best = std::move(*fit);
    if (!config_.estimate_vignette) {
      break;
    }
    auto v = estimateVignette(vignette_store_.sets, best->response, config_.vignette);
    if (!v) {
      ++stats_.estimate_failures;
      stats_.last_error = v.error().message;
      break;
    }
    vignette = v->model;
    vignette_radius = v->observed_radius;
    vignette_terms = v->terms;
  }
  model_.response = best->response;
  model_.vignette = vignette;
  vignette_only_ = false;
  model_.model = best->model;
  model_.coefficients = best->coefficients;
  const ObservedLevels seen = observedResponseLevels(response_store_.sets, ro);
  model_.observed_min_level = seen.lo;
  model_.observed_max_level = seen.hi;
  model_.observed_radius = vignette_radius;
  model_.vignette_terms = vignette_terms;
  model_.has_estimate = true;
  ++stats_.estimates;
  return true;
}

bool OnlineCalibrator::estimateVignetteOnly() {
  // Only while not one response pair was stored (no exposure change seen: a stream whose
  // exposure changes waits for its response fit instead, measured in docs/DIRECT.md), and not
  // on chained exposure estimates (there the prior response fixes the ratios' scale, header).
  if (!config_.vignette_before_response || !config_.estimate_vignette ||
      stats_.exposure_estimated || !response_store_.sets.empty()) {
    return false;
  }
  auto v = estimateVignette(vignette_store_.sets, linear_, config_.vignette);
  if (!v) {
    ++stats_.estimate_failures;
    stats_.last_error = v.error().message;
    return false;
  }
  model_.response = linear_;
  model_.vignette = v->model;
  model_.observed_radius = v->observed_radius;
  model_.vignette_terms = v->terms;
  model_.observed_min_level = -1;
  model_.observed_max_level = -1;
  vignette_only_ = true;
  model_.has_estimate = true;
  ++stats_.estimates;
  ++stats_.vignette_only_estimates;
  return true;
}

bool OnlineCalibrator::enoughSetsToValidate() const {
  const std::size_t need = config_.min_sets_to_validate;
  return response_store_.sets.size() >= std::min(need, response_store_.capacity) &&
         (!config_.estimate_vignette ||
          vignette_store_.sets.size() >= std::min(need, vignette_store_.capacity));
}

void OnlineCalibrator::reopen() {
  ++stats_.reopened;
  state_ = CalibrationState::Estimating;
  response_store_.clear();
  vignette_store_.clear();
  validator_.reset();
  frames_since_estimate_ = 0;
}

CalibratorUpdate OnlineCalibrator::process(const CalibrationFrame& frame) {
  CalibratorUpdate update;
  if (frame.raw.width() != config_.width || frame.raw.height() != config_.height) {
    return update;
  }
  // 1. Into the history (copies within the reserved capacity: no allocation).
  newest_ = filled_ == 0 ? 0 : (newest_ + 1) % history_.size();
  filled_ = std::min(filled_ + 1, history_.size());
  HistoryEntry& cur = history_[newest_];
  cur.frame.sequence = frame.sequence;
  cur.frame.t_s = frame.t_s;
  cur.frame.exposure_ms = frame.exposure_ms;
  cur.frame.exposure_known = frame.exposure_known;
  std::memcpy(cur.frame.raw.data(), frame.raw.data(), frame.raw.pixelCount());
  const std::size_t n_tracks = std::min(frame.tracks.size(), config_.max_tracks);
  cur.frame.tracks.assign(frame.tracks.begin(),
                          frame.tracks.begin() + static_cast<std::ptrdiff_t>(n_tracks));
  cur.order.resize(n_tracks);
  for (std::size_t i = 0; i < n_tracks; ++i) {
    cur.order[i] = static_cast<std::uint32_t>(i);
  }
  std::sort(cur.order.begin(), cur.order.end(), [&](std::uint32_t a, std::uint32_t b) {
    return cur.frame.tracks[a].track_id < cur.frame.tracks[b].track_id;
  });
  cur.valid = true;
  ++stats_.frames;

  // 2. Exposure ratio to the previous frame, predicted with the current model (exposures.txt;
  // without metadata also the ratio the pairs below use).
  const HistoryEntry* prev = entryBack(1);
  double prev_log_ratio = kNaN;
  if (prev != nullptr) {
    // Without the sub-pixel refinement (config.refine_exposure_pairs): see the header.
    const std::size_t n = filterInto(cur, *prev, ratioOf(cur.frame, prev->frame), scratch_pairs_,
                                     config_.refine_exposure_pairs);
    if (n > 0) {
      const double k = pairRatio(std::span<const PixelPair>(scratch_pairs_).first(n));
      prev_log_ratio = std::isfinite(k) && k > 0.0 ? std::log(k) : kNaN;
    }
  }
  if (exposures_.size() < exposure_capacity_) {
    exposures_.push_back({frame.sequence, frame.t_s, frame.exposure_known ? frame.exposure_ms : 0.0,
                          prev_log_ratio});
  }
  // Ratio between cur and the frame `back` frames ago: metadata, else chained estimates.
  const auto ratio_back = [&](int back) {
    const HistoryEntry* e = entryBack(back);
    if (e == nullptr) {
      return kNaN;
    }
    const double k = ratioOf(cur.frame, e->frame);
    if (std::isfinite(k)) {
      return k;
    }
    double log_k = 0.0;
    for (int i = 0; i < back; ++i) {
      const std::size_t idx = exposures_.size() - 1 - static_cast<std::size_t>(i);
      if (exposures_.size() < static_cast<std::size_t>(back) + 1 ||
          !std::isfinite(exposures_[idx].log_ratio_to_previous)) {
        return kNaN;
      }
      log_k += exposures_[idx].log_ratio_to_previous;
    }
    stats_.exposure_estimated = true;
    return std::exp(log_k);
  };

  // 3. Pairs for the estimators while estimating.
  if (state_ == CalibrationState::Estimating) {
    int best_back = 0;
    double best_log = 0.0;
    for (int back = 1; back <= config_.response_max_gap; ++back) {
      const double k = ratio_back(back);
      if (!std::isfinite(k) || k <= 0.0) {
        continue;
      }
      const bool usable =
          k <= config_.response.max_ratio_below_one || k >= config_.response.min_ratio_above_one;
      if (usable && std::abs(std::log(k)) > best_log) {
        best_log = std::abs(std::log(k));
        best_back = back;
      }
    }
    if (best_back > 0 &&
        addPairSet(cur, *entryBack(best_back), ratio_back(best_back), response_store_)) {
      ++stats_.response_pairs;
    }
    if (config_.estimate_vignette) {
      const int back = farPartner(cur);
      const double vk = back > 0 ? ratio_back(back) : kNaN;
      const bool ratio_ok =
          config_.vignette_max_log_ratio <= 0.0 ||
          (std::isfinite(vk) && std::abs(std::log(vk)) <= config_.vignette_max_log_ratio);
      if (back > 0 && ratio_ok && addPairSet(cur, *entryBack(back), vk, vignette_store_)) {
        ++stats_.vignette_pairs;
      }
    }
    if (++frames_since_estimate_ >= config_.estimate_every) {
      frames_since_estimate_ = 0;
      update.model_changed = estimate();
    }
  }

  // 4. Validation: the exposure ratio of a pair re-predicted by the model vs the metadata
  // (the vignette-gap pair, whose radial motion also tests V; else the previous frame).
  if (model_.has_estimate) {
    const int back = farPartner(cur);
    const HistoryEntry* partner = back > 0 ? entryBack(back) : prev;
    const double k = partner != nullptr ? ratioOf(cur.frame, partner->frame) : kNaN;
    if (std::isfinite(k)) {
      const std::size_t n = filterInto(cur, *partner, k, scratch_pairs_, true,
                                       back > 0 && config_.vignette_refine_similarity);
      if (n > 0) {
        PairSet set;
        set.frame1 = cur.frame.sequence;
        set.frame2 = partner->frame.sequence;
        set.k = k;
        set.pairs = std::span<const PixelPair>(scratch_pairs_).first(n);
        auto err = exposureRatioError(set, model_.response, model_.vignette,
                                      validationRatioOptions(), &ratio_ws_);
        const double e = err ? *err : std::numeric_limits<double>::infinity();
        ++stats_.validation_pairs;
        stats_.last_validation_error = e;
        // While estimating, the run of good predictions only counts once both fits have their
        // minimum data (CalibratorConfig::min_sets_to_validate).
        const bool counts = state_ != CalibrationState::Estimating || enoughSetsToValidate();
        const ValidationState vs = counts ? validator_.push(e) : ValidationState::Collecting;
        stats_.median_validation_error = validator_.medianError();
        if (vs == ValidationState::Failed) {
          if (state_ == CalibrationState::Estimating) {
            validator_.reset();  // not there yet: keep estimating
          } else {
            reopen();
            update.reopened = true;
          }
        } else if (vs == ValidationState::Validated && state_ != CalibrationState::Validated) {
          state_ = CalibrationState::Validated;
          update.validated = true;
          if (stats_.validated_at_frame < 0) {
            stats_.validated_at_frame = static_cast<std::int64_t>(frame.sequence);
            stats_.validated_frames_used = stats_.frames;
          }
        }
      }
    }
  }
  return update;
}

}  // namespace lumaslam::photometric
