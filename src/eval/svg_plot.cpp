#include "eval/svg_plot.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <vector>

#include <fmt/format.h>

namespace lumaslam::eval {
namespace {

constexpr double kWidth = 1100.0;
constexpr double kHeight = 560.0;
constexpr double kTop = 50.0;
constexpr double kBottom = 500.0;  // bottom edge of both plot areas
constexpr double kViewLeft = 80.0;
constexpr double kViewRight = 530.0;  // 450 x 450 px: the top view is square
constexpr double kAteLeft = 640.0;
constexpr double kAteRight = 1070.0;
constexpr const char* kGtColour = "#4d4d4d";
constexpr const char* kEstColour = "#d62728";
constexpr const char* kAteColour = "#1f77b4";

std::string escape(const std::string& s) {
  std::string out;
  for (const char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

struct Range {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  void add(double v) {
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  [[nodiscard]] double extent() const { return hi - lo; }
  [[nodiscard]] double mid() const { return 0.5 * (lo + hi); }
};

// A 1-2-5 step giving about `target` intervals over `extent`.
double niceStep(double extent, int target) {
  if (!(extent > 0.0)) {
    return 1.0;
  }
  const double raw = extent / target;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (const double m : {1.0, 2.0, 5.0}) {
    if (m * p >= raw) {
      return m * p;
    }
  }
  return 10.0 * p;
}

// Multiples of `step` within [lo, hi].
std::vector<double> ticks(double lo, double hi, double step) {
  std::vector<double> v;
  const auto first = static_cast<long long>(std::ceil(lo / step - 1e-9));
  const auto last = static_cast<long long>(std::floor(hi / step + 1e-9));
  for (long long k = first; k <= last && v.size() < 100; ++k) {
    v.push_back(static_cast<double>(k) * step);
  }
  return v;
}

std::string tickLabel(double v, double step) {
  const int decimals = std::max(0, -static_cast<int>(std::floor(std::log10(step) + 1e-9)));
  if (std::abs(v) < step * 1e-6) {
    v = 0.0;  // no "-0"
  }
  return fmt::format("{:.{}f}", v, decimals);
}

// Maps data coordinates of one panel to pixels.
struct Axes {
  double x0;  // data value at the left edge
  double y0;  // data value at the bottom edge
  double sx;  // px per unit
  double sy;
  double left;
  double right;
  double top;
  double bottom;
  [[nodiscard]] double px(double x) const { return left + (x - x0) * sx; }
  [[nodiscard]] double py(double y) const { return bottom - (y - y0) * sy; }
  [[nodiscard]] double xMax() const { return x0 + (right - left) / sx; }
  [[nodiscard]] double yMax() const { return y0 + (bottom - top) / sy; }
};

void drawFrameAndTicks(std::string& svg, const Axes& ax, const std::string& x_label,
                       const std::string& y_label) {
  svg += fmt::format(
      "<rect x=\"{:.2f}\" y=\"{:.2f}\" width=\"{:.2f}\" height=\"{:.2f}\" fill=\"none\" "
      "stroke=\"black\"/>\n",
      ax.left, ax.top, ax.right - ax.left, ax.bottom - ax.top);
  const double x_step = niceStep(ax.xMax() - ax.x0, 6);
  for (const double v : ticks(ax.x0, ax.xMax(), x_step)) {
    const double x = ax.px(v);
    svg += fmt::format(
        "<line x1=\"{0:.2f}\" y1=\"{1:.2f}\" x2=\"{0:.2f}\" y2=\"{2:.2f}\" stroke=\"#dddddd\"/>"
        "<text x=\"{0:.2f}\" y=\"{3:.2f}\" text-anchor=\"middle\">{4}</text>\n",
        x, ax.top, ax.bottom, ax.bottom + 16.0, tickLabel(v, x_step));
  }
  const double y_step = niceStep(ax.yMax() - ax.y0, 6);
  for (const double v : ticks(ax.y0, ax.yMax(), y_step)) {
    const double y = ax.py(v);
    svg += fmt::format(
        "<line x1=\"{0:.2f}\" y1=\"{1:.2f}\" x2=\"{2:.2f}\" y2=\"{1:.2f}\" stroke=\"#dddddd\"/>"
        "<text x=\"{3:.2f}\" y=\"{4:.2f}\" text-anchor=\"end\">{5}</text>\n",
        ax.left, y, ax.right, ax.left - 6.0, y + 4.0, tickLabel(v, y_step));
  }
  svg += fmt::format("<text x=\"{:.2f}\" y=\"{:.2f}\" text-anchor=\"middle\">{}</text>\n",
                     0.5 * (ax.left + ax.right), ax.bottom + 36.0, escape(x_label));
  const double ly = 0.5 * (ax.top + ax.bottom);
  svg += fmt::format(
      "<text x=\"{0:.2f}\" y=\"{1:.2f}\" text-anchor=\"middle\" "
      "transform=\"rotate(-90 {0:.2f} {1:.2f})\">{2}</text>\n",
      ax.left - 52.0, ly, escape(y_label));
}

void polyline(std::string& svg, const char* id, const char* colour, double width,
              const std::vector<std::array<double, 2>>& points) {
  svg += fmt::format(
      "<polyline id=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"{}\" "
      "stroke-linejoin=\"round\" points=\"",
      id, colour, width);
  bool first = true;
  for (const auto& p : points) {
    if (!first) {
      svg += ' ';
    }
    first = false;
    svg += fmt::format("{:.2f},{:.2f}", p[0], p[1]);
  }
  svg += "\"/>\n";
}

}  // namespace

std::string renderSvgPlot(const io::Trajectory& gt, const io::Trajectory& est,
                          std::span<const IndexPair> pairs, const AteResult& ate,
                          const std::string& title) {
  std::vector<Eigen::Vector3d> est_aligned;
  est_aligned.reserve(est.size());
  for (const auto& p : est) {
    est_aligned.push_back(ate.T_gt_est * p.t);
  }

  // The two axes along which the GT extends most, in axis order (x-y, x-z or y-z).
  std::array<Range, 3> gt_range;
  for (const auto& p : gt) {
    for (int k = 0; k < 3; ++k) {
      gt_range[k].add(p.t[k]);
    }
  }
  std::array<int, 3> order = {0, 1, 2};
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return gt_range[a].extent() > gt_range[b].extent(); });
  const int ia = std::min(order[0], order[1]);
  const int ib = std::max(order[0], order[1]);
  Range ra;
  Range rb;
  for (const auto& p : gt) {
    ra.add(p.t[ia]);
    rb.add(p.t[ib]);
  }
  for (const auto& p : est_aligned) {
    ra.add(p[ia]);
    rb.add(p[ib]);
  }
  // One scale for both axes: the larger extent (plus 5 % margin) fills the square.
  const double side = std::max({ra.extent(), rb.extent(), 1e-6}) * 1.1;
  const double view_px = kViewRight - kViewLeft;
  Axes view{ra.mid() - 0.5 * side,
            rb.mid() - 0.5 * side,
            view_px / side,
            view_px / side,
            kViewLeft,
            kViewRight,
            kTop,
            kBottom};

  // ATE over time.
  const std::int64_t t_origin = gt.empty() ? 0 : gt.front().t_ns;
  Range rt;
  double e_max = 0.0;
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    rt.add(static_cast<double>(est[pairs[k].est].t_ns - t_origin) * 1e-9);
    e_max = std::max(e_max, ate.errors[k]);
  }
  if (!(rt.extent() > 0.0)) {
    rt.lo = pairs.empty() ? 0.0 : rt.lo - 0.5;
    rt.hi = rt.lo + 1.0;
  }
  const double e_top = e_max > 0.0 ? e_max * 1.1 : 1.0;
  Axes err{rt.lo,
           0.0,
           (kAteRight - kAteLeft) / rt.extent(),
           (kBottom - kTop) / e_top,
           kAteLeft,
           kAteRight,
           kTop,
           kBottom};

  static constexpr std::array<const char*, 3> kAxisName = {"x", "y", "z"};
  std::string svg;
  svg += fmt::format(
      "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\"{0:.0f}\" "
      "height=\"{1:.0f}\" viewBox=\"0 0 {0:.0f} {1:.0f}\" font-family=\"sans-serif\" "
      "font-size=\"12\">\n",
      kWidth, kHeight);
  svg += "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  svg +=
      fmt::format("<text x=\"{:.2f}\" y=\"24\" text-anchor=\"middle\" font-size=\"15\">{}</text>\n",
                  0.5 * kWidth, escape(title));

  drawFrameAndTicks(svg, view, fmt::format("{} [m]", kAxisName[ia]),
                    fmt::format("{} [m]", kAxisName[ib]));
  std::vector<std::array<double, 2>> pts;
  pts.reserve(std::max(gt.size(), est.size()));
  for (const auto& p : gt) {
    pts.push_back({view.px(p.t[ia]), view.py(p.t[ib])});
  }
  polyline(svg, "gt", kGtColour, 1.5, pts);
  pts.clear();
  for (const auto& p : est_aligned) {
    pts.push_back({view.px(p[ia]), view.py(p[ib])});
  }
  polyline(svg, "est", kEstColour, 1.2, pts);
  // Legend, top-left inside the view.
  const double lx = kViewLeft + 10.0;
  const double ly = kTop + 16.0;
  svg += fmt::format(
      "<line x1=\"{0:.2f}\" y1=\"{1:.2f}\" x2=\"{2:.2f}\" y2=\"{1:.2f}\" stroke=\"{3}\" "
      "stroke-width=\"2\"/><text x=\"{4:.2f}\" y=\"{5:.2f}\">ground truth</text>\n",
      lx, ly, lx + 24.0, kGtColour, lx + 30.0, ly + 4.0);
  svg += fmt::format(
      "<line x1=\"{0:.2f}\" y1=\"{1:.2f}\" x2=\"{2:.2f}\" y2=\"{1:.2f}\" stroke=\"{3}\" "
      "stroke-width=\"2\"/><text x=\"{4:.2f}\" y=\"{5:.2f}\">estimate ({6}-aligned)</text>\n",
      lx, ly + 18.0, lx + 24.0, kEstColour, lx + 30.0, ly + 22.0, toString(ate.align));

  drawFrameAndTicks(svg, err, "time since the first GT pose [s]", "ATE [m]");
  pts.clear();
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    pts.push_back({err.px(static_cast<double>(est[pairs[k].est].t_ns - t_origin) * 1e-9),
                   err.py(ate.errors[k])});
  }
  polyline(svg, "ate", kAteColour, 1.2, pts);
  svg += fmt::format(
      "<text x=\"{:.2f}\" y=\"{:.2f}\" text-anchor=\"end\">ATE rmse {:.4g} m, max {:.4g} "
      "m</text>\n",
      kAteRight - 8.0, kTop + 16.0, ate.stats.rmse, ate.stats.max);
  svg += "</svg>\n";
  return svg;
}

}  // namespace lumaslam::eval
