// SPDX-License-Identifier: MIT
// fastlo_eval: score an estimated trajectory against ground truth.
//
//   fastlo_eval --gt GT.txt --est EST.txt [--format kitti|kitti-indexed|tum] [--lengths 100,200]
//               [--plot traj.svg] [--plot-errors errors.svg] [--verbose]
//
// Prints one line: t_err=<%> r_err=<deg/100m> segments=<n> ate=<m> rpe_t=<m> rpe_r=<deg>.
// t_err/r_err: the official KITTI metric (devkit-exact). ate: RMSE after an SE(3) alignment
// (--align). rpe: RMSE over --delta frames. Formats:
//   kitti          both files 12 numbers a line; line i of each is frame i (same count required)
//   kitti-indexed  GT plain KITTI (line i = frame i); estimate "<frame> <12 numbers>"; matched by
//                  frame; a KITTI segment counts only when the estimate has both its endpoints
//   tum            both "t x y z qx qy qz qw"; matched by nearest stamp within --max-dt; the GT
//                  file's poses are the frames of the segment metric, as for kitti-indexed
// Errors (unreadable or malformed files, mismatched lengths): "fastlo_eval: <path>: <problem>",
// exit code 1; command-line usage errors exit with 2. Too short for any segment: the line shows
// segments=0 and nan, a note on stderr suggests --lengths, exit code 0.
#include <fastlo/eval/ate.hpp>
#include <fastlo/eval/kitti_metric.hpp>
#include <fastlo/eval/matching.hpp>
#include <fastlo/eval/plot.hpp>
#include <fastlo/io/trajectory.hpp>

#include <CLI/CLI.hpp>

#include <cstdio>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

namespace ev = fastlo::eval;

struct Failure {
  std::string path, problem;
};

[[noreturn]] void fail(const std::string& path, const std::string& problem) {
  throw Failure{path, problem};
}

void write_text(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  if (!out.good()) fail(path, "cannot write the file");
}

template <class T>
const std::vector<T>& non_empty(const std::vector<T>& v, const std::string& path) {
  if (v.empty()) fail(path, "no poses (empty file)");
  return v;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"fastlo_eval: KITTI metric, ATE and RPE of an estimated trajectory"};
  std::string gt_path, est_path, format = "kitti", plot_path, errors_path, align = "se3",
                                 precision = "devkit", axes;
  std::vector<double> lengths = ev::kitti_lengths();
  double max_dt = 0.02;
  int delta = 1;
  bool verbose = false;
  app.add_option("--gt", gt_path, "ground-truth trajectory")->required();
  app.add_option("--est", est_path, "estimated trajectory")->required();
  app.add_option("--format", format, "file format")
      ->check(CLI::IsMember({"kitti", "kitti-indexed", "tum"}));
  app.add_option("--lengths", lengths, "KITTI segment lengths in m (default 100,...,800)")
      ->delimiter(',')
      ->check(CLI::Range(0.001, 1e6));
  app.add_option("--plot", plot_path, "write a top-down trajectory SVG");
  app.add_option("--plot-errors", errors_path, "write an error-vs-length SVG");
  app.add_option("--plot-axes", axes, "top-down axes (default xz for KITTI, xy for TUM)")
      ->check(CLI::IsMember({"xz", "xy"}));
  app.add_option("--align", align, "alignment for ATE and the plot")
      ->check(CLI::IsMember({"se3", "sim3", "none"}));
  app.add_option("--delta", delta, "RPE frame offset")->check(CLI::Range(1, 1000000));
  app.add_option("--max-dt", max_dt, "TUM stamp matching tolerance (s)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--precision", precision, "segment error rounding: devkit (official) or double")
      ->check(CLI::IsMember({"devkit", "double"}));
  app.add_flag("--verbose", verbose, "also print one row per segment length");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;  // --help: 0; usage errors: 2 (file problems are 1)
  }

  try {
    std::vector<fastlo::SE3d> gt;
    ev::PosePairs pairs;
    try {
      if (format == "tum") {
        const auto g = fastlo::io::read_tum(gt_path);
        const auto e = fastlo::io::read_tum(est_path);
        non_empty(g, gt_path);
        non_empty(e, est_path);
        for (const auto& s : g) gt.push_back(s.pose);
        pairs = ev::match_by_stamp(g, e, max_dt);
      } else {
        gt = fastlo::io::read_kitti_poses(gt_path);
        non_empty(gt, gt_path);
        if (format == "kitti") {
          const auto e = fastlo::io::read_kitti_poses(est_path);
          non_empty(e, est_path);
          if (e.size() != gt.size()) {
            fail(est_path, "has " + std::to_string(e.size()) + " poses but the ground truth " +
                               gt_path + " has " + std::to_string(gt.size()));
          }
          pairs = ev::pair_all(gt, e);
        } else {
          pairs = ev::match_by_index(gt, non_empty(fastlo::io::read_kitti_indexed_poses(est_path),
                                                   est_path));
        }
      }
    } catch (const std::invalid_argument& e) {  // matching: the estimate does not fit the GT
      std::string msg = e.what();
      if (msg.rfind("fastlo::eval::", 0) == 0 && msg.find(": ") != std::string::npos) {
        msg = msg.substr(msg.find(": ") + 2);
      }
      fail(est_path, msg);
    }
    if (pairs.empty()) fail(est_path, "no pose matches the ground truth (check --max-dt)");

    const auto prec = precision == "double" ? ev::KittiPrecision::kDouble
                                            : ev::KittiPrecision::kDevkit;
    const ev::KittiMetric km =
        ev::kitti_metric(ev::kitti_segment_errors(gt, pairs, lengths, 10, prec));
    const ev::Alignment mode = align == "sim3"   ? ev::Alignment::kSim3
                               : align == "none" ? ev::Alignment::kNone
                                                 : ev::Alignment::kSE3;
    const ev::AteResult a = ev::ate(pairs, mode);
    const ev::RpeResult r = ev::rpe(pairs, delta, a.alignment.scale);

    std::printf("t_err=%.6f r_err=%.6f segments=%zu ate=%.6f rpe_t=%.6f rpe_r=%.6f\n",
                km.t_err_percent, km.r_err_deg_per_100m, km.segments, a.rmse, r.trans_rmse_m,
                r.rot_rmse_deg);
    if (verbose) {
      for (const auto& row : km.per_length) {
        std::printf("length=%g segments=%zu t_err=%.6f r_err=%.6f\n", row.length, row.segments,
                    row.t_err_percent, row.r_err_deg_per_100m);
      }
      std::printf("matched=%zu unmatched=%zu ate_mean=%.6f ate_median=%.6f ate_max=%.6f "
                  "scale=%.6f rpe_pairs=%zu\n",
                  pairs.size(), pairs.unmatched, a.mean, a.median, a.max, a.alignment.scale,
                  r.count);
    }
    if (km.segments == 0) {
      const std::vector<float> d = ev::kitti_trajectory_distances(gt);
      std::fprintf(stderr,
                   "fastlo_eval: %s: no segment of the requested lengths fits in the ground "
                   "truth (path length %.1f m); try e.g. --lengths 10,20,30,40,50,60,70,80\n",
                   gt_path.c_str(), d.empty() ? 0.0 : static_cast<double>(d.back()));
    }

    if (!plot_path.empty()) {
      ev::TrajectoryPlotOptions opt;
      const bool xy = axes.empty() ? format == "tum" : axes == "xy";
      opt.axes = xy ? ev::kLidarTopDown : ev::kKittiCameraTopDown;
      opt.title = est_path;
      std::vector<fastlo::SE3d> est_aligned;
      for (const auto& p : pairs.est) est_aligned.push_back(ev::apply_alignment(a.alignment, p));
      write_text(plot_path, ev::trajectory_svg(gt, est_aligned, opt));
    }
    if (!errors_path.empty()) {
      ev::ErrorPlotOptions opt;
      opt.title = est_path;
      write_text(errors_path, ev::segment_errors_svg(km, opt));
    }
  } catch (const Failure& f) {
    std::fprintf(stderr, "fastlo_eval: %s: %s\n", f.path.c_str(), f.problem.c_str());
    return 1;
  } catch (const fastlo::io::IoError& e) {  // already "<path>: <problem>"
    std::fprintf(stderr, "fastlo_eval: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fastlo_eval: %s: %s\n", est_path.c_str(), e.what());
    return 1;
  }
  return 0;
}
