#pragma once
// ORB features (FAST-9 + steered BRIEF) on an image pyramid, grid-distributed, allocation-free.
//
// Per frame (detect()): a pyramid of `levels` levels (level l is level l-1 resized by
// 1/scale_factor, bilinear, as ORB-SLAM does), each smoothed with a 7-tap Gaussian (sigma 2;
// two separable 8-bit passes, each rounded) for the descriptors. On every level the FAST-9
// segment test (9 contiguous pixels of the 16-pixel circle brighter or darker than the centre
// by more than the threshold) runs once at fast_min_threshold, branch-free over whole rows,
// recording for each corner Rosten's score (summed excess over the threshold; it peaks on the
// corner pixel) and whether it also passes at fast_threshold; corners are non-maximum
// suppressed (3x3) into the level's candidate list (row-major, indexed by row).
// select(budget) then distributes features over a grid of cell_size-pixel cells: a cell keeps
// its corners passing at fast_threshold, or — if it has none — those passing at
// fast_min_threshold (ORB-SLAM's per-cell fallback). Each level's share of the budget (ORB-SLAM's
// geometric split; an unused share carries over to the next level) is filled round-robin by
// rank: every cell's best corner first, then every cell's second best, ...; the last, partial
// round takes the strongest. extract() = detect() + select(max_features).
// Orientation is the intensity centroid over a disc of radius 15 on the unsmoothed level; the
// descriptor is our own 256-pair pattern (brief_pattern.h) steered to the orientation's
// 12-degree bin. Both are computed on demand per candidate (describe(l, i)) and cached for the
// frame, so that a caller (the tracker's guided search) can look at any candidate, not only
// the budgeted ones, and pays only for what it looks at.
//
// Memory: configure() allocates every buffer (pyramid, score map, candidate lists, description
// pool, output) for the image size and config; detect(), select(), describe(), emit() and
// extract() allocate nothing. The returned spans point into the extractor and stay valid until
// the next extract()/detect()/configure().
//
// Thread-safety: thread-bound (owns scratch buffers); separate extractors may run concurrently.

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "core/error.h"
#include "core/image.h"
#include "slam/features/brief_pattern.h"
#include "slam/features/features.h"

namespace lumaslam::features {

struct OrbConfig {
  int max_features = 1000;
  int levels = 8;
  float scale_factor = 1.2F;
  int fast_threshold = 20;     // per-cell first choice
  int fast_min_threshold = 7;  // per-cell fallback when a cell has no corner above the first
  // Grid cell in pixels of each level; grown on a level whose budget is smaller than its number
  // of cells.
  int cell_size = 32;
  // Distance from the image border (each level) inside which no corner is kept. At least
  // BriefPattern::kRadius + 1 so that the orientation disc and every steered test fit.
  int edge_margin = 16;
  bool compute_descriptors = true;
};

// Invalid values are named in the error (Usage kind).
Result<void> validate(const OrbConfig& config);

// Level-0 cells (e.g. the tracker's new-track grid) in which select() must not place features.
struct CellMask {
  const std::uint8_t* blocked = nullptr;  // cols * rows, row-major; non-zero = blocked
  int cell = 16;                          // level-0 px
  int cols = 0;
  int rows = 0;
};

class OrbExtractor {
 public:
  static constexpr int kOrientationRadius = 15;

  // A corner of one level: a 3x3 non-maximum-suppressed FAST-9 corner at fast_min_threshold.
  struct Candidate {
    std::uint16_t x = 0;  // level pixel
    std::uint16_t y = 0;
    std::uint16_t score = 0;
    std::uint8_t strong = 0;  // passes the segment test at fast_threshold
    std::uint8_t used = 0;    // emitted as a feature this frame
    std::int32_t slot = -1;   // its orientation + descriptor in the description pool, or -1
    std::int32_t owner = -1;  // free for the caller (the tracker's claim), reset by detect()
  };
  struct Described {
    float angle = 0.0F;
    Descriptor descriptor{};
  };

  OrbExtractor() = default;
  OrbExtractor(const OrbExtractor&) = delete;
  OrbExtractor& operator=(const OrbExtractor&) = delete;
  OrbExtractor(OrbExtractor&&) = default;
  OrbExtractor& operator=(OrbExtractor&&) = default;
  ~OrbExtractor() = default;

  // Allocates everything for width x height frames. Levels whose image would be too small for
  // the margin and one cell are dropped (numLevels() says how many remain). feature_capacity:
  // how many features one frame may emit (select() + emit(); < max_features: max_features).
  Result<void> configure(int width, int height, const OrbConfig& config, int feature_capacity = 0);

  // Detects and describes: detect() then select(max_features). The image must have the
  // configured size (any stride).
  Result<std::span<const Feature>> extract(ImageView<const std::uint8_t> image);

  // The two halves of extract(), for callers that first look for known corners (the tracker's
  // guided search) and then fill the budget:
  // detect() builds the pyramid and every level's candidates (no description, no features);
  // the image must stay valid until the frame is done. select() appends up to `budget`
  // features chosen as extract() does among the candidates not yet emitted and outside the
  // blocked cells of `mask` (optional), and returns how many it appended.
  Result<void> detect(ImageView<const std::uint8_t> image);
  int select(int budget, const CellMask* mask = nullptr);

  // Candidates of level l in row-major order, and the range [first, last) of row y.
  [[nodiscard]] std::span<const Candidate> candidates(int l) const {
    return {levels_[static_cast<std::size_t>(l)].cand.data(),
            levels_[static_cast<std::size_t>(l)].n_cand};
  }
  [[nodiscard]] std::span<Candidate> mutableCandidates(int l) {
    return {levels_[static_cast<std::size_t>(l)].cand.data(),
            levels_[static_cast<std::size_t>(l)].n_cand};
  }
  [[nodiscard]] std::int32_t rowBegin(int l, int y) const {
    return levels_[static_cast<std::size_t>(l)].row_begin[static_cast<std::size_t>(y)];
  }
  // Orientation and descriptor of candidate i of level l, computed on first use and cached for
  // the frame; nullptr once the pool (description_capacity()) is exhausted.
  const Described* describe(int l, std::int32_t i);
  // Appends candidate i of level l as a feature (described on demand) and marks it used.
  // Returns its index in features(), or -1 (capacity, pool exhausted or already used).
  std::int32_t emit(int l, std::int32_t i);

  [[nodiscard]] std::span<const Feature> features() const { return {features_.data(), count_}; }
  [[nodiscard]] const OrbConfig& config() const { return config_; }
  [[nodiscard]] int width() const { return width_; }
  [[nodiscard]] int height() const { return height_; }
  [[nodiscard]] int numLevels() const { return static_cast<int>(levels_.size()); }
  [[nodiscard]] int levelWidth(int l) const { return levels_[static_cast<std::size_t>(l)].width; }
  [[nodiscard]] int levelHeight(int l) const { return levels_[static_cast<std::size_t>(l)].height; }
  // Descriptions computed by the last frame (a cost figure), and the pool's size.
  [[nodiscard]] int described() const { return static_cast<int>(pool_count_); }
  [[nodiscard]] int descriptionCapacity() const { return static_cast<int>(pool_.size()); }
  // The pyramid of the last extract() (level 0 is the input; valid while the input is).
  [[nodiscard]] ImageView<const std::uint8_t> level(int l) const { return levels_[l].view; }
  [[nodiscard]] ImageView<const std::uint8_t> smoothed(int l) const {
    return levels_[l].smooth.view();
  }
  // Level-0 coordinates of pixel (x, y) of level l, and back.
  [[nodiscard]] Point2f toLevel0(int l, float x, float y) const;
  [[nodiscard]] Point2f fromLevel0(int l, float x, float y) const;
  // Nominal scale_factor^l.
  [[nodiscard]] float levelScale(int l) const { return levels_[l].scale; }
  [[nodiscard]] const BriefPattern& pattern() const { return pattern_; }

  // Intensity-centroid angle at integer pixel (x, y) of `image` (>= 15 px from the border).
  [[nodiscard]] float orientation(ImageView<const std::uint8_t> image, int x, int y) const;
  // Steered descriptor at integer pixel (x, y) of a smoothed image (>= 16 px from the border).
  [[nodiscard]] Descriptor describe(ImageView<const std::uint8_t> smoothed, int x, int y,
                                    float angle) const;

 private:
  struct Level {
    int width = 0;
    int height = 0;
    float scale = 1.0F;  // nominal
    // level-0 coordinate = a * level coordinate + b, per axis (exact for the bilinear chain)
    float ax = 1.0F, bx = 0.0F, ay = 1.0F, by = 0.0F;
    int target = 0;  // feature budget at max_features
    int cell = 0;    // grid cell (level px) and grid size
    int cells_x = 0;
    int cells_y = 0;
    ImageU8 image;  // unused for level 0 (the input is used directly)
    ImageU8 smooth;
    ImageView<const std::uint8_t> view;
    // Bilinear resize from the previous level: source index and 8-bit weight per column/row.
    std::vector<std::int32_t> src_x, src_y;
    std::vector<std::int32_t> w_x, w_y;
    std::vector<Candidate> cand;  // row-major
    std::size_t n_cand = 0;
    std::vector<std::int32_t> row_begin;  // height + 1
  };

  void resizeLevel(int l);
  void smoothLevel(int l);
  void computeScores(int l);
  void collectCandidates(int l);
  int selectLevel(int l, int budget, const CellMask* mask);

  OrbConfig config_;
  int width_ = 0;
  int height_ = 0;
  BriefPattern pattern_;
  std::vector<Level> levels_;
  std::vector<int> umax_;  // orientation disc: half-width per row offset
  // Orientation disc as weights over rows of kDiscRow pixels from u = -15: u (or 1) inside the
  // disc of row offset v, 0 outside.
  static constexpr std::size_t kDiscRow = 32;
  std::array<std::array<std::int16_t, kDiscRow>, kOrientationRadius + 1> disc_u_{};
  std::array<std::array<std::int16_t, kDiscRow>, kOrientationRadius + 1> disc_1_{};
  // FAST score map of the current level (level-0 sized): score | 0x8000 when strong.
  Image<std::uint16_t> score_;
  Image<std::uint8_t> tmp_;               // horizontal Gaussian pass
  std::vector<std::int32_t> cell_count_;  // selection: eligible candidates per cell
  std::vector<std::int32_t> cell_strong_;
  std::vector<std::int32_t> cell_begin_;  // cells + 1 offsets into order_
  std::vector<std::int32_t> order_;       // candidate indices grouped by cell, best first
  std::vector<std::int32_t> round_;       // the partial round of the rank selection
  std::vector<Described> pool_;
  std::size_t pool_count_ = 0;
  std::vector<Feature> features_;
  std::size_t count_ = 0;
  bool detected_ = false;
};

}  // namespace lumaslam::features
