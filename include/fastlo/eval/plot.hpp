// SPDX-License-Identifier: MIT
#pragma once
/// Dependency-free SVG figures for evaluation reports: a top-down trajectory, KITTI error against
/// segment length, and per-frame processing time. Each function returns the document as a string;
/// writing it is the caller's job (the library never touches files).
///
/// Output rules: coordinates are SVG user units (pixels) printed with two decimals ("%.2f", C
/// locale formatting as the library never calls setlocale), every piece of caller text is XML
/// escaped, non-finite samples are skipped, and a polyline with more than `max_points` (default
/// kMaxPolylinePoints = 5000) samples is decimated (see decimate_indices and timing_svg) so that
/// files of long sequences stay small and fast to render.
#include <fastlo/core/types.hpp>
#include <fastlo/eval/kitti_metric.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace fastlo::eval {

/// Which two pose-translation axes span the top-down view (0 = x, 1 = y, 2 = z).
struct PlaneAxes {
  int horizontal = 0;
  int vertical = 2;
};
/// KITTI ground truth is in the camera frame (x right, y down, z forward): top-down is x-z.
inline constexpr PlaneAxes kKittiCameraTopDown{0, 2};
/// LiDAR / ROS frames (x forward, y left, z up): top-down is x-y.
inline constexpr PlaneAxes kLidarTopDown{0, 1};

/// Above this many samples a polyline is decimated.
inline constexpr std::size_t kMaxPolylinePoints = 5000;

struct TrajectoryPlotOptions {
  PlaneAxes axes = kKittiCameraTopDown;
  int width = 800;
  int height = 800;
  std::string title;
  std::string gt_label = "ground truth";
  std::string est_label = "estimate";
  std::size_t max_points = kMaxPolylinePoints;
};

struct ErrorPlotOptions {
  int width = 900;
  int height = 360;
  std::string title;
};

struct TimingPlotOptions {
  int width = 900;
  int height = 360;
  std::string title;
  std::size_t max_points = kMaxPolylinePoints;
};

/// Summary of per-frame times (ms). Median: mean of the two middle values for even counts;
/// p99: nearest rank, the ceil(0.99 n)-th smallest. NaN when there is no finite sample.
struct TimingSummary {
  std::size_t frames = 0;
  double mean_ms = std::numeric_limits<double>::quiet_NaN();
  double median_ms = std::numeric_limits<double>::quiet_NaN();
  double p99_ms = std::numeric_limits<double>::quiet_NaN();
  double max_ms = std::numeric_limits<double>::quiet_NaN();
};

/// Escape the five XML special characters, so caller text cannot break the document.
inline std::string xml_escape(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&apos;"; break;
      default:
        // Control characters other than tab/newline are not allowed in XML 1.0.
        if (static_cast<unsigned char>(c) < 0x20 && c != '\t' && c != '\n' && c != '\r') {
          out += ' ';
        } else {
          out += c;
        }
    }
  }
  return out;
}

/// Indices kept when decimating n samples to at most max_points: every k-th sample from 0 with
/// k = ceil(n / max_points), plus the last sample so a trajectory keeps its true end. With
/// n <= max_points, all indices. The result never exceeds max_points + 1 (+1 for the end).
inline std::vector<std::size_t> decimate_indices(std::size_t n, std::size_t max_points) {
  std::vector<std::size_t> idx;
  if (n == 0) return idx;
  const std::size_t cap = std::max<std::size_t>(max_points, 2);
  const std::size_t k = n <= cap ? 1 : (n + cap - 1) / cap;
  for (std::size_t i = 0; i < n; i += k) idx.push_back(i);
  if (idx.back() != n - 1) idx.push_back(n - 1);
  return idx;
}

inline TimingSummary timing_summary(const std::vector<double>& ms) {
  std::vector<double> v;
  v.reserve(ms.size());
  for (double x : ms) {
    if (std::isfinite(x)) v.push_back(x);
  }
  TimingSummary s;
  s.frames = v.size();
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  double sum = 0.0;
  for (double x : v) sum += x;
  const std::size_t n = v.size();
  s.mean_ms = sum / static_cast<double>(n);
  s.median_ms = n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
  const auto rank = static_cast<std::size_t>(std::ceil(0.99 * static_cast<double>(n)));
  s.p99_ms = v[std::max<std::size_t>(rank, 1) - 1];
  s.max_ms = v.back();
  return s;
}

namespace detail {

inline std::string fmt(double v, const char* spec = "%.2f") {
  if (!std::isfinite(v)) v = 0.0;
  char buf[64];
  std::snprintf(buf, sizeof buf, spec, v);
  std::string s(buf);
  if (s == "-0.00") s = "0.00";
  return s;
}

/// The largest 1, 2 or 5 x 10^k not above v (v > 0).
inline double nice_floor(double v) {
  const double p = std::pow(10.0, std::floor(std::log10(v)));
  const double m = v / p;
  return (m >= 5.0 ? 5.0 : m >= 2.0 ? 2.0 : 1.0) * p;
}

/// The smallest 1, 2, 2.5, 5 x 10^k not below v (v > 0), for axis tops.
inline double nice_ceil(double v) {
  const double p = std::pow(10.0, std::floor(std::log10(v)));
  const double m = v / p;
  const double f = m <= 1.0 ? 1.0 : m <= 2.0 ? 2.0 : m <= 2.5 ? 2.5 : m <= 5.0 ? 5.0 : 10.0;
  return f * p;
}

inline void check_size(int w, int h, const char* fn) {
  if (w < 100 || h < 100) {
    throw std::invalid_argument(std::string("fastlo::eval::") + fn +
                                ": width and height must be >= 100 px");
  }
}

inline std::string svg_open(int w, int h, const std::string& title) {
  std::string s = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
  s += "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + std::to_string(w) + "\" height=\"" +
       std::to_string(h) + "\" viewBox=\"0 0 " + std::to_string(w) + " " + std::to_string(h) +
       "\" font-family=\"sans-serif\" font-size=\"12\">\n";
  if (!title.empty()) s += "<title>" + xml_escape(title) + "</title>\n";
  s += "<rect x=\"0\" y=\"0\" width=\"" + std::to_string(w) + "\" height=\"" + std::to_string(h) +
       "\" fill=\"white\"/>\n";
  if (!title.empty()) {
    s += "<text x=\"" + std::to_string(w / 2) + "\" y=\"18\" text-anchor=\"middle\" "
         "font-size=\"14\">" + xml_escape(title) + "</text>\n";
  }
  return s;
}

inline std::string text(double x, double y, const std::string& t, const char* extra = "") {
  return "<text x=\"" + fmt(x) + "\" y=\"" + fmt(y) + "\"" + extra + ">" + xml_escape(t) +
         "</text>\n";
}

inline std::string line(double x1, double y1, double x2, double y2, const char* style) {
  return "<line x1=\"" + fmt(x1) + "\" y1=\"" + fmt(y1) + "\" x2=\"" + fmt(x2) + "\" y2=\"" +
         fmt(y2) + "\" " + style + "/>\n";
}

/// A 2-D panel mapping data (x in [x0, x1], y in [0, y1]) to a pixel rectangle.
struct Panel {
  double px, py, pw, ph;  // pixel rectangle
  double x0, x1, y1;      // data range
  double X(double x) const { return px + (x - x0) / (x1 - x0) * pw; }
  double Y(double y) const { return py + ph - y / y1 * ph; }
};

/// Frame, y grid with 5 ticks, x ticks at the given values, labels.
inline std::string panel_axes(const Panel& p, const std::vector<double>& xticks,
                              const std::string& xlabel, const std::string& ylabel) {
  std::string s = "<rect x=\"" + fmt(p.px) + "\" y=\"" + fmt(p.py) + "\" width=\"" + fmt(p.pw) +
                  "\" height=\"" + fmt(p.ph) + "\" fill=\"none\" stroke=\"black\"/>\n";
  for (int i = 0; i <= 5; ++i) {
    const double v = p.y1 * i / 5.0;
    const double y = p.Y(v);
    if (i > 0 && i < 5) s += line(p.px, y, p.px + p.pw, y, "stroke=\"#dddddd\"");
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", v);
    s += text(p.px - 4, y + 4, buf, " text-anchor=\"end\"");
  }
  for (double xv : xticks) {
    const double x = p.X(xv);
    s += line(x, p.py + p.ph, x, p.py + p.ph + 4, "stroke=\"black\"");
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", xv);
    s += text(x, p.py + p.ph + 16, buf, " text-anchor=\"middle\"");
  }
  s += text(p.px + p.pw / 2, p.py + p.ph + 32, xlabel, " text-anchor=\"middle\"");
  s += "<text x=\"" + fmt(p.px - 40) + "\" y=\"" + fmt(p.py + p.ph / 2) +
       "\" text-anchor=\"middle\" transform=\"rotate(-90 " + fmt(p.px - 40) + " " +
       fmt(p.py + p.ph / 2) + ")\">" + xml_escape(ylabel) + "</text>\n";
  return s;
}

inline const char* axis_name(int a) { return a == 0 ? "x" : a == 1 ? "y" : "z"; }

}  // namespace detail

/// Top-down view of the ground truth (grey) and the estimate (red), either may be empty. Equal
/// scale on both axes, start marked by a circle and end by a square, a scale bar of 1, 2 or 5 x
/// 10^k m of about a fifth of the width. Each trajectory becomes one polyline of at most
/// max_points (+1) vertices (decimate_indices).
inline std::string trajectory_svg(const std::vector<SE3d>& gt, const std::vector<SE3d>& est,
                                  const TrajectoryPlotOptions& opt = {}) {
  detail::check_size(opt.width, opt.height, "trajectory_svg");
  const int ha = opt.axes.horizontal, va = opt.axes.vertical;
  if (ha < 0 || ha > 2 || va < 0 || va > 2 || ha == va) {
    throw std::invalid_argument("fastlo::eval::trajectory_svg: axes must be two different "
                                "indices in {0, 1, 2}");
  }
  struct Pt {
    double u, v;
  };
  auto project = [&](const std::vector<SE3d>& poses) {
    std::vector<Pt> pts;
    pts.reserve(poses.size());
    for (const SE3d& T : poses) {
      const double u = T.translation()(ha), v = T.translation()(va);
      if (std::isfinite(u) && std::isfinite(v)) pts.push_back({u, v});
    }
    return pts;
  };
  const std::vector<Pt> g = project(gt), e = project(est);
  const double W = opt.width, H = opt.height;
  std::string s = detail::svg_open(opt.width, opt.height, opt.title);
  if (g.empty() && e.empty()) {
    s += detail::text(W / 2, H / 2, "no poses", " text-anchor=\"middle\"");
    return s + "</svg>\n";
  }
  double umin = std::numeric_limits<double>::infinity(), umax = -umin, vmin = umin, vmax = -umin;
  for (const auto* pts : {&g, &e}) {
    for (const Pt& p : *pts) {
      umin = std::min(umin, p.u);
      umax = std::max(umax, p.u);
      vmin = std::min(vmin, p.v);
      vmax = std::max(vmax, p.v);
    }
  }
  const double du = std::max(umax - umin, 1e-9), dv = std::max(vmax - vmin, 1e-9);
  const double left = 20, right = 20, top = 50, bottom = 50;
  const double aw = W - left - right, ah = H - top - bottom;
  double scale = std::min(aw / du, ah / dv);
  if (umax - umin < 1e-9 && vmax - vmin < 1e-9) scale = aw / 10.0;  // a single point: 10 m wide
  const double cu = 0.5 * (umin + umax), cv = 0.5 * (vmin + vmax);
  const double cx = left + aw / 2, cy = top + ah / 2;
  auto X = [&](double u) { return cx + (u - cu) * scale; };
  auto Y = [&](double v) { return cy - (v - cv) * scale; };  // SVG y grows downwards

  auto polyline = [&](const std::vector<Pt>& pts, const char* cls, const char* color) {
    if (pts.empty()) return std::string();
    std::string p = std::string("<polyline class=\"") + cls + "\" fill=\"none\" stroke=\"" +
                    color + "\" stroke-width=\"1.5\" stroke-linejoin=\"round\" points=\"";
    bool first = true;
    for (std::size_t i : decimate_indices(pts.size(), opt.max_points)) {
      if (!first) p += ' ';
      first = false;
      p += detail::fmt(X(pts[i].u)) + "," + detail::fmt(Y(pts[i].v));
    }
    p += "\"/>\n";
    const Pt& a = pts.front();
    const Pt& b = pts.back();
    p += std::string("<circle class=\"start\" cx=\"") + detail::fmt(X(a.u)) + "\" cy=\"" +
         detail::fmt(Y(a.v)) + "\" r=\"5\" fill=\"none\" stroke=\"" + color +
         "\" stroke-width=\"2\"/>\n";
    p += std::string("<rect class=\"end\" x=\"") + detail::fmt(X(b.u) - 4) + "\" y=\"" +
         detail::fmt(Y(b.v) - 4) + "\" width=\"8\" height=\"8\" fill=\"" + color + "\"/>\n";
    return p;
  };
  constexpr const char* kGtColor = "#7f7f7f";
  constexpr const char* kEstColor = "#d62728";
  s += polyline(g, "gt", kGtColor);
  s += polyline(e, "est", kEstColor);

  // Legend (top left) and axis note.
  double ly = 38;
  if (!g.empty()) {
    s += detail::line(left, ly - 4, left + 24, ly - 4, "stroke=\"#7f7f7f\" stroke-width=\"2\"");
    s += detail::text(left + 30, ly, opt.gt_label);
  }
  if (!e.empty()) {
    const double lx = g.empty() ? left : left + 200;
    s += detail::line(lx, ly - 4, lx + 24, ly - 4, "stroke=\"#d62728\" stroke-width=\"2\"");
    s += detail::text(lx + 30, ly, opt.est_label);
  }
  s += detail::text(W - right, ly,
                    std::string(detail::axis_name(ha)) + " right, " + detail::axis_name(va) +
                        " up (m); o start, \xE2\x96\xA0 end",
                    " text-anchor=\"end\"");

  // Scale bar (bottom left).
  const double bar_m = detail::nice_floor(0.2 * aw / scale);
  const double bar_px = bar_m * scale;
  const double by = H - 22;
  s += detail::line(left, by, left + bar_px, by, "stroke=\"black\" stroke-width=\"2\"");
  s += detail::line(left, by - 5, left, by + 5, "stroke=\"black\"");
  s += detail::line(left + bar_px, by - 5, left + bar_px, by + 5, "stroke=\"black\"");
  char buf[48];
  std::snprintf(buf, sizeof buf, "%g m", bar_m);
  s += detail::text(left + bar_px + 8, by + 4, buf);
  return s + "</svg>\n";
}

/// KITTI translation error (%) and rotation error (deg/100 m) against segment length, two panels,
/// one polyline vertex and one marker per KittiMetric::per_length row.
inline std::string segment_errors_svg(const KittiMetric& m, const ErrorPlotOptions& opt = {}) {
  detail::check_size(opt.width, opt.height, "segment_errors_svg");
  const double W = opt.width, H = opt.height;
  std::string s = detail::svg_open(opt.width, opt.height, opt.title);
  const double top = 34, bottom = 44, gap = 70, left = 60, right = 16;
  const double pw = (W - left - right - gap) / 2, ph = H - top - bottom;
  if (m.per_length.empty()) {
    s += detail::text(W / 2, H / 2, "no segments", " text-anchor=\"middle\"");
    return s + "</svg>\n";
  }
  double xmax = 0.0, tmax = 0.0, rmax = 0.0;
  std::vector<double> xt;
  for (const KittiLengthRow& r : m.per_length) {
    xmax = std::max(xmax, r.length);
    if (std::isfinite(r.t_err_percent)) tmax = std::max(tmax, r.t_err_percent);
    if (std::isfinite(r.r_err_deg_per_100m)) rmax = std::max(rmax, r.r_err_deg_per_100m);
    xt.push_back(r.length);
  }
  // Do not crowd the x axis: label at most ~10 lengths.
  if (xt.size() > 10) {
    std::vector<double> few;
    for (std::size_t i : decimate_indices(xt.size(), 10)) few.push_back(xt[i]);
    xt = few;
  }
  auto panel = [&](double px, double ymax, bool rot, const std::string& ylabel,
                   const char* cls, const char* color) {
    detail::Panel p{px, top, pw, ph, 0.0, xmax * 1.05,
                    ymax > 0.0 ? detail::nice_ceil(ymax * 1.05) : 1.0};
    std::string q = detail::panel_axes(p, xt, "segment length (m)", ylabel);
    q += std::string("<polyline class=\"") + cls + "\" fill=\"none\" stroke=\"" + color +
         "\" stroke-width=\"1.5\" points=\"";
    std::string marks;
    bool first = true;
    for (const KittiLengthRow& r : m.per_length) {
      const double v = rot ? r.r_err_deg_per_100m : r.t_err_percent;
      const double x = p.X(r.length), y = p.Y(std::isfinite(v) ? v : 0.0);
      if (!first) q += ' ';
      first = false;
      q += detail::fmt(x) + "," + detail::fmt(y);
      marks += "<circle cx=\"" + detail::fmt(x) + "\" cy=\"" + detail::fmt(y) + "\" r=\"3\" fill=\"" +
               color + "\"/>\n";
    }
    q += "\"/>\n" + marks;
    return q;
  };
  s += panel(left, tmax, false, "translation error (%)", "t_err", "#1f77b4");
  s += panel(left + pw + gap, rmax, true, "rotation error (deg/100 m)", "r_err", "#d62728");
  return s + "</svg>\n";
}

/// Per-frame processing time (ms) against frame index, with dashed lines at the median and p99
/// (timing_summary). Above max_points frames, each vertex is the maximum of a bucket of
/// k = ceil(n / max_points) consecutive frames, placed at the bucket's first frame, so that
/// spikes survive decimation; the polyline then has ceil(n / k) vertices.
inline std::string timing_svg(const std::vector<double>& ms, const TimingPlotOptions& opt = {}) {
  detail::check_size(opt.width, opt.height, "timing_svg");
  const double W = opt.width, H = opt.height;
  std::string s = detail::svg_open(opt.width, opt.height, opt.title);
  const TimingSummary sum = timing_summary(ms);
  if (sum.frames == 0) {
    s += detail::text(W / 2, H / 2, "no timings", " text-anchor=\"middle\"");
    return s + "</svg>\n";
  }
  const std::size_t n = ms.size();
  const std::size_t cap = std::max<std::size_t>(opt.max_points, 2);
  const std::size_t k = n <= cap ? 1 : (n + cap - 1) / cap;
  const double top = 34, bottom = 44, left = 60, right = 16;
  const double xmax = n > 1 ? static_cast<double>(n - 1) : 1.0;
  detail::Panel p{left, top, W - left - right, H - top - bottom, 0.0, xmax,
                  sum.max_ms > 0.0 ? detail::nice_ceil(sum.max_ms * 1.05) : 1.0};
  std::vector<double> xt;
  const double step = detail::nice_floor(std::max(xmax / 5.0, 1.0));
  for (double x = 0.0; x <= xmax + 1e-9; x += step) xt.push_back(x);
  s += detail::panel_axes(p, xt, "frame", "time per frame (ms)");
  s += "<polyline class=\"timing\" fill=\"none\" stroke=\"#1f77b4\" stroke-width=\"1\" points=\"";
  bool first = true;
  for (std::size_t b = 0; b < n; b += k) {
    double v = -std::numeric_limits<double>::infinity();
    for (std::size_t i = b; i < std::min(n, b + k); ++i) {
      if (std::isfinite(ms[i])) v = std::max(v, ms[i]);
    }
    if (!std::isfinite(v)) continue;
    if (!first) s += ' ';
    first = false;
    s += detail::fmt(p.X(static_cast<double>(b))) + "," + detail::fmt(p.Y(v));
  }
  s += "\"/>\n";
  auto hline = [&](double v, const char* cls, const char* color, const char* name) {
    const double y = p.Y(v);
    std::string q = std::string("<line class=\"") + cls + "\" x1=\"" + detail::fmt(p.px) +
                    "\" y1=\"" + detail::fmt(y) + "\" x2=\"" + detail::fmt(p.px + p.pw) +
                    "\" y2=\"" + detail::fmt(y) + "\" stroke=\"" + color +
                    "\" stroke-dasharray=\"6 4\" stroke-width=\"1.5\"/>\n";
    char buf[64];
    std::snprintf(buf, sizeof buf, "%s %.3f ms", name, v);
    // A white halo keeps the label readable over the data.
    const std::string style = std::string(" text-anchor=\"end\" fill=\"") + color +
                              "\" paint-order=\"stroke\" stroke=\"white\" stroke-width=\"3\"";
    return q + detail::text(p.px + p.pw - 4, y - 4, buf, style.c_str());
  };
  s += hline(sum.median_ms, "median", "#000000", "median");
  s += hline(sum.p99_ms, "p99", "#d62728", "p99");
  return s + "</svg>\n";
}

}  // namespace fastlo::eval
