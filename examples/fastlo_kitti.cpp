// SPDX-License-Identifier: MIT
// fastlo_kitti: LiDAR odometry on a KITTI odometry sequence.
//
//   fastlo_kitti <sequence_dir> [--config kitti.yaml] [-o poses.txt] [--camera-frame]
//                [--correspondence surfel|kdtree] [--kernel pko|huber|cauchy|geman-mcclure|
//                tukey|welsch|l2] [--loop-closure off|scancontext|iris] [--max-frames N]
//                [--plot-trajectory f.svg] [--plot-timing f.svg] [--map-out map.ply] [--quiet]
//                [--print-config]
//
// <sequence_dir> holds velodyne/*.bin (processed in name order) and optionally times.txt (one
// stamp a scan; must match the scan count) and calib.txt. Poses go to -o (default: poses.txt in
// the current directory), KITTI format (3x4 row-major, one line a scan), T_world_lidar with
// world = the first scan; with --camera-frame, in the camera frame of calib.txt's Tr
// (velodyne -> cam0): T_cam = Tr * T_lidar * Tr^-1, comparable with KITTI ground truth.
// Without --config the built-in KITTI defaults apply (== examples/config/kitti.yaml).
//
// Loop closure (--loop-closure scancontext|iris, or loop_closure.method in the config; the
// command line wins; default off): the frames run through fastlo::Slam, and two files are
// written, both in the same format and frame (--camera-frame applies to both):
//   -o file              the odometry's own poses (Slam::odometry_trajectory()): the plain
//                        odometry up to the first accepted loop; after one, the odometry tracks
//                        against its map rebuilt from the corrected keyframes, so they are not
//                        an odometry-only baseline from there on (for that, run with off);
//   <stem>_optimized<ext> next to it (poses.txt -> poses_optimized.txt, out/a.txt ->
//                        out/a_optimized.txt): the loop-closed trajectory
//                        (Slam::optimized_trajectory()), every frame corrected by its latest
//                        keyframe's pose-graph correction.
// --plot-trajectory then draws both; --map-out is the odometry's local map in the odometry's
// world frame (that of the -o poses). Unless --quiet, each accepted loop is noted on stderr:
// "fastlo_kitti: loop: frame Q -> frame M (descriptor distance D, inliers I, rms R m, graph
// weight W)" (W < 0.1: the pose graph rejected it as an outlier). Every correspondence x kernel
// combination supports loop closure.
//
// stdout, at the end:
//   frames=N median_ms=X p99_ms=Y fps=Z      per frame: preprocess + register + map update
//   with_io: median_ms=X p99_ms=Y fps=Z      the same plus reading the .bin
//   status: first_frame=.. tracked=.. degenerate=.. prediction_only=.. too_few_points=..
//           recovered=.. unreliable=..
//   loops: accepted=N keyframes=K verified=V verify_median_ms=X    (only with loop closure on)
// fps is throughput (frames / summed time); loop-closure work counts in with_io only. N is the
// number of loops the verification accepted (the pose graph may still down-weight some: see the
// notes), K of keyframes, V of keyframes that verified at least one candidate (X: median of
// their verification time). A progress line goes to stderr when it is a terminal.
//
// Errors (missing directory, unreadable or malformed file, bad config key) print one line
// "fastlo_kitti: <path>: <problem>" on stderr and exit 1; usage errors exit 2. A scan that fails
// to read stops the run: the poses before it are written, then the error, exit 1. Ctrl-C stops
// after the current frame, writes the poses so far and exits 130.
#include "cli_options.hpp"

#include <fastlo/io/kitti.hpp>
#include <fastlo/io/trajectory.hpp>
#include <fastlo/point/types.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>

namespace fs = std::filesystem;
using namespace fastlo;

int main(int argc, char** argv) {
  CLI::App app{"fastlo_kitti: LiDAR odometry on a KITTI odometry sequence"};
  std::string seq_arg, output = "poses.txt";
  bool camera_frame = false;
  app::CommonOptions opt;
  app.add_option("sequence_dir", seq_arg, "directory holding velodyne/*.bin")->required();
  app.add_option("-o,--output", output, "KITTI pose file to write (default poses.txt)");
  app.add_flag("--camera-frame", camera_frame,
               "poses in the camera frame, via calib.txt Tr: T_cam = Tr T_lidar Tr^-1");
  app::add_common_options(app, opt, "kitti.yaml");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }

  try {
    const app::ProgramConfig cfg = app::resolve_config(opt, app::kitti_defaults());
    if (opt.print_config) {
      std::fputs(app::dump_config(cfg).c_str(), stdout);
      return 0;
    }
    const fs::path seq(seq_arg), velo = seq / "velodyne";
    if (!fs::is_directory(seq)) throw io::IoError(seq, "no such directory");
    if (!fs::is_directory(velo))
      throw io::IoError(velo, "no such directory (expected <sequence_dir>/velodyne/*.bin)");
    const std::vector<fs::path> files = app::list_files(velo, {".bin"});
    if (files.empty()) throw io::IoError(velo, "no .bin scans in the directory");

    SE3d tr = SE3d::Identity();
    if (camera_frame) {
      const fs::path calib = seq / "calib.txt";
      if (!fs::exists(calib)) throw io::IoError(calib, "not found (--camera-frame needs it)");
      tr = io::read_kitti_calib(calib);
    }
    std::vector<double> stamps;
    if (const fs::path t = seq / "times.txt"; fs::exists(t)) {
      stamps = io::read_times(t);
      if (stamps.size() != files.size())
        throw io::IoError(t, "has " + std::to_string(stamps.size()) + " stamps but " +
                                 velo.string() + " holds " + std::to_string(files.size()) +
                                 " scans");
    }

    app::FrameSource<PointXYZI> src;
    src.files = files;
    src.read = [&](std::size_t i, std::vector<PointXYZI>& out) {
      io::read_kitti_bin(files[i], out, cfg.reader);
      return stamps.empty() ? std::numeric_limits<double>::quiet_NaN() : stamps[i];
    };
    app::RunOptions ro;
    ro.max_frames = opt.max_frames;
    ro.progress = !opt.quiet && app::stderr_is_terminal();
    ro.want_map = !opt.map_out.empty();

    app::install_sigint_handler();
    const app::RunResult r =
        app::select_run<PointXYZI>(cfg.correspondence, cfg.kernel)(cfg, src, ro);

    const SE3d tr_inv = se3::inverse(tr);
    auto frame = [&](const SE3d& T) { return camera_frame ? SE3d(tr * T * tr_inv) : T; };
    std::vector<SE3d> poses, optimized;
    for (const app::FrameRecord& f : r.frames) poses.push_back(frame(f.pose));
    for (const SE3d& T : r.optimized) optimized.push_back(frame(T));
    io::write_kitti_poses(output, poses);
    const fs::path optimized_file = app::optimized_path(output);
    if (r.loops.enabled) io::write_kitti_poses(optimized_file, optimized);
    app::write_extras(opt, r, poses, optimized,
                      camera_frame ? eval::kKittiCameraTopDown : eval::kLidarTopDown,
                      seq.filename().string());
    app::print_summary(stdout, r.frames, r.loops);
    if (!opt.quiet) {
      std::fprintf(stderr, "fastlo_kitti: %zu poses (%s frame, %s + %s) written to %s\n",
                   poses.size(), camera_frame ? "camera" : "LiDAR", to_string(cfg.correspondence),
                   to_string(cfg.kernel), output.c_str());
      app::print_loop_notes("fastlo_kitti", r);
      app::print_frame_notes("fastlo_kitti", r, src.files);
      if (r.loops.enabled)
        std::fprintf(stderr, "fastlo_kitti: %zu loops (%s), optimised poses written to %s\n",
                     r.loops.accepted, to_string(cfg.loop.method), optimized_file.c_str());
    }
    return app::exit_status("fastlo_kitti", r);
  } catch (const std::exception& e) {  // ConfigError, IoError: "<path>: <problem>"
    std::fprintf(stderr, "fastlo_kitti: %s\n", e.what());
    return 1;
  }
}
