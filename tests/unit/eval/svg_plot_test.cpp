#include "eval/svg_plot.h"

#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "test_util.h"

namespace lumaslam::eval {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

std::size_t count(const std::string& s, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t p = s.find(what); p != std::string::npos; p = s.find(what, p + what.size())) {
    ++n;
  }
  return n;
}

// Number of "x,y" points of the polyline with this id (-1 when there is none).
long polylinePoints(const std::string& svg, const std::string& id) {
  const std::size_t at = svg.find("<polyline id=\"" + id + "\"");
  if (at == std::string::npos) {
    return -1;
  }
  const std::size_t begin = svg.find("points=\"", at) + 8;
  const std::size_t end = svg.find('"', begin);
  const std::string pts = svg.substr(begin, end - begin);
  if (pts.empty()) {
    return 0;
  }
  return static_cast<long>(count(pts, " ")) + 1;
}

TEST(SvgPlot, IsWellFormedAndHoldsEveryPose) {
  const io::Trajectory gt = test::smoothTrajectory(300);
  io::Trajectory est;
  for (std::size_t i = 0; i < gt.size(); i += 3) {
    io::StampedPose p = gt[i];
    p.t = 0.5 * p.t + Eigen::Vector3d(0.01, 0, 0);
    est.push_back(p);
  }
  const auto pairs = associate(gt, est, 1'000'000);
  auto ate = computeAte(gt, est, pairs, AlignMode::Sim3);
  ASSERT_TRUE(ate);
  const std::string svg = renderSvgPlot(gt, est, pairs, *ate, "est <vs> gt & co");

  EXPECT_THAT(svg, StartsWith("<svg xmlns=\"http://www.w3.org/2000/svg\""));
  EXPECT_EQ(svg.substr(svg.size() - 7), "</svg>\n");
  EXPECT_EQ(count(svg, "<svg"), 1U);
  EXPECT_EQ(count(svg, "<text"), count(svg, "</text>"));
  EXPECT_EQ(polylinePoints(svg, "gt"), static_cast<long>(gt.size()));
  EXPECT_EQ(polylinePoints(svg, "est"), static_cast<long>(est.size()));
  EXPECT_EQ(polylinePoints(svg, "ate"), static_cast<long>(pairs.size()));
  EXPECT_THAT(svg, HasSubstr("est &lt;vs&gt; gt &amp; co"));  // the title is escaped
  EXPECT_THAT(svg, HasSubstr("ground truth"));
  EXPECT_THAT(svg, HasSubstr("sim3-aligned"));
  EXPECT_THAT(svg, HasSubstr("x [m]"));  // the GT extends most along x and y
  EXPECT_THAT(svg, HasSubstr("y [m]"));
  EXPECT_EQ(svg.find("nan"), std::string::npos);
  EXPECT_EQ(svg.find("inf"), std::string::npos);
  // Every element opened is closed: tags minus self-closed ones equal closing tags.
  const std::size_t opened = count(svg, "<") - count(svg, "</");
  const std::size_t closed = count(svg, "/>") + count(svg, "</");
  EXPECT_EQ(opened, closed);
}

TEST(SvgPlot, DegenerateInputsStayFinite) {
  io::Trajectory still = test::smoothTrajectory(1);
  const auto pairs = associate(still, still, 1'000'000);
  auto ate = computeAte(still, still, pairs, AlignMode::None);
  ASSERT_TRUE(ate);
  const std::string svg = renderSvgPlot(still, still, pairs, *ate, "one pose");
  EXPECT_EQ(svg.find("nan"), std::string::npos);
  EXPECT_EQ(svg.find("inf"), std::string::npos);
  EXPECT_EQ(polylinePoints(svg, "gt"), 1);
}

}  // namespace
}  // namespace lumaslam::eval
