// SPDX-License-Identifier: MIT
// SVG output: well-formed XML, escaped text, polyline vertex counts, decimation, axis-equal.
#include <fastlo/eval/kitti_metric.hpp>
#include <fastlo/eval/plot.hpp>

#include <fastlo/io/trajectory.hpp>

#include <catch2/catch.hpp>
#include <test_data.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace {

using fastlo::SE3d;
using fastlo::Vec3d;

/// A small XML well-formedness checker: one root element, balanced and properly nested tags,
/// quoted unique attributes, no raw '<' in text or attributes, only valid entity references.
/// Returns an empty string when well-formed, else what is wrong and where.
struct XmlElement {
  std::string name;
  std::map<std::string, std::string> attrs;
};

bool valid_entity(const std::string& s, std::size_t amp, std::size_t* end) {
  const std::size_t semi = s.find(';', amp);
  if (semi == std::string::npos || semi - amp > 10) return false;
  const std::string ent = s.substr(amp + 1, semi - amp - 1);
  static const char* kNamed[] = {"amp", "lt", "gt", "quot", "apos"};
  bool ok = std::any_of(std::begin(kNamed), std::end(kNamed), [&](const char* n) { return ent == n; });
  if (!ok && ent.size() > 1 && ent[0] == '#') {
    ok = std::all_of(ent.begin() + 1, ent.end(), [](char c) { return std::isdigit(static_cast<unsigned char>(c)); });
  }
  *end = semi;
  return ok;
}

bool is_name_char(char c) {
  return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == ':' || c == '.';
}

std::string check_xml(const std::string& s, std::vector<XmlElement>* elements = nullptr) {
  std::vector<std::string> stack;
  std::size_t i = 0;
  int roots = 0;
  auto where = [&](std::size_t at) { return " at byte " + std::to_string(at); };
  while (i < s.size()) {
    if (s[i] != '<') {
      if (s[i] == '&') {
        std::size_t e = 0;
        if (!valid_entity(s, i, &e)) return "bad entity in text" + where(i);
        i = e + 1;
        continue;
      }
      if (stack.empty() && !std::isspace(static_cast<unsigned char>(s[i]))) {
        return "text outside the root" + where(i);
      }
      ++i;
      continue;
    }
    if (s.compare(i, 5, "<?xml") == 0) {
      if (i != 0) return "XML declaration not at the start" + where(i);
      const std::size_t e = s.find("?>", i);
      if (e == std::string::npos) return "unterminated declaration";
      i = e + 2;
      continue;
    }
    if (s.compare(i, 4, "<!--") == 0) {
      const std::size_t e = s.find("-->", i);
      if (e == std::string::npos) return "unterminated comment";
      i = e + 3;
      continue;
    }
    const bool closing = i + 1 < s.size() && s[i + 1] == '/';
    std::size_t j = i + (closing ? 2 : 1);
    const std::size_t name_start = j;
    while (j < s.size() && is_name_char(s[j])) ++j;
    const std::string name = s.substr(name_start, j - name_start);
    if (name.empty()) return "empty tag name" + where(i);
    if (closing) {
      while (j < s.size() && std::isspace(static_cast<unsigned char>(s[j]))) ++j;
      if (j >= s.size() || s[j] != '>') return "bad closing tag" + where(i);
      if (stack.empty() || stack.back() != name) return "mismatched </" + name + ">" + where(i);
      stack.pop_back();
      i = j + 1;
      continue;
    }
    XmlElement el{name, {}};
    bool self_close = false;
    for (;;) {
      while (j < s.size() && std::isspace(static_cast<unsigned char>(s[j]))) ++j;
      if (j >= s.size()) return "unterminated tag <" + name + where(i);
      if (s[j] == '>') {
        ++j;
        break;
      }
      if (s[j] == '/') {
        if (j + 1 >= s.size() || s[j + 1] != '>') return "bad '/' in tag" + where(j);
        self_close = true;
        j += 2;
        break;
      }
      const std::size_t an = j;
      while (j < s.size() && is_name_char(s[j])) ++j;
      const std::string attr = s.substr(an, j - an);
      if (attr.empty()) return "bad attribute in <" + name + ">" + where(j);
      if (j >= s.size() || s[j] != '=') return "attribute without '='" + where(j);
      ++j;
      if (j >= s.size() || (s[j] != '"' && s[j] != '\'')) return "unquoted attribute" + where(j);
      const char q = s[j++];
      const std::size_t vs = j;
      while (j < s.size() && s[j] != q) {
        if (s[j] == '<') return "'<' in attribute" + where(j);
        if (s[j] == '&') {
          std::size_t e = 0;
          if (!valid_entity(s, j, &e)) return "bad entity in attribute" + where(j);
          j = e;
        }
        ++j;
      }
      if (j >= s.size()) return "unterminated attribute" + where(vs);
      if (el.attrs.count(attr)) return "duplicate attribute " + attr + where(an);
      el.attrs[attr] = s.substr(vs, j - vs);
      ++j;
    }
    if (stack.empty()) {
      if (++roots > 1) return "more than one root element" + where(i);
    }
    if (elements) elements->push_back(el);
    if (!self_close) stack.push_back(name);
    i = j;
  }
  if (!stack.empty()) return "unclosed <" + stack.back() + ">";
  if (roots != 1) return "no root element";
  return {};
}

struct Pt {
  double x, y;
};

/// The vertices of the polyline with the given class (empty when absent).
std::vector<Pt> polyline(const std::vector<XmlElement>& els, const std::string& cls) {
  for (const auto& e : els) {
    if (e.name != "polyline") continue;
    auto c = e.attrs.find("class");
    if (c == e.attrs.end() || c->second != cls) continue;
    std::vector<Pt> pts;
    std::istringstream ss(e.attrs.at("points"));
    std::string tok;
    while (ss >> tok) {
      const auto comma = tok.find(',');
      REQUIRE(comma != std::string::npos);
      pts.push_back({std::stod(tok.substr(0, comma)), std::stod(tok.substr(comma + 1))});
    }
    return pts;
  }
  return {};
}

std::size_t count(const std::vector<XmlElement>& els, const std::string& name) {
  return static_cast<std::size_t>(
      std::count_if(els.begin(), els.end(), [&](const XmlElement& e) { return e.name == name; }));
}

/// KITTI pose files through the library's reader (tested in io_trajectory.cpp).
std::vector<SE3d> read_kitti(const std::filesystem::path& p) { return fastlo::io::read_kitti_poses(p); }

std::vector<SE3d> path_xz(std::size_t n, double sx, double sz) {
  std::vector<SE3d> v;
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / static_cast<double>(n - 1);
    SE3d T = SE3d::Identity();
    T.translation() = Vec3d(sx * t, 0.0, sz * t * t);
    v.push_back(T);
  }
  return v;
}

std::pair<double, double> extent(const std::vector<Pt>& pts) {
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (const Pt& p : pts) {
    x0 = std::min(x0, p.x);
    x1 = std::max(x1, p.x);
    y0 = std::min(y0, p.y);
    y1 = std::max(y1, p.y);
  }
  return {x1 - x0, y1 - y0};
}

}  // namespace

TEST_CASE("The XML checker itself rejects broken documents", "[eval][plot]") {
  CHECK(check_xml("<svg><g></g></svg>").empty());
  CHECK(check_xml("<?xml version=\"1.0\"?>\n<svg a='1' b=\"&amp;\"/>\n").empty());
  CHECK_FALSE(check_xml("<svg><g></svg>").empty());
  CHECK_FALSE(check_xml("<svg a=1/>").empty());
  CHECK_FALSE(check_xml("<svg a=\"x<y\"/>").empty());
  CHECK_FALSE(check_xml("<svg>a & b</svg>").empty());
  CHECK_FALSE(check_xml("<svg/><svg/>").empty());
  CHECK_FALSE(check_xml("<svg a=\"1\" a=\"2\"/>").empty());
}

TEST_CASE("xml_escape and decimate_indices", "[eval][plot]") {
  CHECK(fastlo::eval::xml_escape("a<b & \"c\" 'd'>") ==
        "a&lt;b &amp; &quot;c&quot; &apos;d&apos;&gt;");
  CHECK(fastlo::eval::xml_escape(std::string("x\x01y")) == "x y");
  CHECK(fastlo::eval::decimate_indices(0, 5000).empty());
  CHECK(fastlo::eval::decimate_indices(5000, 5000).size() == 5000);
  // 5001 > 5000: k = 2, indices 0, 2, ..., 5000.
  const auto d = fastlo::eval::decimate_indices(5001, 5000);
  CHECK(d.size() == 2501);
  CHECK(d.back() == 5000);
  // 10002: k = 3, 0, 3, ..., 9999 (3334 points) plus the end 10001.
  const auto e = fastlo::eval::decimate_indices(10002, 5000);
  CHECK(e.size() == 3335);
  CHECK(e[e.size() - 2] == 9999);
  CHECK(e.back() == 10001);
}

TEST_CASE("Trajectory SVG: well-formed, one vertex per pose, escaped title", "[eval][plot]") {
  FASTLO_REQUIRE_DATA(p, "kitti/gt_poses/00.txt");
  const auto gt = read_kitti(p);
  REQUIRE(gt.size() == 4541);
  std::vector<SE3d> est = gt;
  for (std::size_t i = 0; i < est.size(); ++i) est[i].translation() *= 1.02;  // 2 % scale drift
  fastlo::eval::TrajectoryPlotOptions opt;
  opt.title = "seq <00> & \"drift\"";
  opt.est_label = "fastlo's <est>";
  const std::string svg = fastlo::eval::trajectory_svg(gt, est, opt);
  std::vector<XmlElement> els;
  REQUIRE(check_xml(svg, &els).empty());
  CHECK(svg.find("seq &lt;00&gt; &amp; &quot;drift&quot;") != std::string::npos);
  CHECK(svg.find("<00>") == std::string::npos);
  const auto g = polyline(els, "gt"), e = polyline(els, "est");
  CHECK(g.size() == 4541);
  CHECK(e.size() == 4541);
  CHECK(count(els, "polyline") == 2);
  // Start and end marks for each trajectory.
  CHECK(count(els, "circle") == 2);
  // Every vertex lies inside the canvas.
  for (const auto* pts : {&g, &e}) {
    for (const Pt& q : *pts) {
      CHECK(q.x >= 0.0);
      CHECK(q.x <= 800.0);
      CHECK(q.y >= 0.0);
      CHECK(q.y <= 800.0);
    }
  }
  // Compact: two decimals per coordinate.
  CHECK(svg.size() < 2 * 4541 * 16 + 4000);

  std::ofstream(fastlo_test::tmp_dir("eval_plot") / "traj00.svg") << svg;
}

TEST_CASE("Trajectory SVG: decimation, axis-equal, axis choice, optional inputs",
          "[eval][plot]") {
  // 12001 poses: k = ceil(12001 / 5000) = 3, vertices 0, 3, ..., 12000 -> 4001.
  const auto big = path_xz(12001, 100.0, 50.0);
  std::vector<XmlElement> els;
  const std::string svg = fastlo::eval::trajectory_svg(big, {});
  REQUIRE(check_xml(svg, &els).empty());
  const auto g = polyline(els, "gt");
  CHECK(g.size() == 4001);
  CHECK(polyline(els, "est").empty());
  CHECK(count(els, "polyline") == 1);

  // Axis-equal: a 100 m x 50 m path spans twice as many pixels across as up.
  const auto [w, h] = extent(g);
  CHECK(w / h == Approx(2.0).epsilon(1e-3));
  // The vertical axis points up: z grows, so SVG y falls towards the end.
  CHECK(g.back().y < g.front().y);

  // A larger max_points keeps every pose.
  fastlo::eval::TrajectoryPlotOptions all;
  all.max_points = 20000;
  els.clear();
  REQUIRE(check_xml(fastlo::eval::trajectory_svg({}, big, all), &els).empty());
  CHECK(polyline(els, "est").size() == 12001);

  // LiDAR frame: a path along y is a vertical line in the x-y view, a point in the x-z view.
  std::vector<SE3d> along_y;
  for (int i = 0; i < 50; ++i) {
    SE3d T = SE3d::Identity();
    T.translation() = Vec3d(0.0, i, 0.0);
    along_y.push_back(T);
  }
  fastlo::eval::TrajectoryPlotOptions lidar;
  lidar.axes = fastlo::eval::kLidarTopDown;
  els.clear();
  REQUIRE(check_xml(fastlo::eval::trajectory_svg(along_y, {}, lidar), &els).empty());
  const auto ly = polyline(els, "gt");
  REQUIRE(ly.size() == 50);
  CHECK(extent(ly).first < 0.01);
  CHECK(extent(ly).second > 500.0);
  els.clear();
  REQUIRE(check_xml(fastlo::eval::trajectory_svg(along_y, {}), &els).empty());
  CHECK(extent(polyline(els, "gt")).second < 0.01);

  // Nothing to draw is still a valid document; bad options throw.
  els.clear();
  REQUIRE(check_xml(fastlo::eval::trajectory_svg({}, {}), &els).empty());
  CHECK(count(els, "polyline") == 0);
  fastlo::eval::TrajectoryPlotOptions bad;
  bad.axes = {1, 1};
  CHECK_THROWS_AS(fastlo::eval::trajectory_svg(big, {}, bad), std::invalid_argument);
}

TEST_CASE("Segment-error SVG: two panels with one vertex per length", "[eval][plot]") {
  FASTLO_REQUIRE_DATA(gtp, "kitti/gt_poses/09.txt");
  FASTLO_REQUIRE_DATA(estp, "kitti/metric_fixtures/est_09.txt");
  const auto m = fastlo::eval::kitti_metric(
      fastlo::eval::kitti_segment_errors(read_kitti(gtp), read_kitti(estp)));
  REQUIRE(m.per_length.size() == 8);
  fastlo::eval::ErrorPlotOptions opt;
  opt.title = "09 <est>";
  const std::string svg = fastlo::eval::segment_errors_svg(m, opt);
  std::vector<XmlElement> els;
  REQUIRE(check_xml(svg, &els).empty());
  const auto t = polyline(els, "t_err"), r = polyline(els, "r_err");
  CHECK(t.size() == 8);
  CHECK(r.size() == 8);
  CHECK(count(els, "circle") == 16);
  // Lengths increase left to right; the larger error is drawn higher (smaller SVG y).
  for (std::size_t i = 1; i < 8; ++i) CHECK(t[i].x > t[i - 1].x);
  for (std::size_t i = 1; i < 8; ++i) {
    const bool higher = m.per_length[i].t_err_percent > m.per_length[i - 1].t_err_percent;
    CHECK((t[i].y < t[i - 1].y) == higher);
  }
  // The two panels do not overlap.
  CHECK(r.front().x > t.back().x);
  std::ofstream(fastlo_test::tmp_dir("eval_plot_err") / "errors09.svg") << svg;

  els.clear();
  REQUIRE(check_xml(fastlo::eval::segment_errors_svg(fastlo::eval::KittiMetric{}), &els).empty());
  CHECK(count(els, "polyline") == 0);
}

TEST_CASE("Timing SVG and summary: median and p99 marked, spikes survive decimation",
          "[eval][plot]") {
  std::vector<double> ms;
  for (int i = 1; i <= 100; ++i) ms.push_back(i);
  const auto s = fastlo::eval::timing_summary(ms);
  CHECK(s.frames == 100);
  CHECK(s.median_ms == 50.5);
  CHECK(s.p99_ms == 99.0);
  CHECK(s.max_ms == 100.0);
  CHECK(s.mean_ms == 50.5);
  ms.push_back(std::nan(""));
  CHECK(fastlo::eval::timing_summary(ms).frames == 100);  // NaN skipped
  CHECK(fastlo::eval::timing_summary({3.0, 1.0, 2.0}).median_ms == 2.0);
  CHECK(std::isnan(fastlo::eval::timing_summary({}).median_ms));

  // 12000 frames of 2 ms with one 9 ms spike at frame 7001.
  std::vector<double> flat(12000, 2.0);
  flat[17] = 1.0;
  std::vector<double> spiky = flat;
  spiky[7001] = 9.0;
  std::vector<XmlElement> els;
  const std::string svg = fastlo::eval::timing_svg(spiky, {900, 360, "times & <ms>", 5000});
  REQUIRE(check_xml(svg, &els).empty());
  const auto pts = polyline(els, "timing");
  CHECK(pts.size() == 4000);  // k = 3 -> ceil(12000 / 3)
  const auto top = std::min_element(pts.begin(), pts.end(),
                                    [](const Pt& a, const Pt& b) { return a.y < b.y; });
  const auto bottom = std::max_element(pts.begin(), pts.end(),
                                       [](const Pt& a, const Pt& b) { return a.y < b.y; });
  CHECK(top - pts.begin() == 7001 / 3);   // the spike's bucket
  CHECK(bottom->y > top->y + 100.0);      // drawn well above the 2 ms floor
  // Median and p99 lines (both 2 ms here) are present, labelled with their values.
  CHECK(count(els, "line") >= 2);
  CHECK(svg.find("median 2.000 ms") != std::string::npos);
  CHECK(svg.find("p99 2.000 ms") != std::string::npos);
  CHECK(svg.find("times &amp; &lt;ms&gt;") != std::string::npos);

  els.clear();
  REQUIRE(check_xml(fastlo::eval::timing_svg(std::vector<double>(300, 1.5)), &els).empty());
  CHECK(polyline(els, "timing").size() == 300);
  els.clear();
  REQUIRE(check_xml(fastlo::eval::timing_svg({}), &els).empty());
  CHECK(count(els, "polyline") == 0);
}
