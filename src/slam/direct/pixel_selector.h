#pragma once
// Gradient-based point selection spread over the image (DESIGN.md §5, issue 6 item 1).
//
// Region-adaptive threshold: the image is cut into blocks of `block` px; each block's threshold
// is the median gradient magnitude inside it plus `gradient_offset` (grey levels), smoothed
// over the 3x3 neighbouring blocks, so that a bright textured wall and a dim one both give points
// and a flat region gives none from noise. Then one point per cell of pot x pot px: the pixel of
// largest gradient above the threshold. Cells with none may still give a point at 2 pot / 4 pot
// with the threshold lowered by `coarse_factor` per step, so weak texture gets sparse points
// rather than none (Engel et al., DSO, sec. 3.1 describes the same idea). The cell size pot is
// adapted over a few passes until the count is within 20 % of `target`.
//
// ORB corners of the frame are offered first: a corner takes its cell, so the point may later
// carry that descriptor (descriptor sharing); gradient points fill the other cells.
//
// Allocates in configure() only; select() writes into caller storage.
//
// Thread-safety: thread-bound (scratch buffers).

#include <cstdint>
#include <span>
#include <vector>

#include "core/error.h"
#include "core/image.h"

namespace lumaslam::direct {

struct SelectorConfig {
  int target = 2000;             // points wanted at level 0
  int block = 32;                // threshold block (px)
  float gradient_offset = 7.0F;  // added to the block median |grad| (grey levels / px)
  float coarse_factor = 0.75F;   // threshold factor per coarser cell step
  int border = 4;                // no point this close to the image border (pattern + sampling)
  int passes = 3;                // cell-size adaptation passes
};

enum class CandidateKind : std::uint8_t { Gradient = 0, GradientCoarse = 1, Corner = 2 };

struct Candidate {
  float x = 0.0F;
  float y = 0.0F;
  float gradient = 0.0F;  // |grad I| at the pixel
  CandidateKind kind = CandidateKind::Gradient;
  std::int32_t corner = -1;  // index into the offered corners, -1 for gradient points
};

struct SelectionStats {
  int selected = 0;
  int corners = 0;
  int coarse = 0;
  int cell = 0;  // final pot
  int passes = 0;
};

class PixelSelector {
 public:
  Result<void> configure(int width, int height, const SelectorConfig& config);

  // Selects into `out` (at most out.size() points; returns how many). `corners`: level-0
  // positions (x, y pairs) of ORB corners to keep as candidates; may be empty.
  int select(const ImageView<const float>& image, std::span<const float> corners_xy,
             std::span<Candidate> out, SelectionStats* stats = nullptr);

  [[nodiscard]] const SelectorConfig& config() const { return config_; }

 private:
  void computeGradients(const ImageView<const float>& image);
  void computeThresholds();
  int selectWithCell(int pot, std::span<const float> corners_xy, std::span<Candidate> out,
                     SelectionStats& stats);

  SelectorConfig config_;
  int width_ = 0;
  int height_ = 0;
  int blocks_x_ = 0;
  int blocks_y_ = 0;
  ImageF32 grad_;                    // |grad I|
  std::vector<float> threshold_;     // per block, smoothed
  std::vector<float> scratch_;       // per block, raw medians
  std::vector<std::uint32_t> hist_;  // one block's histogram
  std::vector<std::uint8_t> taken_;  // per fine cell (corner or point)
};

}  // namespace lumaslam::direct
