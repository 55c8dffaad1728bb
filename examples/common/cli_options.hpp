// SPDX-License-Identifier: MIT
#pragma once
/// Command-line options shared by fastlo_kitti and fastlo_mid360 (CLI11 2.1), and the common
/// tail of both programs: load the config, apply the overrides, write plots and the map.
#include "config_yaml.hpp"
#include "run_odometry.hpp"

#include <fastlo/eval/plot.hpp>
#include <fastlo/io/ply.hpp>

#include <CLI/CLI.hpp>

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

namespace fastlo::app {

struct CommonOptions {
  std::string config;
  std::string correspondence;  ///< empty: the config's
  std::string kernel;          ///< empty: the config's
  std::string loop_closure;    ///< empty: the config's loop_closure.method
  std::size_t max_frames = 0;
  std::string plot_trajectory, plot_timing, map_out;
  bool quiet = false;
  bool print_config = false;
};

inline void add_common_options(CLI::App& app, CommonOptions& o, const std::string& yaml_name) {
  app.add_option("--config,-c", o.config,
                 "YAML configuration (see examples/config/" + yaml_name +
                     "); keys left out keep the built-in defaults");
  app.add_option("--correspondence", o.correspondence, "map policy (overrides the config)")
      ->check(CLI::IsMember(names_of(kMapNames)));
  app.add_option("--kernel", o.kernel, "robust kernel (overrides the config)")
      ->check(CLI::IsMember(names_of(kKernelNames)));
  app.add_option("--loop-closure", o.loop_closure,
                 "loop closure: off (default), scancontext or iris (overrides the config's "
                 "loop_closure.method); writes the optimised trajectory next to the odometry's")
      ->check(CLI::IsMember(names_of(kLoopNames)));
  app.add_option("--max-frames", o.max_frames, "process at most N frames (0 = all)");
  app.add_option("--plot-trajectory", o.plot_trajectory, "write a top-down trajectory SVG");
  app.add_option("--plot-timing", o.plot_timing, "write a per-frame timing SVG");
  app.add_option("--map-out", o.map_out, "write the final local map's points as PLY");
  app.add_flag("--quiet,-q", o.quiet, "no progress line and no notes on stderr");
  app.add_flag("--print-config", o.print_config,
               "print the effective configuration as YAML and exit");
}

/// The config: defaults, then the YAML file, then the command-line overrides.
inline ProgramConfig resolve_config(const CommonOptions& o, const ProgramConfig& defaults) {
  ProgramConfig c = o.config.empty() ? defaults : load_config(o.config, defaults);
  if (!o.correspondence.empty()) parse_name(o.correspondence, kMapNames, c.correspondence);
  if (!o.kernel.empty()) parse_name(o.kernel, kKernelNames, c.kernel);
  if (!o.loop_closure.empty()) parse_name(o.loop_closure, kLoopNames, c.loop.method);
  return c;
}

/// Where the optimised trajectory goes next to a pose file: "_optimized" before the extension,
/// in the same directory (poses.txt -> poses_optimized.txt, out/run.tum -> out/run_optimized.tum,
/// poses -> poses_optimized).
inline std::filesystem::path optimized_path(const std::filesystem::path& poses_file) {
  return poses_file.parent_path() /
         (poses_file.stem().string() + "_optimized" + poses_file.extension().string());
}

/// One note per accepted loop on stderr ("<program>: loop: frame Q -> frame M (...)").
inline void print_loop_notes(const char* program, const RunResult& r) {
  for (const SlamLoop& l : r.loop_edges)
    std::fprintf(stderr,
                 "%s: loop: frame %zu -> frame %zu (descriptor distance %.3f, inliers %.2f, "
                 "rms %.3f m, graph weight %.2f)\n",
                 program, l.query_frame, l.match_frame, l.descriptor_distance, l.inlier_ratio,
                 l.rms, l.graph_weight);
}

inline bool stderr_is_terminal() { return ::isatty(::fileno(stderr)) != 0; }

/// Plots and map after a run (each only when asked for). With loop closure on (optimized not
/// empty) the trajectory plot shows the odometry's poses in grey and the optimised ones in red.
inline void write_extras(const CommonOptions& o, const RunResult& r,
                         const std::vector<SE3d>& poses, const std::vector<SE3d>& optimized,
                         const eval::PlaneAxes& axes, const std::string& title) {
  if (!o.plot_trajectory.empty()) {
    eval::TrajectoryPlotOptions p;
    p.axes = axes;
    p.title = title;
    if (optimized.empty()) {
      write_text_file(o.plot_trajectory, eval::trajectory_svg({}, poses, p));
    } else {
      p.gt_label = "odometry";
      p.est_label = "loop closure (optimised)";
      write_text_file(o.plot_trajectory, eval::trajectory_svg(poses, optimized, p));
    }
  }
  if (!o.plot_timing.empty()) {
    std::vector<double> ms;
    for (const FrameRecord& f : r.frames) ms.push_back(f.timing.total_ms);
    eval::TimingPlotOptions p;
    p.title = title + ": per-frame time (ms)";
    write_text_file(o.plot_timing, eval::timing_svg(ms, p));
  }
  if (!o.map_out.empty()) io::write_ply(o.map_out, r.map_points);
}

}  // namespace fastlo::app
