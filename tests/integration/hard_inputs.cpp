// SPDX-License-Identifier: MIT
// Hard inputs for the odometry pipeline, over both map policies: empty, tiny, non-finite,
// duplicated and far-away scans, a sensor change, a dropped frame, a teleport, a static sensor,
// a corridor, an open field, scenes with 30 % moving points and 30 % moving source voxels, and
// a 5-million-point scan. Each case asserts the frame status, the pose error where the geometry
// fixes the pose, the prediction where it does not, finite poses throughout, and that a normal
// frame after the bad one still tracks.
// docs/robustness.md has the table of observed results.
#include <fastlo/correspondence/kdtree_plane.hpp>
#include <fastlo/correspondence/surfel_map.hpp>
#include <fastlo/io/kitti.hpp>
#include <fastlo/odometry/odometry.hpp>
#include <fastlo/point/types.hpp>
#include <fastlo/preprocess/voxel_downsample.hpp>

#include <catch2/catch.hpp>

#include <bitset>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

#include <simulator.hpp>

#include "synthetic_scene.hpp"
#include "test_data.hpp"

using namespace fastlo;
using fastlo_test::rot_err_deg;
using fastlo_test::trans_err;

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

SE3d pose_of(double x, double y, double z, double yaw_deg) {
  SE3d T = SE3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw_deg * M_PI / 180.0, Vec3d::UnitZ()).toRotationMatrix();
  T.translation() = Vec3d(x, y, z);
  return T;
}

bool finite(const FrameResult& r) {
  return r.pose.matrix().allFinite() && r.velocity.allFinite();
}

/// Synthetic sensor: the points of a world cloud seen from T (within 40 m), with 1 cm noise,
/// as PointXYZ. No occlusion: every surface point in range is returned.
class Scanner {
 public:
  explicit Scanner(Cloud world, std::uint64_t seed = 7) : world_(std::move(world)), rng_(seed) {}
  std::vector<PointXYZ> scan(const SE3d& T, const Cloud& extra_world = {}) {
    std::vector<PointXYZ> out;
    auto emit = [&](const Cloud& c) {
      for (const Vec3f& p : fastlo_test::to_sensor(c, T, 40.0)) {
        const Vec3d n(rng_.normal(), rng_.normal(), rng_.normal());
        const Vec3f q = p + (n * 0.01).cast<float>();
        out.push_back({q.x(), q.y(), q.z()});
      }
    };
    emit(world_);
    emit(extra_world);
    return out;
  }

 private:
  Cloud world_;
  fastlo_test::Rng rng_;
};

/// The box world of synthetic_scene.hpp (floor, walls, ramp, boxes: every direction fixed).
Cloud box_world() {
  fastlo_test::SceneOptions o;
  o.spacing = 0.3;
  o.seed = 3;
  return fastlo_test::make_scene(o);
}

/// A drive through the box world: 0.1 m and 0.3 deg of yaw per frame, sensor 1.5 m up.
SE3d drive(int k, double step = 0.1, double yaw_step = 0.3) {
  return pose_of(-5.0 + step * k, 1.0 + 0.2 * step * k, 1.5, yaw_step * k);
}

/// Ground truth relative to the first frame, as the odometry reports it.
SE3d rel(const SE3d& T0, const SE3d& Tk) { return se3::inverse(T0) * Tk; }

PipelineConfig synthetic_pipeline() {
  PipelineConfig p;
  p.deskew = false;  // the synthetic scans are instantaneous
  return p;
}

/// A rectangle of points: origin + u [0, a] + v [0, b], jittered grid of the given spacing.
void add_rect(Cloud& c, fastlo_test::Rng& rng, const Vec3d& o, const Vec3d& u, const Vec3d& v,
              double a, double b, double spacing) {
  const int nu = std::max(1, static_cast<int>(a / spacing));
  const int nv = std::max(1, static_cast<int>(b / spacing));
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j)
      c.push_back((o + u * ((i + rng.uniform()) * a / nu) + v * ((j + rng.uniform()) * b / nv))
                      .cast<float>());
}

/// A box vehicle 4.5 m long (x), 2 m wide (y) and `height` high at corner o: its four sides and
/// roof (planar faces, so they make surfels like the static scene).
void add_vehicle(Cloud& c, fastlo_test::Rng& rng, const Vec3d& o, double height, double spacing) {
  add_rect(c, rng, o, Vec3d::UnitX(), Vec3d::UnitZ(), 4.5, height, spacing);
  add_rect(c, rng, o + Vec3d(0, 2, 0), Vec3d::UnitX(), Vec3d::UnitZ(), 4.5, height, spacing);
  add_rect(c, rng, o, Vec3d::UnitY(), Vec3d::UnitZ(), 2.0, height, spacing);
  add_rect(c, rng, o + Vec3d(4.5, 0, 0), Vec3d::UnitY(), Vec3d::UnitZ(), 2.0, height, spacing);
  add_rect(c, rng, o + Vec3d(0, 0, height), Vec3d::UnitX(), Vec3d::UnitY(), 4.5, 2.0, spacing);
}

template <class Map>
using Odo = Odometry<PointXYZ, Map>;

template <class Map>
typename Odo<Map>::Config config_for(const PipelineConfig& p = synthetic_pipeline()) {
  typename Odo<Map>::Config c;
  c.pipeline = p;
  return c;
}

/// Feeds frames k0..k1-1 of the box-world drive and requires each to track within tolerance.
template <class Map>
void track_drive(Odo<Map>& odo, Scanner& sc, int k0, int k1, double tol_m = 0.02,
                 double tol_deg = 0.1) {
  const SE3d T0 = drive(0);
  for (int k = k0; k < k1; ++k) {
    const FrameResult r = odo.process(sc.scan(drive(k)));
    const SE3d truth = rel(T0, drive(k));
    INFO("frame " << k << " status " << to_string(r.status) << " reg "
                  << to_string(r.registration.status) << " err " << trans_err(r.pose, truth)
                  << " m " << rot_err_deg(r.pose, truth) << " deg");
    REQUIRE(finite(r));
    if (k == 0) {
      CHECK(r.status == FrameStatus::kFirstFrame);
    } else {
      CHECK(r.status == FrameStatus::kTracked);
    }
    CHECK(trans_err(r.pose, truth) < tol_m);
    CHECK(rot_err_deg(r.pose, truth) < tol_deg);
  }
}

}  // namespace

#define FASTLO_MAPS correspondence::SurfelMap, correspondence::KdTreePlaneMap

TEMPLATE_TEST_CASE("hard input: empty scan -> too_few_points at the prediction, then tracks",
                   "[odometry][hard]", FASTLO_MAPS) {
  Scanner sc(box_world());
  Odo<TestType> odo(config_for<TestType>());
  track_drive(odo, sc, 0, 5);
  const std::size_t map_before = odo.map().size();
  const FrameResult r = odo.process({});
  const SE3d truth = rel(drive(0), drive(5));
  INFO("empty frame: err " << trans_err(r.pose, truth) << " m");
  REQUIRE(finite(r));
  CHECK(r.status == FrameStatus::kTooFewPoints);
  CHECK(r.raw_points == 0);
  CHECK_FALSE(r.keyframe);
  CHECK(odo.map().size() == map_before);
  // Constant velocity: the prediction is the true pose up to the velocity estimate's error.
  CHECK(trans_err(r.pose, truth) < 0.02);
  CHECK(rot_err_deg(r.pose, truth) < 0.1);
  track_drive(odo, sc, 6, 10);
}

TEMPLATE_TEST_CASE("hard input: empty first scan, then the drive tracks frame to frame",
                   "[odometry][hard]", FASTLO_MAPS) {
  Scanner sc(box_world());
  Odo<TestType> odo(config_for<TestType>());
  const FrameResult r0 = odo.process({});
  CHECK(r0.status == FrameStatus::kFirstFrame);
  CHECK(odo.map().empty());
  // The first non-empty scan has no map to register to: prediction only, and it starts the map.
  const FrameResult r1 = odo.process(sc.scan(drive(1)));
  CHECK(r1.status == FrameStatus::kPredictionOnly);
  CHECK(r1.registration.status == RegistrationStatus::kEmptyMap);
  CHECK(r1.keyframe);
  for (int k = 2; k < 8; ++k) {
    const FrameResult r = odo.process(sc.scan(drive(k)));
    REQUIRE(finite(r));
    CHECK(r.status == FrameStatus::kTracked);
    // World = frame 1's sensor frame (frame 0 was empty).
    const SE3d truth = rel(drive(1), drive(k));
    INFO("frame " << k << " err " << trans_err(r.pose, truth));
    CHECK(trans_err(r.pose, truth) < 0.02);
    CHECK(rot_err_deg(r.pose, truth) < 0.1);
  }
}

TEMPLATE_TEST_CASE("hard input: fewer source points than min_points -> too_few_points",
                   "[odometry][hard]", FASTLO_MAPS) {
  Scanner sc(box_world());
  Odo<TestType> odo(config_for<TestType>());
  track_drive(odo, sc, 0, 4);
  // Points on the floor 3 m apart: one per frame voxel and one per source voxel each.
  auto grid = [](int n) {
    std::vector<PointXYZ> pts;
    for (int i = 0; static_cast<int>(pts.size()) < n; ++i)
      for (int j = 0; j < 10 && static_cast<int>(pts.size()) < n; ++j)
        pts.push_back({static_cast<float>(3.0 * j - 13.6), static_cast<float>(3.0 * i + 4.1),
                       -1.5f});
    return pts;
  };
  const std::size_t n_min = odo.config().pipeline.min_points;
  const FrameResult r = odo.process(grid(static_cast<int>(n_min) - 1));
  INFO("source points " << r.source_points);
  REQUIRE(finite(r));
  CHECK(r.source_points == n_min - 1);
  CHECK(r.status == FrameStatus::kTooFewPoints);
  CHECK_FALSE(r.keyframe);
  CHECK(trans_err(r.pose, rel(drive(0), drive(4))) < 0.02);
  // Exactly min_points: registration is attempted (whatever it concludes, the pose is finite).
  Odo<TestType> odo2(config_for<TestType>());
  track_drive(odo2, sc, 0, 4);
  const FrameResult r2 = odo2.process(grid(static_cast<int>(n_min)));
  INFO("at min_points: status " << to_string(r2.status) << " reg "
                                << to_string(r2.registration.status));
  REQUIRE(finite(r2));
  CHECK(r2.source_points == n_min);
  CHECK(r2.status != FrameStatus::kTooFewPoints);
  CHECK(r2.registration.source_points == n_min);
  track_drive(odo, sc, 5, 8);
}

TEMPLATE_TEST_CASE("hard input: all-NaN/Inf scan -> too_few_points, every point invalid",
                   "[odometry][hard]", FASTLO_MAPS) {
  Scanner sc(box_world());
  Odo<TestType> odo(config_for<TestType>());
  track_drive(odo, sc, 0, 5);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float vals[] = {nan, kInf, -kInf, 1.0f};
  std::vector<PointXYZ> bad;
  for (int i = 0; i < 4000; ++i) {
    PointXYZ p{vals[i % 4], vals[(i / 4) % 4], vals[(i / 16) % 4]};
    if (std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z)) p.x = nan;
    bad.push_back(p);
  }
  const FrameResult r = odo.process(bad);
  REQUIRE(finite(r));
  CHECK(r.status == FrameStatus::kTooFewPoints);
  CHECK(r.invalid_points == bad.size());
  CHECK(r.frame_points == 0);
  CHECK(trans_err(r.pose, rel(drive(0), drive(5))) < 0.02);
  // Half of each following scan is NaN: the valid half still tracks.
  const SE3d T0 = drive(0);
  for (int k = 6; k < 9; ++k) {
    std::vector<PointXYZ> s = sc.scan(drive(k));
    const std::size_t n_valid = s.size();
    for (std::size_t i = 0; i < n_valid; ++i) s.push_back({nan, 0.0f, kInf});
    const FrameResult rk = odo.process(s);
    REQUIRE(finite(rk));
    CHECK(rk.status == FrameStatus::kTracked);
    CHECK(rk.invalid_points >= n_valid);
    CHECK(trans_err(rk.pose, rel(T0, drive(k))) < 0.02);
  }
}

TEMPLATE_TEST_CASE("hard input: every point repeated 10x tracks like the plain scans",
                   "[odometry][hard]", FASTLO_MAPS) {
  Scanner sc_plain(box_world(), 11), sc_dup(box_world(), 11);
  Odo<TestType> plain(config_for<TestType>()), dup(config_for<TestType>());
  const SE3d T0 = drive(0);
  double max_err = 0.0, max_diff = 0.0;
  for (int k = 0; k < 10; ++k) {
    const FrameResult a = plain.process(sc_plain.scan(drive(k)));
    const std::vector<PointXYZ> s = sc_dup.scan(drive(k));
    std::vector<PointXYZ> s10;
    s10.reserve(s.size() * 10);
    for (const PointXYZ& p : s)
      for (int j = 0; j < 10; ++j) s10.push_back(p);
    const FrameResult b = dup.process(s10);
    REQUIRE(finite(b));
    CHECK(b.raw_points == 10 * a.raw_points);
    CHECK(b.frame_points == a.frame_points);
    if (k > 0) CHECK(b.status == FrameStatus::kTracked);
    max_err = std::max(max_err, trans_err(b.pose, rel(T0, drive(k))));
    max_diff = std::max(max_diff, trans_err(a.pose, b.pose));
  }
  INFO("duplicated: max error " << max_err << " m, max difference to plain " << max_diff << " m");
  CHECK(max_err < 0.02);
  CHECK(max_diff < 0.01);
}

TEMPLATE_TEST_CASE("hard input: 1e7 m coordinates are dropped, never crash",
                   "[odometry][hard]", FASTLO_MAPS) {
  Scanner sc(box_world());
  for (const double max_range : {100.0, 1e9}) {
    // max_range 1e9 lets the points past the range crop: the voxel key range must drop them.
    PipelineConfig p = synthetic_pipeline();
    p.max_range = max_range;
    Odo<TestType> odo(config_for<TestType>(p));
    track_drive(odo, sc, 0, 4);
    std::vector<PointXYZ> far = sc.scan(drive(4));
    for (PointXYZ& q : far) {
      q.x += 1e7f;
      q.y -= 1e7f;
    }
    const FrameResult r = odo.process(far);
    INFO("max_range " << max_range << ": status " << to_string(r.status) << " invalid "
                      << r.invalid_points << "/" << r.raw_points);
    REQUIRE(finite(r));
    CHECK(r.status == FrameStatus::kTooFewPoints);
    CHECK(r.invalid_points == r.raw_points);
    CHECK(trans_err(r.pose, rel(drive(0), drive(4))) < 0.02);
    // A normal scan with 10 % of its points at +-1e7 m (and some at 3e38 m) still tracks.
    for (int k = 5; k < 8; ++k) {
      std::vector<PointXYZ> s = sc.scan(drive(k));
      const std::size_t n = s.size();
      for (std::size_t i = 0; i < n / 10; ++i) {
        const float big = (i % 3 == 2) ? 3e38f : ((i % 2) ? 1e7f : -1e7f);
        s.push_back({big, 0.5f * big, 0.0f});
      }
      const FrameResult rk = odo.process(s);
      REQUIRE(finite(rk));
      CHECK(rk.status == FrameStatus::kTracked);
      CHECK(rk.invalid_points >= n / 10);
      CHECK(trans_err(rk.pose, rel(drive(0), drive(k))) < 0.02);
    }
  }
}

TEMPLATE_TEST_CASE("hard input: the sensor changes from spinning to a sparse Livox pattern",
                   "[odometry][hard]", FASTLO_MAPS) {
  const sim::World world(sim::WorldConfig{}, 5);
  sim::DriveOptions drive_opt;
  drive_opt.speed = 5.0;
  const sim::Trajectory traj = sim::Trajectory::straight(world, 2, 2, 60.0, drive_opt);
  sim::SpinningConfig spin;
  spin.distortion = false;
  spin.azimuth_steps = 1000;
  sim::LivoxConfig livox;
  livox.distortion = false;
  const int n = 14, n_spin = 6;
  const std::vector<SE3d> truth = sim::relative_to_first(sim::scan_poses(traj, n));
  Odometry<PointXYZIT, TestType> odo(
      typename Odometry<PointXYZIT, TestType>::Config{synthetic_pipeline(), {}});
  for (int k = 0; k < n; ++k) {
    const double t = 0.1 * k;
    const std::vector<PointXYZIT> scan =
        k < n_spin ? sim::render_spinning(world, traj, t, spin, 17, static_cast<std::uint64_t>(k))
                   : sim::render_livox(world, traj, t, livox, 17, static_cast<std::uint64_t>(k));
    const FrameResult r = odo.process(scan, t);
    const double e = trans_err(r.pose, truth[static_cast<std::size_t>(k)]);
    const double ed = rot_err_deg(r.pose, truth[static_cast<std::size_t>(k)]);
    INFO("frame " << k << (k < n_spin ? " spinning" : " livox") << " raw " << r.raw_points
                  << " source " << r.source_points << " status " << to_string(r.status)
                  << " err " << e << " m " << ed << " deg");
    REQUIRE(finite(r));
    if (k > 0) CHECK((r.status == FrameStatus::kTracked || r.status == FrameStatus::kDegenerate));
    CHECK(e < 0.05);
    CHECK(ed < 0.2);
  }
}

TEMPLATE_TEST_CASE("hard input: dropped frame (0.2 s stamp gap) scales the prediction with dt",
                   "[odometry][hard]", FASTLO_MAPS) {
  // 3 m/s and 1 deg per 0.1 s: an unscaled prediction would be 0.3 m short after the gap.
  auto pose = [](int k) { return drive(k, 0.3, 1.0); };
  Scanner sc(box_world());
  for (const bool scan_at_gap : {false, true}) {
    Odo<TestType> odo(config_for<TestType>());
    for (int k = 0; k < 6; ++k) odo.process(sc.scan(pose(k)), 0.1 * k);
    // Frame 6 is lost: the next one is stamped 0.7 s.
    const FrameResult r = odo.process(scan_at_gap ? sc.scan(pose(7)) : std::vector<PointXYZ>{},
                                      0.7);
    const SE3d truth = rel(pose(0), pose(7));
    INFO((scan_at_gap ? "scan" : "empty scan") << " after the gap: status " << to_string(r.status)
                                               << " err " << trans_err(r.pose, truth) << " m "
                                               << rot_err_deg(r.pose, truth) << " deg");
    REQUIRE(finite(r));
    CHECK(r.status == (scan_at_gap ? FrameStatus::kTracked : FrameStatus::kTooFewPoints));
    // Without a scan the pose is the prediction itself.
    CHECK(trans_err(r.pose, truth) < (scan_at_gap ? 0.02 : 0.03));
    CHECK(rot_err_deg(r.pose, truth) < 0.2);
    // The velocity is per second over the 0.2 s gap: 3 m/s, not 6.
    CHECK(r.velocity.head<3>().norm() == Approx(3.0).epsilon(0.05));
    for (int k = 8; k < 11; ++k) {
      const FrameResult rk = odo.process(sc.scan(pose(k)), 0.1 * k);
      REQUIRE(finite(rk));
      CHECK(rk.status == FrameStatus::kTracked);
      CHECK(trans_err(rk.pose, rel(pose(0), pose(k))) < 0.02);
    }
  }
}

TEMPLATE_TEST_CASE("hard input: sudden 2 m jump of the sensor between frames",
                   "[odometry][hard]", FASTLO_MAPS) {
  // From frame 6 on the sensor is 2 m to its left of the smooth drive (a teleport, e.g. a
  // re-mounted sensor or a bad time stamp). The jump is within max_prediction_deviation (5 m),
  // beyond the first ICP gate (1 m).
  const Vec3d jump(0.0, 2.0, 0.0);
  auto pose = [&](int k) {
    SE3d T = drive(k);
    if (k >= 6) T.translation() += jump;
    return T;
  };
  Scanner sc(box_world());
  Odo<TestType> odo(config_for<TestType>());
  int tracked_wrong = 0, lost_after = 0;
  FrameStatus jump_status = FrameStatus::kTracked;
  std::ostringstream log;
  for (int k = 0; k < 12; ++k) {
    const FrameResult r = odo.process(sc.scan(pose(k)));
    const SE3d truth = rel(pose(0), pose(k));
    const double e = trans_err(r.pose, truth);
    INFO("frame " << k << " status " << to_string(r.status) << " reg "
                  << to_string(r.registration.status) << " rejected " << r.rejected << " err "
                  << e << " m");
    log << "\n  frame " << k << " " << to_string(r.status) << " reg "
        << to_string(r.registration.status) << (r.rejected ? " rejected" : "")
        << (r.retried ? " retried" : "") << " inliers " << r.registration.inlier_ratio() << " err "
        << e;
    REQUIRE(finite(r));
    const bool accepted = trusted(r.status);
    if (k == 6) jump_status = r.status;
    if (accepted && e > 0.05) ++tracked_wrong;
    if (k >= 8 && e > 0.05) ++lost_after;
  }
  // Wanted: a pose the pipeline accepts is right; two frames after the jump it tracks again.
  INFO("jump of 2 m at frame 6:" << log.str());
  CHECK(tracked_wrong == 0);
  CHECK(lost_after == 0);
  // The jump frame says what happened: never plain "tracked".
  CHECK(jump_status != FrameStatus::kTracked);
}

namespace {
/// The same scan 100 times. Two figures: the self-registration bias (frame 1 against a map of
/// frame 0, the same scan: the registered points are a subsample of the 1.5 m source voxels, the
/// surfels or k-NN planes are fitted to all map points, so the noise does not cancel exactly)
/// and the drift, i.e. what accumulates after it: with no motion the constant-velocity
/// prediction must not walk away from a fixed point.
template <class Map>
void static_sensor() {
  Scanner sc(box_world());
  const std::vector<PointXYZ> s = sc.scan(drive(0));
  Odo<Map> odo(config_for<Map>());
  int not_tracked = 0;
  for (int k = 0; k < 100; ++k) {
    const FrameResult r = odo.process(s);
    REQUIRE(finite(r));
    if (k > 0 && r.status != FrameStatus::kTracked) ++not_tracked;
  }
  const std::vector<SE3d>& poses = odo.poses();
  double bias_t = 0.0, bias_r = 0.0, drift_t = 0.0, drift_r = 0.0;
  for (std::size_t k = 1; k < poses.size(); ++k) {
    bias_t = std::max(bias_t, poses[k].translation().norm());
    bias_r = std::max(bias_r, se3::angle(poses[k]) * 180.0 / M_PI);
    const SE3d d = se3::inverse(poses[1]) * poses[k];
    drift_t = std::max(drift_t, d.translation().norm());
    drift_r = std::max(drift_r, se3::angle(d) * 180.0 / M_PI);
  }
  INFO("self-registration bias " << bias_t << " m, " << bias_r << " deg; drift after frame 1 "
                                 << drift_t << " m, " << drift_r << " deg; frames not tracked "
                                 << not_tracked);
  CHECK(not_tracked == 0);
  // Measured (GCC 12 -O3 / clang 14 -O1): bias 0.75 / 2.35 mm (surfel), 1.7 / 2.0 mm (KD-tree);
  // drift after frame 1 0 / 0.10 mm (surfel; 0.05 / 0.01 mm before nonplanar_weight, whose
  // probe side flips at a cell's middle), 1e-12 m (KD-tree). The issue asks < 1 mm.
  CHECK(bias_t < 3e-3);
  CHECK(bias_r < 0.01);
  CHECK(drift_t < 5e-4);
  CHECK(drift_r < 1e-3);
  for (const SE3d& T : poses) REQUIRE(T.matrix().allFinite());
}
}  // namespace

TEMPLATE_TEST_CASE("hard input: static sensor, the same scan 100 times: bias < 3 mm, no drift",
                   "[odometry][hard]", FASTLO_MAPS) {
  static_sensor<TestType>();
}

namespace {
/// A 300 m corridor along x: floor z = 0, walls y = +-3 m, 3 m high. Nothing fixes x.
Cloud corridor_world() {
  Cloud c;
  fastlo_test::Rng rng(21);
  add_rect(c, rng, Vec3d(-150, -3, 0), Vec3d::UnitX(), Vec3d::UnitY(), 300, 6, 0.2);
  add_rect(c, rng, Vec3d(-150, -3, 0), Vec3d::UnitX(), Vec3d::UnitZ(), 300, 3, 0.2);
  add_rect(c, rng, Vec3d(-150, 3, 0), Vec3d::UnitX(), Vec3d::UnitZ(), 300, 3, 0.2);
  return c;
}
/// Flat ground z = 0, 200 m square: nothing fixes x, y or yaw.
Cloud field_world() {
  Cloud c;
  fastlo_test::Rng rng(22);
  add_rect(c, rng, Vec3d(-100, -100, 0), Vec3d::UnitX(), Vec3d::UnitY(), 200, 200, 0.25);
  return c;
}

/// The pipeline's own constant-velocity prediction from the estimated poses (equal stamps).
SE3d predicted(const std::vector<SE3d>& est, std::size_t k) {
  if (k < 2) return est[k - 1];
  return est[k - 1] * (se3::inverse(est[k - 2]) * est[k - 1]);
}

/// Runs a degenerate scene: the sensor moves by `step` per frame; `free` lists the world axes
/// the scene leaves unconstrained (as a unit vector per translation axis) and the expected
/// number of degenerate directions. Checks status, the constrained error and that the free
/// components stay at the prediction.
template <class Map>
void degenerate_run(const Cloud& world, const Vec3d& step, double yaw_step_deg,
                    const std::vector<Vec3d>& free_axes, bool yaw_free, std::size_t n_free) {
  Scanner sc(world, 5);
  Odo<Map> odo(config_for<Map>());
  auto truth_pose = [&](int k) {
    return pose_of(step.x() * k, step.y() * k, 1.5 + step.z() * k, yaw_step_deg * k);
  };
  const SE3d T0 = truth_pose(0);
  for (int k = 0; k < 15; ++k) {
    const FrameResult r = odo.process(sc.scan(truth_pose(k)));
    REQUIRE(finite(r));
    if (k == 0) continue;
    const std::vector<SE3d>& est = odo.poses();
    const SE3d pred = predicted(est, static_cast<std::size_t>(k));
    const SE3d dev = se3::inverse(pred) * r.pose;
    const SE3d truth = rel(T0, truth_pose(k));
    const Vec3d err = r.pose.translation() - truth.translation();
    INFO("frame " << k << " status " << to_string(r.status) << " mask "
                  << r.registration.degenerate_mask << " est " << r.pose.translation().transpose()
                  << " truth " << truth.translation().transpose() << " dev from prediction "
                  << dev.translation().transpose());
    CHECK(r.status == FrameStatus::kDegenerate);
    CHECK(r.degenerate);
    CHECK(std::bitset<32>(r.registration.degenerate_mask).count() == n_free);
    // Along the free axes: exactly the prediction (no drift from noise).
    for (const Vec3d& a : free_axes) CHECK(std::abs(a.dot(dev.translation())) < 0.01);
    if (yaw_free) CHECK(std::abs(so3::log(dev.linear()).z()) * 180.0 / M_PI < 0.05);
    // The constrained axes track the truth.
    Vec3d constrained = err;
    for (const Vec3d& a : free_axes) constrained -= a.dot(constrained) * a;
    CHECK(constrained.norm() < 0.02);
    const Vec3d w = so3::log(r.pose.linear() * truth.linear().transpose());
    CHECK(std::hypot(w.x(), w.y()) * 180.0 / M_PI < 0.1);
    if (!yaw_free) CHECK(std::abs(w.z()) * 180.0 / M_PI < 0.1);
  }
}
}  // namespace

// Forward 0.2 m a frame (unobservable), drifting 1 cm a frame towards a wall (observable).
TEST_CASE("hard input: long corridor is flagged degenerate and x stays at prediction (surfel)",
          "[odometry][hard]") {
  degenerate_run<correspondence::SurfelMap>(corridor_world(), Vec3d(0.2, 0.01, 0.0), 0.0,
                                            {Vec3d::UnitX()}, false, 1);
}

// x stays at the prediction since the whole update is remapped; roll/pitch reach 0.066 deg
// (0.109 deg, over the bound, with the k-NN planes' old flatness limit of 0.2: corner
// neighbourhoods passed as tilted planes).
TEST_CASE("hard input: long corridor is flagged degenerate and x stays at prediction (kdtree)",
          "[odometry][hard]") {
  degenerate_run<correspondence::KdTreePlaneMap>(corridor_world(), Vec3d(0.2, 0.01, 0.0), 0.0,
                                                 {Vec3d::UnitX()}, false, 1);
}

TEMPLATE_TEST_CASE("hard input: open field (ground only) is degenerate in x, y and yaw",
                   "[odometry][hard]", FASTLO_MAPS) {
  // Moves and turns (unobservable) and rises 1 cm a frame (observable).
  degenerate_run<TestType>(field_world(), Vec3d(0.2, 0.1, 0.01), 0.5,
                           {Vec3d::UnitX(), Vec3d::UnitY()}, true, 3);
}

TEMPLATE_TEST_CASE("hard input: 30 % of the points move against the scene",
                   "[odometry][hard]", FASTLO_MAPS) {
  // A platoon of box-shaped vehicles (planar faces: they make surfels like the static scene)
  // driving towards the sensor at 0.4 m per frame while the sensor drives forward.
  auto platoon = [](int k) {
    Cloud c;
    fastlo_test::Rng rng(77);
    const double dx = -0.4 * k;
    for (int i = 0; i < 6; ++i)
      for (int side = -1; side <= 1; side += 2) {
        add_vehicle(c, rng, Vec3d(-8.0 + 6.0 * i + dx, 1.0 + side * 5.0, 0.0), 2.5, 0.1);
      }
    return c;
  };
  Scanner sc(box_world());
  Odo<TestType> odo(config_for<TestType>());
  const SE3d T0 = drive(0);
  double max_e = 0.0, max_ed = 0.0, min_frac = 1.0, min_vox_frac = 1.0;
  for (int k = 0; k < 20; ++k) {
    const SE3d T = drive(k);
    const Cloud dyn_world = platoon(k);
    const std::vector<PointXYZ> stat = sc.scan(T);
    const std::vector<PointXYZ> dyn = sc.scan(T, dyn_world);
    // sc.scan(T, extra) returns the static scene followed by the platoon.
    const std::size_t n_dyn = dyn.size() - stat.size();
    const double frac = static_cast<double>(n_dyn) / static_cast<double>(dyn.size());
    const std::vector<PointXYZ> dyn_only(dyn.begin() + static_cast<std::ptrdiff_t>(stat.size()),
                                         dyn.end());
    const double vox_frac =
        static_cast<double>(preprocess::voxel_downsample(dyn_only, 1.5).size()) /
        static_cast<double>(preprocess::voxel_downsample(dyn, 1.5).size());
    min_frac = std::min(min_frac, frac);
    min_vox_frac = std::min(min_vox_frac, vox_frac);
    const FrameResult r = odo.process(dyn);
    REQUIRE(finite(r));
    if (k > 0) CHECK(r.status == FrameStatus::kTracked);
    max_e = std::max(max_e, trans_err(r.pose, rel(T0, T)));
    max_ed = std::max(max_ed, rot_err_deg(r.pose, rel(T0, T)));
  }
  INFO("moving share: >= " << min_frac << " of the raw points, >= " << min_vox_frac
                           << " of the 1.5 m source voxels; max error " << max_e << " m "
                           << max_ed << " deg");
  CHECK(min_frac >= 0.3);
  CHECK(max_e < 0.05);
  CHECK(max_ed < 0.2);
}

// Found here and fixed (docs/robustness.md): Odometry::preprocess sizes its frame voxel table
// for scan.size() / 4 + 64 voxels, and VoxelIndexTable used not to grow, so a scan with more
// distinct voxels than that (sparse points, each in its own voxel) probed forever. It grows now.
// Run in a child process with an alarm so that a hang fails the test instead of blocking it.
TEMPLATE_TEST_CASE("hard input: sparse scan (one point per voxel) does not hang",
                   "[odometry][hard]", FASTLO_MAPS) {
  // 3000 points 1 m apart on the floor: 3000 distinct 0.5 m voxels, table capacity 2048.
  std::vector<PointXYZ> sparse;
  for (int i = 0; i < 60; ++i)
    for (int j = 0; j < 50; ++j)
      sparse.push_back({static_cast<float>(i - 30) + 0.25f, static_cast<float>(j - 25) + 0.25f,
                        -1.5f});
  PipelineConfig pc = synthetic_pipeline();
  pc.reserve_scan_points = 0;  // no table reserved ahead: the frame's own size hint, 2048 slots
  std::size_t in_range = 0;  // the crop keeps [min_range, max_range]; each kept point is a voxel
  for (const PointXYZ& p : sparse) {
    const double r = std::sqrt(double(p.x) * p.x + double(p.y) * p.y + double(p.z) * p.z);
    in_range += r >= pc.min_range && r <= pc.max_range ? 1 : 0;
  }
  REQUIRE(in_range > 2048);
  const pid_t pid = fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    alarm(20);
    Odo<TestType> odo(config_for<TestType>(pc));
    const FrameResult r0 = odo.process(sparse);
    const FrameResult r1 = odo.process(sparse);
    _exit(r0.frame_points == in_range && finite(r1) ? 0 : 3);
  }
  int st = 0;
  REQUIRE(waitpid(pid, &st, 0) == pid);
  INFO("child: " << (WIFSIGNALED(st) ? "killed by signal " : "exit code ")
                 << (WIFSIGNALED(st) ? WTERMSIG(st) : WEXITSTATUS(st))
                 << " (signal 14 = SIGALRM: hung for 20 s)");
  CHECK(WIFEXITED(st));
  CHECK(WEXITSTATUS(st) == 0);
}

namespace {
/// A field of /proc/self/status in bytes ("VmRSS", "VmHWM"), or 0 when unavailable.
std::size_t proc_status_bytes(const std::string& key) {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.compare(0, key.size() + 1, key + ":") == 0)
      return static_cast<std::size_t>(std::stoull(line.substr(key.size() + 1))) * 1024u;
  return 0;
}
/// Resets the peak RSS (VmHWM) to the current RSS (Linux >= 4.0); false when not supported.
bool reset_peak_rss() {
  std::ofstream f("/proc/self/clear_refs");
  f << "5";
  f.flush();
  return static_cast<bool>(f) && proc_status_bytes("VmHWM") > 0;
}
#if defined(__SANITIZE_ADDRESS__)
constexpr bool kAsan = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
constexpr bool kAsan = true;
#else
constexpr bool kAsan = false;
#endif
#else
constexpr bool kAsan = false;
#endif
}  // namespace

// Resource bounds: a 5-million-point scan (80 MB as a KITTI .bin). The reader's limit is
// configurable and reported as an error naming the file; under the default limit the scan is
// read, and the odometry registers it with memory proportional to its voxels, not its points.
TEMPLATE_TEST_CASE("hard input: a 5-million-point scan: reader limit, bounded memory",
                   "[odometry][hard][resources]", FASTLO_MAPS) {
  constexpr std::size_t kPoints = 5'000'000;
  Scanner sc(box_world());
  Odo<TestType> odo(config_for<TestType>());
  const SE3d T0 = drive(0);
  for (int k = 0; k < 3; ++k) REQUIRE(finite(odo.process(sc.scan(drive(k)))));
  // Frame 3 densified to 5M points: every point of the scan repeated with 1 cm jitter.
  const std::vector<PointXYZ> base = sc.scan(drive(3));
  REQUIRE(!base.empty());
  std::vector<PointXYZI> dense;
  dense.reserve(kPoints);
  fastlo_test::Rng rng(5);
  for (std::size_t i = 0; dense.size() < kPoints; ++i) {
    const PointXYZ& p = base[i % base.size()];
    dense.push_back({p.x + static_cast<float>(0.01 * rng.normal()),
                     p.y + static_cast<float>(0.01 * rng.normal()),
                     p.z + static_cast<float>(0.01 * rng.normal()), 0.0f});
  }
  // One directory per map type: ctest runs the two cases in parallel.
  const auto dir = fastlo_test::tmp_dir(
      std::is_same_v<TestType, correspondence::SurfelMap> ? "hard_5m_surfel" : "hard_5m_kdtree");
  const auto file = dir / "000000.bin";
  io::write_kitti_bin(file, dense);
  dense.clear();
  dense.shrink_to_fit();

  // A limit below the scan: an IoError naming the file and the limit, nothing allocated for it.
  io::ReadOptions small;
  small.max_points = 1'000'000;
  try {
    (void)io::read_kitti_bin<PointXYZI>(file, small);
    FAIL("a 5M-point file was read under max_points = 1,000,000");
  } catch (const io::IoError& e) {
    const std::string what = e.what();
    INFO(what);
    CHECK(what.find(file.string()) != std::string::npos);
    CHECK(what.find("max_points (1000000)") != std::string::npos);
  }

  // The default limit (20M) reads it; the frame is registered with bounded extra memory.
  const std::vector<PointXYZ> scan = [&] {
    std::vector<PointXYZ> s;
    for (const PointXYZI& p : io::read_kitti_bin<PointXYZI>(file)) s.push_back({p.x, p.y, p.z});
    return s;
  }();
  REQUIRE(scan.size() == kPoints);
  const bool peak_known = reset_peak_rss();
  const std::size_t rss0 = proc_status_bytes("VmRSS");
  const FrameResult r = odo.process(scan);
  const std::size_t peak = proc_status_bytes("VmHWM");
  const std::size_t grown = peak > rss0 ? peak - rss0 : 0;
  const SE3d truth = rel(T0, drive(3));
  INFO("status " << to_string(r.status) << ", error " << trans_err(r.pose, truth) << " m "
                 << rot_err_deg(r.pose, truth) << " deg; frame voxels " << r.frame_points
                 << "; peak RSS grew by " << grown / (1024.0 * 1024.0) << " MiB (input "
                 << scan.size() * sizeof(PointXYZ) / (1024.0 * 1024.0) << " MiB)");
  REQUIRE(finite(r));
  CHECK(r.status == FrameStatus::kTracked);
  CHECK(trans_err(r.pose, truth) < 0.02);
  CHECK(rot_err_deg(r.pose, truth) < 0.1);
  // Per-frame buffers scale with the voxels kept, not the points: measured 4-5 MiB for this
  // 57 MiB input (64 MiB more before the voxel table's size hint was capped). Sanitizer builds
  // keep freed memory in quarantine: no bound there.
  if (!peak_known) WARN("/proc/self/clear_refs cannot reset the peak RSS here: bound not checked");
  if (!kAsan && peak_known) CHECK(grown < scan.size() * sizeof(PointXYZ) / 4);
  std::filesystem::remove_all(dir);
}

// 30 % of the *source voxels* moving: the moving platoon case above is dense near the sensor,
// ~6 % of the 1.5 m source voxels. Here a fleet of box vehicles spread over the whole 40 m
// range drives at 0.4 m a frame along +x while the sensor drives through the box world.
TEMPLATE_TEST_CASE("hard input: 30 % of the source voxels move against the scene",
                   "[odometry][hard]", FASTLO_MAPS) {
  auto fleet = [](int k) {
    Cloud c;
    fastlo_test::Rng rng(78);
    const double dx = 0.4 * k;
    for (int i = -5; i <= 5; ++i)
      for (int j = -5; j <= 5; ++j) {
        if (std::abs(i) + std::abs(j) <= 1) continue;  // keep the sensor's own spot free
        add_vehicle(c, rng, Vec3d(7.0 * i + dx, 7.0 * j + 0.5, 0.0), 2.0, 0.3);
      }
    return c;
  };
  Scanner sc(box_world());
  Odo<TestType> odo(config_for<TestType>());
  const SE3d T0 = drive(0);
  double max_e = 0.0, max_ed = 0.0, min_vox_frac = 1.0;
  int not_tracked = 0;
  for (int k = 0; k < 20; ++k) {
    const SE3d T = drive(k);
    const std::vector<PointXYZ> stat = sc.scan(T);
    const std::vector<PointXYZ> all = sc.scan(T, fleet(k));
    const std::vector<PointXYZ> moving(all.begin() + static_cast<std::ptrdiff_t>(stat.size()),
                                       all.end());
    // Share of the source voxels (1.5 m) that hold a moving point.
    const double vox_frac =
        static_cast<double>(preprocess::voxel_downsample(moving, 1.5).size()) /
        static_cast<double>(preprocess::voxel_downsample(all, 1.5).size());
    min_vox_frac = std::min(min_vox_frac, vox_frac);
    const FrameResult r = odo.process(all);
    REQUIRE(finite(r));
    if (k > 0 && r.status != FrameStatus::kTracked) ++not_tracked;
    max_e = std::max(max_e, trans_err(r.pose, rel(T0, T)));
    max_ed = std::max(max_ed, rot_err_deg(r.pose, rel(T0, T)));
  }
  INFO("moving share >= " << min_vox_frac << " of the 1.5 m source voxels; frames not tracked "
                          << not_tracked << "; max error " << max_e << " m " << max_ed
                          << " deg");
  CHECK(min_vox_frac >= 0.3);
  CHECK(not_tracked == 0);
  CHECK(max_e < 0.05);
  CHECK(max_ed < 0.2);
}

TEMPLATE_TEST_CASE("hard input: a scan of another place is not reported tracked, and the drive "
                   "goes on",
                   "[odometry][hard]", FASTLO_MAPS) {
  // Frame 6 is a scan of a corridor, not of the box world the drive is in (a swapped file, a
  // sensor on another vehicle): whatever its registration finds, it fails the plausibility
  // checks against the recent frames. It must not be reported as a trusted pose, must not
  // enter the map, and the frames after it track as if it had not been there.
  Scanner boxes(box_world()), elsewhere(corridor_world());
  Odo<TestType> odo(config_for<TestType>());
  std::ostringstream log;
  for (int k = 0; k < 12; ++k) {
    const FrameResult r = odo.process(k == 6 ? elsewhere.scan(drive(k)) : boxes.scan(drive(k)));
    REQUIRE(finite(r));
    const double e = trans_err(r.pose, rel(drive(0), drive(k)));
    log << "\n  frame " << k << " " << to_string(r.status) << " inliers "
        << r.registration.inlier_ratio() << " err " << e;
    INFO("a corridor scan at frame 6:" << log.str());
    if (k == 6) {
      CHECK_FALSE(trusted(r.status));
      CHECK_FALSE(r.keyframe);
    } else if (k > 0) {
      CHECK(trusted(r.status));
      CHECK(e < 0.02);
    }
  }
}

TEMPLATE_TEST_CASE("hard input: a first scan of noise: the map starts again, the drive tracks",
                   "[odometry][hard]", FASTLO_MAPS) {
  // Scan 0 is 20k points of uniform noise in the sensor's range (a corrupt file of the right
  // size): it makes a map that answers no later scan. After PipelineConfig::restart_after such
  // frames the map starts again from the current frame, and the drive tracks from there.
  Scanner sc(box_world());
  Odo<TestType> odo(config_for<TestType>());
  fastlo_test::Rng rng(3);
  std::vector<PointXYZ> noise(20000);
  for (PointXYZ& p : noise) {
    p.x = static_cast<float>(rng.uniform(-30.0, 30.0));
    p.y = static_cast<float>(rng.uniform(-30.0, 30.0));
    p.z = static_cast<float>(rng.uniform(-5.0, 5.0));
  }
  CHECK(odo.process(noise).status == FrameStatus::kFirstFrame);
  const int restart = odo.config().pipeline.restart_after;
  REQUIRE(restart == 3);
  SE3d restart_pose = SE3d::Identity();
  for (int k = 1; k <= restart; ++k) {
    const FrameResult r = odo.process(sc.scan(drive(k)));
    INFO("frame " << k << " " << to_string(r.status) << " reg "
                  << to_string(r.registration.status) << ": "
                  << explain(r, odo.config().pipeline));
    REQUIRE(finite(r));
    CHECK(r.status == FrameStatus::kPredictionOnly);
    CHECK(r.registration.status == RegistrationStatus::kTooFewMatches);
    CHECK(r.map_restarted == (k == restart));
    CHECK(r.keyframe == (k == restart));
    CHECK_THAT(explain(r, odo.config().pipeline),
               Catch::Contains("registered points matched the map, fewer than "
                               "registration.min_matches = 30; pose = prediction"));
    restart_pose = r.pose;
  }
  // The world is now the restarted frame's predicted pose: later poses relative to it follow
  // the true motion from that frame.
  for (int k = restart + 1; k < restart + 8; ++k) {
    const FrameResult r = odo.process(sc.scan(drive(k)));
    REQUIRE(finite(r));
    const SE3d truth = rel(drive(restart), drive(k));
    const SE3d est = se3::inverse(restart_pose) * r.pose;
    INFO("frame " << k << " " << to_string(r.status) << " err " << trans_err(est, truth) << " m "
                  << rot_err_deg(est, truth) << " deg");
    CHECK(trusted(r.status));
    CHECK(explain(r, odo.config().pipeline).empty());
    CHECK(trans_err(est, truth) < 0.02);
    CHECK(rot_err_deg(est, truth) < 0.1);
  }
}
