// SPDX-License-Identifier: MIT
#pragma once
/// The motion regimes of the regime matrix (tests/integration/regimes.cpp, bench/regimes.cpp):
/// a simulated drive per regime, run through fastlo::Odometry with the programs' configuration
/// for its sensor (app::kitti_defaults(), the pipeline of examples/config/simulated.yaml, for
/// the HDL-64E; app::mid360_defaults() for the MID360), and scored against its ground truth.
#include <fastlo/eval/ate.hpp>
#include <fastlo/eval/kitti_metric.hpp>
#include <fastlo/kernel/huber.hpp>
#include <fastlo/odometry/odometry.hpp>

#include "config_yaml.hpp"
#include "simulator.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <string>
#include <type_traits>
#include <vector>

namespace fastlo::regime {

/// One regime: the scenario fastlo_simulate would render, the sensor, and the pipeline's deskew.
struct Regime {
  std::string name;
  sim::ScenarioOptions scenario;
  bool mid360 = false;
  bool distortion = false;
  bool deskew = false;
  /// Spinning sensor columns a sweep (the HDL-64E has 2000; fewer keep the tests quick).
  int azimuth_steps = 1000;
  /// Render every scan before the odometry runs, so that its per-frame times are not taken
  /// with caches the renderer just evicted (as when reading scans from files); memory grows
  /// with the drive (~3 MB a 124k-point scan).
  bool prerender = false;
};

/// What a regime's drive gave.
struct Outcome {
  bool finite = true;
  double t_err_percent = 0.0;        ///< KITTI metric on 10-80 m segments, every 5th frame
  double ate_m = 0.0;                ///< RMS position error after SE(3) alignment
  double first_step_error_m = 0.0;   ///< position error of the second frame (the start)
  double untrusted_share = 0.0;      ///< frames after the first not trusted (FrameStatus)
  double median_ms = 0.0, p99_ms = 0.0;  ///< per frame, FrameTiming::total_ms
  std::size_t frames = 0;
  double path_m = 0.0;
  int status_count[kFrameStatusCount] = {};
};

inline Regime city_loop(std::size_t frames) {
  return Regime{"city loop 10 m/s", {"city", "loop", 10.0, frames, 0.1, 3}};
}
inline Regime straight(std::size_t frames) {
  return Regime{"straight 30 m/s", {"city", "straight", 30.0, frames, 0.1, 4}};
}
inline Regime zigzag(std::size_t frames) {
  return Regime{"zigzag 25 m/s", {"city", "zigzag", 25.0, frames, 0.1, 4}};
}
inline Regime highway(std::size_t frames) {
  return Regime{"highway 30 m/s", {"highway", "", 30.0, frames, 0.1, 1}};
}
inline Regime distorted_zigzag(std::size_t frames, bool deskew) {
  Regime r{deskew ? "distorted zigzag, deskew on" : "distorted zigzag, deskew off",
           {"city", "zigzag", 8.0, frames, 0.1, 5}};
  r.distortion = true;
  r.deskew = deskew;
  return r;
}
inline Regime walk(std::size_t frames, std::uint64_t seed = 1) {
  Regime r{seed == 1 ? std::string("MID360 walk") : "MID360 walk, campus " + std::to_string(seed),
           {"campus", "walk", 0.0, frames, 0.1, seed}};
  r.mid360 = true;
  r.distortion = true;
  r.deskew = true;
  return r;
}

/// The configuration the programs run for the regime's sensor (deskew as the regime says).
template <class Map>
typename Odometry<PointXYZIT, Map, kernel::Huber>::Config config_for(const Regime& r) {
  const app::ProgramConfig pc = r.mid360 ? app::mid360_defaults() : app::kitti_defaults();
  typename Odometry<PointXYZIT, Map, kernel::Huber>::Config cfg;
  if constexpr (std::is_same_v<Map, correspondence::SurfelMap>)
    cfg = pc.surfel;
  else
    cfg = pc.kdtree;
  cfg.pipeline.deskew = r.deskew;
  return cfg;
}

/// Renders the regime's drive scan by scan, runs it with map policy Map (Huber kernel), and
/// scores it.
template <class Map>
Outcome run(const Regime& r) {
  const sim::Scenario sc = sim::make_scenario(r.scenario);
  sim::SpinningConfig spin;
  spin.azimuth_steps = r.azimuth_steps;
  spin.distortion = r.distortion;
  sim::LivoxConfig livox;
  livox.distortion = r.distortion;
  const std::uint64_t noise_seed = sim::mix64(r.scenario.seed + 0x51u);
  Odometry<PointXYZIT, Map, kernel::Huber> odo(config_for<Map>(r));
  Outcome o;
  o.frames = r.scenario.frames;
  std::vector<double> ms;
  const double period = r.scenario.period;
  auto render = [&](std::size_t k) {
    const double t = period * static_cast<double>(k);
    return r.mid360 ? sim::render_livox(sc.world, sc.trajectory, t, livox, noise_seed, k)
                    : sim::render_spinning(sc.world, sc.trajectory, t, spin, noise_seed, k);
  };
  std::vector<std::vector<PointXYZIT>> scans;
  if (r.prerender)
    for (std::size_t k = 0; k < r.scenario.frames; ++k) scans.push_back(render(k));
  for (std::size_t k = 0; k < r.scenario.frames; ++k) {
    const double t = period * static_cast<double>(k);
    const FrameResult f = odo.process(r.prerender ? scans[k] : render(k), t);
    o.finite = o.finite && f.pose.matrix().allFinite();
    ++o.status_count[static_cast<int>(f.status)];
    if (k > 0 && !trusted(f.status)) o.untrusted_share += 1.0;
    ms.push_back(f.timing.total_ms);
  }
  if (o.frames > 1) o.untrusted_share /= static_cast<double>(o.frames - 1);
  const double offset = r.distortion ? 0.5 * period : 0.0;
  const std::vector<SE3d> gt =
      sim::relative_to_first(sim::scan_poses(sc.trajectory, o.frames, period, offset));
  const std::vector<SE3d>& est = odo.poses();
  for (std::size_t k = 1; k < gt.size(); ++k)
    o.path_m += (gt[k].translation() - gt[k - 1].translation()).norm();
  const auto seg = eval::kitti_segment_errors(gt, est, eval::short_horizon_lengths(), 5,
                                              eval::KittiPrecision::kDouble);
  o.t_err_percent = seg.empty() ? 0.0 : eval::kitti_metric(seg).t_err_percent;
  o.ate_m = eval::ate(gt, est).rmse;
  if (gt.size() > 1) o.first_step_error_m = (est[1].translation() - gt[1].translation()).norm();
  std::sort(ms.begin(), ms.end());
  if (!ms.empty()) {
    o.median_ms = ms[ms.size() / 2];
    o.p99_ms = ms[std::min(ms.size() - 1, ms.size() * 99 / 100)];
  }
  return o;
}

/// One line: the regime's figures and status counts.
inline std::string describe(const Regime& r, const Outcome& o) {
  char buf[256];
  std::snprintf(buf, sizeof buf,
                "%s: %zu frames, %.0f m: t_err %.4f %% ate %.4f m start %.3f m, median %.2f ms "
                "p99 %.2f ms, untrusted %.1f %%",
                r.name.c_str(), o.frames, o.path_m, o.t_err_percent, o.ate_m,
                o.first_step_error_m, o.median_ms, o.p99_ms, 100.0 * o.untrusted_share);
  std::string s = buf;
  for (int k = 0; k < kFrameStatusCount; ++k)
    s += std::string(k ? " " : " (") + to_string(static_cast<FrameStatus>(k)) + "=" +
         std::to_string(o.status_count[k]);
  return s + ")";
}

}  // namespace fastlo::regime
