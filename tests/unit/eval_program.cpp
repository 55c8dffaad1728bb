// SPDX-License-Identifier: MIT
// The fastlo_eval program end to end: its one output line against the library, its formats, and
// its one-line errors with exit code 1. Skips when the example has not been built.
#include <fastlo/eval/kitti_metric.hpp>

#include <catch2/catch.hpp>
#include <test_data.hpp>

#include <sys/wait.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;
using fastlo::SE3d;

struct Run {
  int code = -1;
  std::string out, err;
};

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

fs::path program() { return fs::path(FASTLO_EXAMPLES_BIN_DIR) / "fastlo_eval"; }

Run run(const std::string& args, const fs::path& dir) {
  const std::string cmd = "\"" + program().string() + "\" " + args + " >\"" +
                          (dir / "out.txt").string() + "\" 2>\"" + (dir / "err.txt").string() +
                          "\"";
  const int status = std::system(cmd.c_str());
  Run r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = slurp(dir / "out.txt");
  r.err = slurp(dir / "err.txt");
  return r;
}

/// "k=v k=v ..." of the first line.
std::map<std::string, std::string> fields(const std::string& line) {
  std::map<std::string, std::string> m;
  std::istringstream ss(line.substr(0, line.find('\n')));
  std::string tok;
  while (ss >> tok) {
    const auto eq = tok.find('=');
    if (eq != std::string::npos) m[tok.substr(0, eq)] = tok.substr(eq + 1);
  }
  return m;
}

std::vector<std::string> lines_of(const fs::path& p) {
  std::ifstream in(p);
  std::vector<std::string> v;
  std::string l;
  while (std::getline(in, l)) v.push_back(l);
  return v;
}

std::vector<SE3d> read_kitti(const fs::path& p) {
  std::vector<SE3d> out;
  for (const auto& l : lines_of(p)) {
    std::istringstream ss(l);
    SE3d T = SE3d::Identity();
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 4; ++c) ss >> T.matrix()(r, c);
    }
    out.push_back(T);
  }
  return out;
}

void write_tum(const fs::path& p, const std::vector<SE3d>& poses, int drop_every) {
  std::FILE* f = std::fopen(p.string().c_str(), "w");
  REQUIRE(f != nullptr);
  for (std::size_t i = 0; i < poses.size(); ++i) {
    if (drop_every > 0 && i % static_cast<std::size_t>(drop_every) ==
                              static_cast<std::size_t>(drop_every - 1)) {
      continue;
    }
    Eigen::Quaterniond q(Eigen::Matrix3d(poses[i].linear()));
    q.normalize();
    const auto t = poses[i].translation();
    std::fprintf(f, "%.6f %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n",
                 1000.0 + 0.1 * static_cast<double>(i), t.x(), t.y(), t.z(), q.x(), q.y(), q.z(),
                 q.w());
  }
  std::fclose(f);
}

#define FASTLO_REQUIRE_PROGRAM()                                                   \
  if (!fs::exists(program())) {                                                    \
    WARN("SKIPPED: " << program() << " not built (cmake --build ... --target fastlo_eval)"); \
    return;                                                                        \
  }

}  // namespace

TEST_CASE("fastlo_eval prints the library's KITTI metric in one line", "[eval][program]") {
  FASTLO_REQUIRE_PROGRAM();
  FASTLO_REQUIRE_DATA(gt, "kitti/gt_poses/09.txt");
  FASTLO_REQUIRE_DATA(est, "kitti/metric_fixtures/est_09.txt");
  const auto dir = fastlo_test::tmp_dir("eval_program_kitti");
  const Run r = run("--gt \"" + gt.string() + "\" --est \"" + est.string() + "\" --plot \"" +
                        (dir / "t.svg").string() + "\" --plot-errors \"" +
                        (dir / "e.svg").string() + "\"",
                    dir);
  REQUIRE(r.code == 0);
  CHECK(r.err.empty());
  // Exactly one line, with the six fields in order.
  REQUIRE(std::count(r.out.begin(), r.out.end(), '\n') == 1);
  CHECK(r.out.rfind("t_err=", 0) == 0);
  const std::vector<std::string> order = {"t_err=", " r_err=", " segments=", " ate=", " rpe_t=",
                                          " rpe_r="};
  std::size_t at = 0;
  for (const auto& key : order) {
    const auto p = r.out.find(key, at);
    CHECK(p != std::string::npos);
    at = p;
  }
  const auto f = fields(r.out);
  CHECK(f.at("segments") == "958");
  CHECK(std::stod(f.at("t_err")) == Approx(2.606842942).epsilon(1e-6));
  CHECK(std::stod(f.at("r_err")) == Approx(0.287709457).epsilon(1e-5));
  CHECK(std::stod(f.at("ate")) > 0.0);
  const std::string svg = slurp(dir / "t.svg");
  CHECK(svg.find("<svg") != std::string::npos);
  CHECK(svg.find("</svg>") != std::string::npos);
  CHECK(slurp(dir / "e.svg").find("class=\"t_err\"") != std::string::npos);

  // --verbose adds one row per length.
  const Run v = run("--gt \"" + gt.string() + "\" --est \"" + est.string() + "\" --verbose", dir);
  REQUIRE(v.code == 0);
  CHECK(std::count(v.out.begin(), v.out.end(), '\n') >= 9);
  CHECK(v.out.find("length=800 segments=86") != std::string::npos);
}

TEST_CASE("fastlo_eval: indexed and TUM estimates with gaps", "[eval][program]") {
  FASTLO_REQUIRE_PROGRAM();
  FASTLO_REQUIRE_DATA(gt, "kitti/gt_poses/09.txt");
  FASTLO_REQUIRE_DATA(est, "kitti/metric_fixtures/est_09.txt");
  const auto dir = fastlo_test::tmp_dir("eval_program_formats");
  // Thinned indexed copy: every 7th line dropped, exact text kept after the index.
  const auto est_lines = lines_of(est);
  {
    std::ofstream out(dir / "idx.txt");
    for (std::size_t i = 0; i < est_lines.size(); ++i) {
      if (i % 7 != 6) out << i << ' ' << est_lines[i] << '\n';
    }
  }
  const auto g = read_kitti(gt), e = read_kitti(est);
  const auto full = fastlo::eval::kitti_segment_errors(g, e);
  std::vector<fastlo::eval::SegmentError> kept;
  for (const auto& s : full) {
    if (s.first_frame % 7 != 6 && s.last_frame % 7 != 6) kept.push_back(s);
  }
  const auto mk = fastlo::eval::kitti_metric(kept);

  const Run ri = run("--gt \"" + gt.string() + "\" --est \"" + (dir / "idx.txt").string() +
                         "\" --format kitti-indexed",
                     dir);
  REQUIRE(ri.code == 0);
  const auto fi = fields(ri.out);
  CHECK(std::stoul(fi.at("segments")) == kept.size());
  CHECK(std::stod(fi.at("t_err")) == Approx(mk.t_err_percent).epsilon(1e-6));

  write_tum(dir / "gt.tum", g, 0);
  write_tum(dir / "est.tum", e, 7);
  const Run rt = run("--gt \"" + (dir / "gt.tum").string() + "\" --est \"" +
                         (dir / "est.tum").string() + "\" --format tum",
                     dir);
  REQUIRE(rt.code == 0);
  const auto ft = fields(rt.out);
  CHECK(ft.at("segments") == fi.at("segments"));
  CHECK(std::stod(ft.at("t_err")) == Approx(std::stod(fi.at("t_err"))).epsilon(1e-5));
  CHECK(std::stod(ft.at("ate")) == Approx(std::stod(fi.at("ate"))).epsilon(1e-5));
}

TEST_CASE("fastlo_eval: one-line errors with exit code 1", "[eval][program]") {
  FASTLO_REQUIRE_PROGRAM();
  FASTLO_REQUIRE_DATA(gt09, "kitti/gt_poses/09.txt");
  FASTLO_REQUIRE_DATA(gt10, "kitti/gt_poses/10.txt");
  const auto dir = fastlo_test::tmp_dir("eval_program_errors");
  auto expect_error = [&](const std::string& args, const fs::path& culprit) {
    const Run r = run(args, dir);
    INFO(args << "\nstderr: " << r.err);
    CHECK(r.code == 1);
    CHECK(r.out.empty());
    CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
    CHECK(r.err.rfind("fastlo_eval: " + culprit.string() + ": ", 0) == 0);
  };
  // Mismatched lengths (plain KITTI).
  expect_error("--gt \"" + gt09.string() + "\" --est \"" + gt10.string() + "\"", gt10);
  // Empty file.
  std::ofstream(dir / "empty.txt").close();
  expect_error("--gt \"" + gt09.string() + "\" --est \"" + (dir / "empty.txt").string() + "\"",
               dir / "empty.txt");
  // Malformed line.
  std::ofstream(dir / "bad.txt") << "1 0 0 0 0 1 0 0 0 0 1\n";
  expect_error("--gt \"" + (dir / "bad.txt").string() + "\" --est \"" + gt09.string() + "\"",
               dir / "bad.txt");
  // Missing file.
  expect_error("--gt \"" + (dir / "nope.txt").string() + "\" --est \"" + gt09.string() + "\"",
               dir / "nope.txt");
  // Indexed estimate with a frame beyond the ground truth.
  std::ofstream(dir / "far.txt") << "99999 1 0 0 0 0 1 0 0 0 0 1 0\n";
  expect_error("--gt \"" + gt09.string() + "\" --est \"" + (dir / "far.txt").string() +
                   "\" --format kitti-indexed",
               dir / "far.txt");
}

TEST_CASE("fastlo_eval: a sequence too short for 100 m segments says so", "[eval][program]") {
  FASTLO_REQUIRE_PROGRAM();
  FASTLO_REQUIRE_DATA(gt04, "kitti/gt_poses/04.txt");
  const auto dir = fastlo_test::tmp_dir("eval_program_short");
  {
    const auto l = lines_of(gt04);
    std::ofstream out(dir / "short.txt");
    for (std::size_t i = 0; i < 50; ++i) out << l[i] << '\n';
  }
  const std::string args =
      "--gt \"" + (dir / "short.txt").string() + "\" --est \"" + (dir / "short.txt").string() + "\"";
  const Run r = run(args, dir);
  CHECK(r.code == 0);
  CHECK(fields(r.out).at("segments") == "0");
  CHECK(r.err.find("--lengths") != std::string::npos);
  const Run s = run(args + " --lengths 10,20,30", dir);
  CHECK(s.code == 0);
  CHECK(std::stoul(fields(s.out).at("segments")) > 0);
  CHECK(std::stod(fields(s.out).at("t_err")) == 0.0);
  CHECK(s.err.empty());
}
