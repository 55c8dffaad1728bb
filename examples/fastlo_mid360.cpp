// SPDX-License-Identifier: MIT
// fastlo_mid360: LiDAR odometry on a directory of scans (Livox MID360 defaults).
//
//   fastlo_mid360 <scan_dir> [--config mid360.yaml] [-o out_prefix]
//                 [--correspondence surfel|kdtree] [--kernel pko|huber|...]
//                 [--loop-closure off|scancontext|iris] [--max-frames N]
//                 [--plot-trajectory f.svg] [--plot-timing f.svg] [--map-out map.ply] [--quiet]
//                 [--print-config]
//
// <scan_dir> holds one .ply or .pcd file per scan (binary or ascii, any mix), processed in name
// order and read as x y z [intensity] [time]. Writes <out_prefix>.tum (t x y z qx qy qz qw) and
// <out_prefix>.kitti (3x4 row-major), T_world_sensor with world = the first scan; out_prefix
// defaults to "poses" in the current directory. Without --config the built-in MID360 defaults
// apply (== examples/config/mid360.yaml).
//
// Loop closure (--loop-closure scancontext|iris, or loop_closure.method in the config; the
// command line wins; default off): as in fastlo_kitti, <out_prefix>.tum/.kitti hold the
// odometry's own poses (Slam::odometry_trajectory(): the plain odometry up to the first accepted
// loop, then tracked against the map rebuilt from corrected keyframes), and the loop-closed
// trajectory (Slam::optimized_trajectory()) goes next to each, same format and stamps, as
// <out_prefix>_optimized.tum and <out_prefix>_optimized.kitti ("_optimized" before the
// extension). stdout gains "loops: accepted=N keyframes=K verified=V verify_median_ms=X", and
// stderr one "fastlo_mid360: loop: frame Q -> frame M (...)" note per accepted loop unless --quiet.
//
// Per-point time. A scan whose points carry different times is deskewed with them (the
// pipeline's time_source auto picks the point time). A file without a time field reads as time 0
// for every point, and a sensor may write one time for the whole scan: when all times of the
// FIRST scan are equal, the run uses time_source none (deskew off) and says so on stderr; a later
// scan without spread is left as it is (with equal times deskew is the identity).
// Stamps: when the point times are absolute (> 1e6 s, i.e. epoch-based), a scan's stamp is the
// middle of its time span, which is the time its pose refers to (fastlo::FrameResult::pose), and
// the odometry uses the stamps for its motion model; otherwise stamp = frame index *
// pipeline.frame_period.
//
// stdout, errors and Ctrl-C: as fastlo_kitti (summary lines; "fastlo_mid360: <path>: <problem>",
// exit 1; a scan that fails to read stops the run after writing the poses before it; Ctrl-C
// writes the poses so far and exits 130).
#include "cli_options.hpp"

#include <fastlo/io/cloud.hpp>
#include <fastlo/io/trajectory.hpp>
#include <fastlo/point/types.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>

namespace fs = std::filesystem;
using namespace fastlo;

namespace {
/// Point times above this (seconds) are taken as absolute (epoch-based) stamps.
constexpr double kAbsoluteTime = 1e6;

struct TimeSpan {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  bool spread() const { return hi > lo; }
  bool absolute() const { return std::isfinite(lo) && lo > kAbsoluteTime; }
};

TimeSpan time_span(const std::vector<PointXYZIT>& scan) {
  TimeSpan s;
  for (const PointXYZIT& p : scan) {
    s.lo = std::min(s.lo, p.time);
    s.hi = std::max(s.hi, p.time);
  }
  return s;
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"fastlo_mid360: LiDAR odometry on a directory of PLY/PCD scans"};
  std::string dir_arg, prefix = "poses";
  app::CommonOptions opt;
  app.add_option("scan_dir", dir_arg, "directory of .ply / .pcd scans")->required();
  app.add_option("-o,--output", prefix, "output prefix: writes <prefix>.tum and <prefix>.kitti");
  app::add_common_options(app, opt, "mid360.yaml");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }

  try {
    const app::ProgramConfig cfg = app::resolve_config(opt, app::mid360_defaults());
    if (opt.print_config) {
      std::fputs(app::dump_config(cfg).c_str(), stdout);
      return 0;
    }
    const fs::path dir(dir_arg);
    if (!fs::is_directory(dir)) throw io::IoError(dir, "no such directory");
    const std::vector<fs::path> files = app::list_files(dir, {".ply", ".pcd"});
    if (files.empty()) throw io::IoError(dir, "no .ply or .pcd scans in the directory");

    app::FrameSource<PointXYZIT> src;
    src.files = files;
    src.read = [&](std::size_t i, std::vector<PointXYZIT>& out) {
      out = io::read_cloud<PointXYZIT>(files[i], cfg.reader);
      const TimeSpan s = time_span(out);
      return s.absolute() ? 0.5 * (s.lo + s.hi) : std::numeric_limits<double>::quiet_NaN();
    };
    src.prepare = [&](const std::vector<PointXYZIT>& first, PipelineConfig& p) {
      if (time_span(first).spread() || !p.deskew) return;
      p.deskew = false;
      p.time_source = TimeSource::kNone;
      if (!opt.quiet)
        std::fprintf(stderr,
                     "fastlo_mid360: %s: no per-point time spread (all times equal): deskew off\n",
                     files[0].string().c_str());
    };
    app::RunOptions ro;
    ro.max_frames = opt.max_frames;
    ro.progress = !opt.quiet && app::stderr_is_terminal();
    ro.want_map = !opt.map_out.empty();

    app::install_sigint_handler();
    const app::RunResult r =
        app::select_run<PointXYZIT>(cfg.correspondence, cfg.kernel)(cfg, src, ro);

    std::vector<SE3d> poses;
    std::vector<io::StampedPose> stamped, stamped_optimized;
    for (std::size_t i = 0; i < r.frames.size(); ++i) {
      const app::FrameRecord& f = r.frames[i];
      poses.push_back(f.pose);
      const double t = std::isfinite(f.stamp)
                           ? f.stamp
                           : static_cast<double>(f.index) * r.pipeline.frame_period;
      stamped.push_back({t, f.pose});
      if (i < r.optimized.size()) stamped_optimized.push_back({t, r.optimized[i]});
    }
    io::write_tum(prefix + ".tum", stamped);
    io::write_kitti_poses(prefix + ".kitti", poses);
    if (r.loops.enabled) {
      io::write_tum(prefix + "_optimized.tum", stamped_optimized);
      io::write_kitti_poses(prefix + "_optimized.kitti", r.optimized);
    }
    app::write_extras(opt, r, poses, r.optimized, eval::kLidarTopDown, dir.filename().string());
    app::print_summary(stdout, r.frames, r.loops);
    if (!opt.quiet) {
      std::fprintf(stderr,
                   "fastlo_mid360: %zu poses (%s + %s, deskew %s) written to %s.tum/.kitti\n",
                   poses.size(), to_string(cfg.correspondence), to_string(cfg.kernel),
                   r.pipeline.deskew ? "on" : "off", prefix.c_str());
      app::print_loop_notes("fastlo_mid360", r);
      app::print_frame_notes("fastlo_mid360", r, src.files);
      if (r.loops.enabled)
        std::fprintf(stderr, "fastlo_mid360: %zu loops (%s), optimised poses written to "
                     "%s_optimized.tum/.kitti\n",
                     r.loops.accepted, to_string(cfg.loop.method), prefix.c_str());
    }
    return app::exit_status("fastlo_mid360", r);
  } catch (const std::exception& e) {  // ConfigError, IoError: "<path>: <problem>"
    std::fprintf(stderr, "fastlo_mid360: %s\n", e.what());
    return 1;
  }
}
