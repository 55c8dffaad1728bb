// SPDX-License-Identifier: MIT
// fastlo::Slam on simulated drives with known ground truth: a loop that revisits its start is
// found and closed (the optimised trajectory's ATE is under a third of the odometry's), a drive
// without a revisit closes no loop, and two runs give identical trajectories.
//
// Drift. The drives use a sparse 16-beam sensor (VLP-16-like elevations spread over the
// HDL-64E's 26.9 deg) and a short odometry map (SurfelMap max_range 30 m), so that the odometry
// drifts on its own, mostly in z on the sloped ground (~2 cm ATE, ~0.1 m end error after
// 1.3 laps). Nothing is injected: rigid per-scan perturbations (an accumulating yaw) only
// re-parametrise a consistent map and cause no position drift, and the non-rigid ones tried
// (no deskew of distorted sweeps, an azimuth-scale error) broke the odometry itself rather
// than making it drift (see docs/loop_closure.md#slam).
#include <fastlo/eval/ate.hpp>
#include <fastlo/loop/slam.hpp>

#include <catch2/catch.hpp>

#include <cstring>

#include "simulator.hpp"

using namespace fastlo;

namespace {

struct Drive {
  sim::World world{sim::WorldConfig{}, 7};
  sim::Trajectory traj;
  sim::SpinningConfig sensor;
  explicit Drive(bool loop) {
    sim::DriveOptions opt;
    opt.speed = 10.0;  // ~1 m a frame: every frame is a keyframe
    traj = loop ? sim::Trajectory::loop_up_to(world, 300.0, opt)
                : sim::Trajectory::straight(world, 0, 1, 220.0, opt);
    sensor.azimuth_steps = 1000;
    sensor.distortion = false;  // all rays of a sweep from its start pose: GT = pose(t_k)
    sensor.elevations_deg.clear();
    for (int i = 0; i < 16; ++i) sensor.elevations_deg.push_back(2.0 - i * 26.9 / 15.0);
  }
  std::vector<PointXYZIT> scan(int k) const {
    return sim::render_spinning(world, traj, 0.1 * k, sensor, 11, static_cast<std::uint64_t>(k));
  }
  std::vector<SE3d> truth(int frames) const {
    return sim::relative_to_first(sim::scan_poses(traj, static_cast<std::size_t>(frames)));
  }
};

SlamConfig<> config(bool enabled) {
  SlamConfig<> cfg;
  cfg.odometry.pipeline.deskew = false;
  cfg.odometry.map.max_range = 30.0;
  cfg.max_verifications = 2;
  cfg.enabled = enabled;
  return cfg;
}

struct Run {
  std::vector<SE3d> optimized, odometry;
  std::size_t loops = 0;
  std::vector<SlamLoop> edges;
  SlamKeyframeTiming timing;  // sums
  std::size_t keyframes = 0;
};

Run run(const Drive& d, int frames, bool enabled) {
  Slam<PointXYZIT> slam(config(enabled));
  for (int k = 0; k < frames; ++k) {
    const FrameResult r = slam.process(d.scan(k), 0.1 * k);
    REQUIRE(r.pose.matrix().allFinite());
  }
  Run out;
  out.optimized = slam.optimized_trajectory();
  out.odometry = slam.odometry_trajectory();
  out.loops = slam.loops();
  out.edges = slam.loop_edges();
  out.keyframes = slam.keyframes().size();
  for (const SlamKeyframe& kf : slam.keyframes()) {
    out.timing.descriptor_ms += kf.timing.descriptor_ms;
    out.timing.retrieval_ms += kf.timing.retrieval_ms;
    out.timing.verification_ms += kf.timing.verification_ms;
    out.timing.optimization_ms += kf.timing.optimization_ms;
    out.timing.map_rebuild_ms += kf.timing.map_rebuild_ms;
    out.timing.candidates_verified += kf.timing.candidates_verified;
  }
  return out;
}

}  // namespace

TEST_CASE("slam: a revisited loop is closed and the ATE drops below a third", "[slam][sim]") {
  const Drive d(true);
  // 1.5 laps (~425 m): the ratio is 3.3x here; at 1.3 laps it is 2.8x (15.6 -> 5.6 mm), since
  // the odometry's error keeps growing on the second lap while the loops keep it closed.
  const int frames = static_cast<int>(1.5 * d.traj.duration() / 0.1);
  const std::vector<SE3d> gt = d.truth(frames);
  const Run base = run(d, frames, false);
  const Run slam = run(d, frames, true);
  REQUIRE(slam.optimized.size() == gt.size());
  const double ate_odo = eval::ate(gt, base.optimized).rmse;
  const double ate_opt = eval::ate(gt, slam.optimized).rmse;
  const double nk = static_cast<double>(std::max<std::size_t>(1, slam.keyframes));
  INFO("frames " << frames << " keyframes " << slam.keyframes << " loops " << slam.loops
                 << " ATE odometry " << ate_odo << " m, optimised " << ate_opt << " m");
  INFO("per keyframe: descriptor " << slam.timing.descriptor_ms / nk << " ms, retrieval "
                                   << slam.timing.retrieval_ms / nk << " ms, verification "
                                   << slam.timing.verification_ms / nk << " ms ("
                                   << slam.timing.candidates_verified << " ICPs); total "
                                   << "optimisation " << slam.timing.optimization_ms
                                   << " ms, map rebuilds " << slam.timing.map_rebuild_ms << " ms");
  CHECK(slam.loops >= 1);
  // Every accepted loop is a true revisit: the matched keyframe's ground-truth position lies
  // within 3 m of the query's, and the graph kept it.
  for (const SlamLoop& l : slam.edges) {
    const double gap =
        (gt[l.query_frame].translation() - gt[l.match_frame].translation()).norm();
    INFO("loop frame " << l.query_frame << " -> " << l.match_frame << " gt gap " << gap
                       << " m, inliers " << l.inlier_ratio << ", rms " << l.rms << ", weight "
                       << l.graph_weight);
    CHECK(gap < 3.0);
    CHECK(l.graph_weight > 0.5);
  }
  CHECK(ate_opt < ate_odo / 3.0);
}

TEST_CASE("slam: a straight drive without a revisit accepts no loop", "[slam][sim]") {
  const Drive d(false);
  const int frames = static_cast<int>(d.traj.duration() / 0.1);
  const Run r = run(d, frames, true);
  INFO("frames " << frames << " keyframes " << r.keyframes << " ICPs "
                 << r.timing.candidates_verified);
  CHECK(r.keyframes > 100);
  CHECK(r.loops == 0);
  // Without loops the output is the odometry itself.
  REQUIRE(r.optimized.size() == r.odometry.size());
  for (std::size_t i = 0; i < r.optimized.size(); ++i)
    CHECK((r.optimized[i].matrix() - r.odometry[i].matrix()).cwiseAbs().maxCoeff() < 1e-9);
}

TEST_CASE("slam: two runs give identical optimised trajectories", "[slam][sim]") {
  const Drive d(true);
  const int frames = 300;  // past the first revisit (~frame 283)
  const Run a = run(d, frames, true);
  const Run b = run(d, frames, true);
  CHECK(a.loops >= 1);
  CHECK(a.loops == b.loops);
  REQUIRE(a.optimized.size() == b.optimized.size());
  bool identical = true;
  for (std::size_t i = 0; i < a.optimized.size(); ++i)
    identical = identical && std::memcmp(a.optimized[i].matrix().data(),
                                         b.optimized[i].matrix().data(), 16 * sizeof(double)) == 0;
  CHECK(identical);
}
