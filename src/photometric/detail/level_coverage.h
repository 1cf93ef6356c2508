#pragma once
// Which stored frame pair a full response store gives up (OnlineCalibrator, `response_store:
// coverage`). The response fit is decided by the levels its samples span: pairs g(M1) = k g(M2)
// fix g only where M1 and M2 fall, and beyond the highest level it is the model's extrapolation
// (docs/CALIBRATION.md). A first-in-first-out store forgets the brighter frames a scene showed
// minutes ago as soon as 48 darker pairs followed. This store instead counts each set's samples
// in 16 bins of 16 grey levels and, when full, replaces the set whose removal costs the least
// coverage, coverage being sum_b log(1 + n_b) over the store's bin counts n_b: diminishing
// returns per bin, so one set holding a level range no other set reaches is kept over many sets
// of levels every set covers. Equal costs go to the oldest set (with identical sets the store
// behaves first in, first out).
//
// Thread-safety: pure functions.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "photometric/samples.h"

namespace lumaslam::photometric::detail {

inline constexpr std::size_t kCoverageBins = 16;
using LevelBins = std::array<std::uint32_t, kCoverageBins>;

// Both values of every pair, binned by level / 16.
LevelBins levelBins(std::span<const PixelPair> pairs);

// The index into `sets` (a ring: `oldest` its oldest entry) whose removal from `total` (the sum
// of all of `sets`) loses the least coverage; ties go to the entry closest after `oldest`.
// `sets` must not be empty.
std::size_t leastCoveringSet(std::span<const LevelBins> sets, const LevelBins& total,
                             std::size_t oldest);

}  // namespace lumaslam::photometric::detail
