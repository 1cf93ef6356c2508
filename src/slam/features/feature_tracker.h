#pragma once
// Frame-to-frame ORB feature tracks: the correspondence source of the online photometric
// calibration (DESIGN.md §4) and the seed of the indirect front end (§5).
//
// Tracking is a guided search, not re-detection: each frame the extractor detects every level's
// FAST candidates (all non-maximum-suppressed corners at fast_min_threshold, not only a budget);
// each live track then looks, on its own pyramid level (and, when not found there and
// search_adjacent_levels is set, on the two neighbouring levels), at the candidates within a
// window around its predicted position, describes them on demand (oriented rBRIEF, cached per
// frame) and keeps the nearest descriptor if it passes match.max_distance and the ratio test
// against the second nearest of its window. The prediction is two-stage: a probe of
// probe_tracks tracks spread over the list searches search_radius (level px) around
// last position + the previous frame's median displacement; the median displacement of the
// probe's matches (when >= 8, else the previous one) then predicts every other track, searched
// within guided_radius. Claims are one-to-one (a candidate claimed twice goes to the smaller
// distance) and rotation-consistent (matcher.h's histogram rule). Only then is the budget
// filled: the extractor selects up to min(orb.max_features, max_tracks - continued) new
// features, grid-distributed as in extract(), outside the new_track_cell cells that already
// hold max_tracks_per_cell tracks, and the strongest of them start new tracks in cells with
// room, up to max_tracks.
//
// Ids: track_id is assigned from a counter that only increases (also across reset()), so an id
// is never reused within a run; a downstream consumer that keeps (track_id, x, y) per frame finds
// pairs across frames by id alone. The 32-bit counter lasts 2^32 new tracks (over a day even at
// 1000 new tracks per frame and 30 frames/s); it then wraps, which overflowed() reports.
//
// Memory: configure() allocates everything; track() allocates nothing. Spans returned point into
// the tracker and stay valid until the next track()/configure()/reset().
//
// Thread-safety: thread-bound.

#include <cstdint>
#include <span>
#include <vector>

#include "core/error.h"
#include "core/image.h"
#include "slam/features/features.h"
#include "slam/features/matcher.h"
#include "slam/features/orb_extractor.h"

namespace lumaslam::features {

struct TrackerConfig {
  OrbConfig orb;
  MatchConfig match;                   // max_distance, ratio, one_to_one, check_rotation are used
  float search_radius = 15.0F;         // probe window, pixels of the track's level
  float guided_radius = 4.0F;          // every other track's window, pixels of the track's level
  int probe_tracks = 32;               // tracks searched first, to predict this frame's motion
  bool search_adjacent_levels = true;  // a track not found on its level tries level -1 and +1
  int max_tracks = 1000;
  // true: match against the latest observation's descriptor (follows slow appearance change);
  // false: keep the descriptor of the first observation (no drift of what is tracked).
  bool refresh_descriptor = true;
  bool predict_motion = true;  // add the median displacement (previous frame, then the probe)
  int new_track_cell = 16;     // level-0 px
  int max_tracks_per_cell = 1;
};

Result<void> validate(const TrackerConfig& config);

struct Track {
  std::uint32_t track_id = 0;
  std::uint32_t age = 0;  // frames observed in a row; 1 on the frame the track starts
  float x = 0.0F;         // current level-0 position
  float y = 0.0F;
  float angle = 0.0F;
  std::int32_t level = 0;
  std::int32_t feature = -1;  // index into FeatureTracker::features() of this frame
  Descriptor descriptor{};    // what the next frame is matched against
};

struct TrackStats {
  int tracked = 0;            // tracks continued from the previous frame
  int added = 0;              // tracks started this frame
  int lost = 0;               // tracks of the previous frame not found
  int features = 0;           // features of this frame (continued tracks' + newly selected)
  int candidates = 0;         // FAST candidates over all levels
  int described = 0;          // candidates described (search windows + new features)
  int rejected_distance = 0;  // tracks whose nearest candidate was beyond max_distance
  int rejected_ratio = 0;
  int rejected_one_to_one = 0;
  int rejected_rotation = 0;
  float predicted_dx = 0.0F;  // motion prediction used for the guided windows (level-0 px)
  float predicted_dy = 0.0F;
};

class FeatureTracker {
 public:
  Result<void> configure(int width, int height, const TrackerConfig& config);

  // Processes the next frame (configured size). Returns the live tracks of this frame.
  Result<std::span<const Track>> track(ImageView<const std::uint8_t> image);

  // Forgets every track (e.g. after a camera change); ids keep increasing.
  void reset();

  [[nodiscard]] std::span<const Track> tracks() const { return {tracks_.data(), count_}; }
  // This frame's features: the continued tracks' first, then the newly selected ones.
  [[nodiscard]] std::span<const Feature> features() const { return extractor_.features(); }
  [[nodiscard]] const TrackStats& stats() const { return stats_; }
  [[nodiscard]] std::uint32_t nextTrackId() const { return next_id_; }
  [[nodiscard]] bool overflowed() const { return overflowed_; }
  [[nodiscard]] const OrbExtractor& extractor() const { return extractor_; }
  [[nodiscard]] const TrackerConfig& config() const { return config_; }

 private:
  struct Claim {
    std::int32_t level = -1;  // -1: none
    std::int32_t candidate = -1;
    std::int32_t distance = 0;
  };
  std::size_t cellOf(float x, float y) const;
  // Searches track i around level-0 (px, py) on `level` within radius (level px); returns the
  // nearest candidate passing distance and ratio, or a Claim with level -1.
  Claim search(std::size_t i, int level, float px, float py, float radius);
  void searchTrack(std::size_t i, float px, float py, float radius);
  void claim(std::size_t i, const Claim& c);

  TrackerConfig config_;
  OrbExtractor extractor_;
  std::vector<Track> tracks_;
  std::vector<Track> next_;
  std::size_t count_ = 0;
  std::vector<Claim> claims_;
  std::vector<std::uint8_t> probed_;
  std::vector<std::int32_t> order_;
  std::vector<std::uint16_t> occupancy_;
  std::vector<std::uint8_t> blocked_;
  std::vector<float> dx_, dy_;
  int cells_x_ = 0;
  int cells_y_ = 0;
  float motion_x_ = 0.0F;
  float motion_y_ = 0.0F;
  std::uint32_t next_id_ = 0;
  bool overflowed_ = false;
  TrackStats stats_;
};

}  // namespace lumaslam::features
