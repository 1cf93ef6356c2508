#pragma once
// The plot of `lumaslam eval --plot FILE.svg`, hand-written SVG 1.1 (no plotting library):
//   left   top view of the ground truth and the aligned estimate, on the two axes along which
//          the ground truth extends most, one scale for both axes, ticks in metres, legend;
//   right  the ATE of every associated pair over time since the first GT stamp.
// The three curves are <polyline> elements with ids "gt", "est" and "ate" holding every GT pose,
// every (aligned) estimate pose and every pair, so a reader (or a test) can count them.
//
// Thread-safety: free functions, reentrant.

#include <span>
#include <string>

#include "eval/association.h"
#include "eval/trajectory_metrics.h"
#include "io/trajectory.h"

namespace lumaslam::eval {

// `ate` computed from `pairs` (its errors are in pair order); `title` is escaped.
std::string renderSvgPlot(const io::Trajectory& gt, const io::Trajectory& est,
                          std::span<const IndexPair> pairs, const AteResult& ate,
                          const std::string& title);

}  // namespace lumaslam::eval
