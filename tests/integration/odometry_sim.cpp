// SPDX-License-Identifier: MIT
// The whole pipeline on simulated drives with known ground truth: drift for every policy and
// the main kernels, and deskew on a distorted sweep.
#include <fastlo/correspondence/kdtree_plane.hpp>
#include <fastlo/correspondence/surfel_map.hpp>
#include <fastlo/eval/kitti_metric.hpp>
#include <fastlo/kernel/cauchy.hpp>
#include <fastlo/kernel/huber.hpp>
#include <fastlo/kernel/pko.hpp>
#include <fastlo/odometry/odometry.hpp>

#include <catch2/catch.hpp>

#include <array>
#include <cmath>

#include "simulator.hpp"

using namespace fastlo;

namespace {

struct Drive {
  sim::World world{sim::WorldConfig{}, 7};
  sim::Trajectory traj;
  sim::SpinningConfig sensor;
  explicit Drive(bool distortion, double speed) {
    sim::DriveOptions opt;
    opt.speed = speed;
    traj = sim::Trajectory::loop_up_to(world, 300.0, opt);
    sensor.azimuth_steps = 1000;  // half the HDL-64E's columns: keeps the test quick
    sensor.distortion = distortion;
  }
  std::vector<PointXYZIT> scan(int k) const {
    return sim::render_spinning(world, traj, 0.1 * k, sensor, 11, static_cast<std::uint64_t>(k));
  }
  /// Ground truth at the time the odometry reports: the sweep's start without distortion (all
  /// rays from one pose), its middle with distortion (the deskew reference).
  SE3d truth(int k) const {
    return traj.pose(0.1 * k + (sensor.distortion ? 0.05 : 0.0));
  }
};

template <class Map, class Kernel>
std::vector<SE3d> run(const Drive& d, int frames, bool deskew, std::vector<FrameResult>* out = nullptr) {
  typename Odometry<PointXYZIT, Map, Kernel>::Config cfg;
  cfg.pipeline.deskew = deskew;
  cfg.pipeline.min_range = 2.0;
  Odometry<PointXYZIT, Map, Kernel> odo(cfg);
  for (int k = 0; k < frames; ++k) {
    const FrameResult r = odo.process(d.scan(k), 0.1 * k);
    REQUIRE(r.pose.matrix().allFinite());
    if (out) out->push_back(r);
  }
  return odo.poses();
}

/// The poses of the odometry (deskew on: its times buffer too) over scans, with
/// PipelineConfig::reserve_scan_points = reserve.
template <class Map, class Kernel>
std::vector<SE3d> run_reserved(const std::vector<std::vector<PointXYZIT>>& scans,
                               std::size_t reserve) {
  typename Odometry<PointXYZIT, Map, Kernel>::Config cfg;
  cfg.pipeline.deskew = true;
  cfg.pipeline.reserve_scan_points = reserve;
  Odometry<PointXYZIT, Map, Kernel> odo(cfg);
  for (std::size_t k = 0; k < scans.size(); ++k) odo.process(scans[k], 0.1 * double(k));
  return odo.poses();
}

std::vector<SE3d> truth_relative(const Drive& d, int frames) {
  std::vector<SE3d> gt;
  for (int k = 0; k < frames; ++k) gt.push_back(d.truth(k));
  return sim::relative_to_first(gt);
}

/// Drift as a fraction of distance, KITTI-style on 25..150 m segments (the drive is ~300 m).
double drift_percent(const std::vector<SE3d>& gt, const std::vector<SE3d>& est) {
  const auto seg = eval::kitti_segment_errors(gt, est, {25, 50, 75, 100, 125, 150}, 5,
                                              eval::KittiPrecision::kDouble);
  return eval::kitti_metric(seg).t_err_percent;
}

}  // namespace

using Combos = std::tuple<std::pair<correspondence::SurfelMap, kernel::Huber>,
                          std::pair<correspondence::SurfelMap, kernel::Cauchy>,
                          std::pair<correspondence::SurfelMap, kernel::Pko>,
                          std::pair<correspondence::KdTreePlaneMap, kernel::Huber>,
                          std::pair<correspondence::KdTreePlaneMap, kernel::Cauchy>,
                          std::pair<correspondence::KdTreePlaneMap, kernel::Pko>>;

TEMPLATE_LIST_TEST_CASE("simulated loop drive: drift under 0.5 % of distance", "[odometry][sim]",
                        Combos) {
  using Map = typename TestType::first_type;
  using Kernel = typename TestType::second_type;
  const Drive d(false, 10.0);
  const int frames = static_cast<int>(d.traj.duration() / 0.1);  // one lap, ~1 m per frame
  std::vector<FrameResult> res;
  const std::vector<SE3d> est = run<Map, Kernel>(d, frames, false, &res);
  const std::vector<SE3d> gt = truth_relative(d, frames);
  const double drift = drift_percent(gt, est);
  const double end_err = (est.back().translation() - gt.back().translation()).norm();
  std::size_t tracked = 0;
  for (const auto& r : res)
    tracked += r.status == FrameStatus::kTracked || r.status == FrameStatus::kRecovered ? 1 : 0;
  INFO("frames " << frames << " drift " << drift << " % end error " << end_err << " m tracked "
                 << tracked);
  CHECK(drift < 0.5);
  CHECK(tracked + 1 >= static_cast<std::size_t>(frames) * 95 / 100);
}

TEST_CASE("deskew: a distorted sweep is tracked better with deskew on than off", "[odometry][sim]") {
  const Drive d(true, 6.0);  // 0.6 m of motion within each sweep, and turns
  const int frames = 120;
  const std::vector<SE3d> gt = truth_relative(d, frames);
  const auto on = run<correspondence::SurfelMap, kernel::Huber>(d, frames, true);
  const auto off = run<correspondence::SurfelMap, kernel::Huber>(d, frames, false);
  const double e_on = drift_percent(gt, on), e_off = drift_percent(gt, off);
  INFO("drift with deskew " << e_on << " %, without " << e_off << " %");
  CHECK(e_on < e_off);
  CHECK(e_on < 0.7 * e_off);
  WARN("deskew drift " << e_on << " % vs " << e_off << " %");
}

/// A 10 m/s staircase drive (fastlo_simulate --trajectory zigzag --seed 5, sized for its
/// frames) with motion distortion: 1 m of motion and up to 6 deg of yaw within a sweep, and
/// turns that start and end within one.
struct ZigzagDrive {
  static sim::World make_world(int frames) {
    sim::WorldConfig wc;
    const double pitch = wc.block_size + wc.street_width;
    const int edges = static_cast<int>(std::ceil(length(frames) / (pitch - sim::DriveOptions{}.corner_radius)));
    wc.blocks_x = wc.blocks_y = edges / 2 + 3;
    return sim::World(wc, 5);
  }
  static double length(int frames) { return 10.0 * 0.1 * (frames + 1); }
  explicit ZigzagDrive(int frames) : world(make_world(frames)) {
    sim::DriveOptions opt;
    opt.speed = 10.0;
    traj = sim::Trajectory::zigzag(world, 1, 1, length(frames) + 10.0, opt);
    sensor.azimuth_steps = 1000;
    for (int k = 0; k < frames; ++k) {
      scans.push_back(sim::render_spinning(world, traj, 0.1 * k, sensor, 11, static_cast<std::uint64_t>(k)));
      gt.push_back(traj.pose(0.1 * k + 0.05));  // the middle of the sweep
    }
    gt = sim::relative_to_first(gt);
  }
  sim::World world;
  sim::Trajectory traj;
  sim::SpinningConfig sensor;
  std::vector<std::vector<PointXYZIT>> scans;
  std::vector<SE3d> gt;
};

template <class Map>
double zigzag_drift(const ZigzagDrive& d, int deskew_iterations, int* refinements) {
  typename Odometry<PointXYZIT, Map, kernel::Huber>::Config cfg;
  cfg.pipeline.deskew = true;
  cfg.pipeline.min_range = 2.0;
  cfg.pipeline.deskew_iterations = deskew_iterations;
  Odometry<PointXYZIT, Map, kernel::Huber> odo(cfg);
  *refinements = 0;
  for (std::size_t k = 0; k < d.scans.size(); ++k) {
    const FrameResult r = odo.process(d.scans[k], 0.1 * double(k));
    REQUIRE(r.pose.matrix().allFinite());
    REQUIRE(r.deskew_refinements <= deskew_iterations);
    *refinements += r.deskew_refinements;
  }
  return drift_percent(d.gt, odo.poses());
}

TEMPLATE_TEST_CASE("deskew refinement: a distorted fast zigzag is tracked",
                   "[odometry][sim][deskew]", correspondence::SurfelMap,
                   correspondence::KdTreePlaneMap) {
  // Deskewed with the constant-velocity motion alone, every turn's start and end is deskewed
  // with the wrong yaw rate, and how far the drive drifts then depends on which turn frames
  // lose a few centimetres: it changes with the compiler's rounding (docs/benchmarks.md,
  // "Distorted sweeps"). Refined towards each frame's registered motion it stays well under
  // the bound, with ~0.85 refinements a frame, and at most half the drift.
  const ZigzagDrive d(200);
  int refs_off = 0, refs_on = 0;
  const double off = zigzag_drift<TestType>(d, 0, &refs_off);
  const double on = zigzag_drift<TestType>(d, 3, &refs_on);
  INFO("drift: constant-velocity deskew " << off << " %, refined " << on << " % (" << refs_on
                                          << " refinements)");
  CHECK(refs_off == 0);
  CHECK(refs_on > 100);
  CHECK(on < 0.15);
  CHECK(off > 2 * on);
}

TEMPLATE_LIST_TEST_CASE("reserve_scan_points allocates ahead but changes no pose", "[odometry][sim]",
                        Combos) {
  using Map = typename TestType::first_type;
  using Kernel = typename TestType::second_type;
  const Drive d(false, 6.0);
  const int frames = 12;
  std::vector<std::vector<PointXYZIT>> scans;
  for (int k = 0; k < frames; ++k) scans.push_back(d.scan(k));
  auto run_with = [&](std::size_t reserve) { return run_reserved<Map, Kernel>(scans, reserve); };
  const std::vector<SE3d> none = run_with(0);
  REQUIRE(none.size() == static_cast<std::size_t>(frames));
  // Far smaller than a scan (the buffers grow), about a scan, and far larger.
  const std::array<std::size_t, 3> reserves = {100, scans[0].size(), 4 * scans[0].size()};
  for (std::size_t reserve : reserves) {
    const std::vector<SE3d> with = run_with(reserve);
    REQUIRE(with.size() == none.size());
    for (std::size_t k = 0; k < none.size(); ++k) {
      INFO("reserve " << reserve << " frame " << k);
      CHECK(with[k].matrix() == none[k].matrix());
    }
  }
  // The motion is tracked at all (identical poses that never moved would prove nothing).
  CHECK((none.back().translation() - none.front().translation()).norm() > 3.0);
}

TEMPLATE_TEST_CASE("a moving start: PKO tracks from the first registration at 1 m a frame",
                   "[odometry][sim]", correspondence::SurfelMap, correspondence::KdTreePlaneMap) {
  // The first registration's prediction is the first pose. PKO alone sized itself on the
  // residuals of that 1 m-off guess and stayed within ~0.1 m of it (docs/kernels.md); the
  // odometry now starts it from a fixed Huber kernel's result.
  const Drive d(false, 10.0);
  const int frames = 5;
  const std::vector<SE3d> est = run<TestType, kernel::Pko>(d, frames, false);
  const std::vector<SE3d> gt = truth_relative(d, frames);
  REQUIRE((gt.back().translation() - gt.front().translation()).norm() > 3.5);
  for (int k = 1; k < frames; ++k) {
    const double err = (est[k].translation() - gt[k].translation()).norm();
    INFO("frame " << k << " error " << err << " m");
    CHECK(err < 0.05);
  }
}

TEMPLATE_TEST_CASE("a moving start at 27 m/s: the second frame is found by the bootstrap guesses",
                   "[odometry][sim]", correspondence::SurfelMap, correspondence::KdTreePlaneMap) {
  // The second frame has no velocity to predict with and lies 2.7 m ahead, beyond what either
  // map's correspondences reach from the first pose: PipelineConfig::bootstrap_reach scouts
  // guesses along the heading. Without them the odometry stays metres behind for frames.
  sim::World world(sim::WorldConfig{}, 7);
  sim::DriveOptions opt;
  opt.speed = 27.0;
  const sim::Trajectory traj = sim::Trajectory::straight(world, 0, 1, 300.0, opt);
  sim::SpinningConfig sensor;
  sensor.azimuth_steps = 1000;
  sensor.distortion = false;
  const int frames = 5;
  std::vector<SE3d> gt;
  for (int k = 0; k < frames; ++k) gt.push_back(traj.pose(0.1 * k));
  gt = sim::relative_to_first(gt);
  auto max_error = [&](double reach) {
    typename Odometry<PointXYZIT, TestType, kernel::Huber>::Config cfg;
    cfg.pipeline.deskew = false;
    cfg.pipeline.bootstrap_reach = reach;
    Odometry<PointXYZIT, TestType, kernel::Huber> odo(cfg);
    double worst = 0.0;
    for (int k = 0; k < frames; ++k) {
      const auto scan = sim::render_spinning(world, traj, 0.1 * k, sensor, 11, k);
      const FrameResult r = odo.process(scan, 0.1 * k);
      REQUIRE(r.pose.matrix().allFinite());
      worst = std::max(worst, (r.pose.translation() - gt[k].translation()).norm());
    }
    return worst;
  };
  const double with = max_error(4.0), without = max_error(0.0);
  INFO("largest position error: " << with << " m with bootstrap guesses, " << without
                                  << " m without");
  CHECK(with < 0.03);
  CHECK(without > 1.0);
}
