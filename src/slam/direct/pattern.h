#pragma once
// The residual pattern of a direct point: eight pixels around it, spread over a 5x5 diamond, the
// layout DSO found to balance robustness to blur against cost (Engel et al., "Direct Sparse
// Odometry", 2018, fig. 4). Every pattern pixel shares the point's inverse depth.

#include <array>

namespace lumaslam::direct {

inline constexpr int kPatternSize = 8;
inline constexpr std::array<std::array<int, 2>, kPatternSize> kPattern = {{
    {0, -2},
    {-1, -1},
    {1, -1},
    {-2, 0},
    {0, 0},
    {2, 0},
    {-1, 1},
    {0, 2},
}};
// Pixels a pattern reaches from its centre (for border checks).
inline constexpr int kPatternRadius = 2;
inline constexpr int kPatternCentre = 4;  // the (0, 0) entry
static_assert(kPattern[kPatternCentre][0] == 0 && kPattern[kPatternCentre][1] == 0);

}  // namespace lumaslam::direct
