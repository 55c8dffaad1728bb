// SPDX-License-Identifier: MIT
// The registration core on real scan pairs (issue: registration core, "Real data"):
//  - KITTI real6: scan 000001 against a map of scan 000000, both correspondence policies;
//  - the small_gicp pair against small_gicp's own estimate T_target_source.txt;
//  - the Livox MID-100 pair, a ~16.25 deg turn in place, from guesses 5 deg off, and the basin.
// Maps and sources are built the way the odometry builds them (voxel-downsampled world points).
#include <fastlo/correspondence/kdtree_plane.hpp>
#include <fastlo/correspondence/surfel_map.hpp>
#include <fastlo/io/kitti.hpp>
#include <fastlo/io/pcd.hpp>
#include <fastlo/io/ply.hpp>
#include <fastlo/kernel/huber.hpp>
#include <fastlo/kernel/pko.hpp>
#include <fastlo/point/types.hpp>
#include <fastlo/preprocess/voxel_downsample.hpp>
#include <fastlo/registration/point_to_plane.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <fstream>
#include <vector>

#include "test_data.hpp"

using namespace fastlo;

namespace {

Cloud downsampled(const std::vector<PointXYZI>& in, double voxel) {
  Cloud out;
  for (const PointXYZI& p : preprocess::voxel_downsample(in, voxel))
    out.push_back(Vec3f(p.x, p.y, p.z));
  return out;
}

template <class Map>
RegistrationResult align(const Map& map, const Cloud& source, const SE3d& guess,
                         const RegistrationConfig& rc = {}) {
  kernel::Huber k;
  return register_point_to_plane(source, map, k, guess, rc);
}

double yaw_deg(const SE3d& T) { return so3::log(T.linear()).z() * 180.0 / M_PI; }
double angle_deg(const SE3d& T) { return so3::log(T.linear()).norm() * 180.0 / M_PI; }

std::vector<PointXYZI> kitti_scan(const std::filesystem::path& dir, const char* name) {
  std::vector<PointXYZI> s;
  io::read_kitti_bin(dir / name, s);
  return s;
}

}  // namespace

TEMPLATE_TEST_CASE("KITTI real6: scan 1 against a map of scan 0 moves ~0.7 m forward",
                   "[registration][real]", correspondence::SurfelMap,
                   correspondence::KdTreePlaneMap) {
  FASTLO_REQUIRE_DATA(dir, "kitti/real6/velodyne");
  const std::vector<PointXYZI> s0 = kitti_scan(dir, "000000.bin"), s1 = kitti_scan(dir, "000001.bin");
  // The odometry's defaults: 0.5 m frame voxels into the map, 1.0-1.5 m voxels to register;
  // with weak planes off (the default) and on.
  for (double weak : {0.0, 1.0}) {
    typename TestType::Config mc;
    mc.weak_weight = weak;
    TestType map(mc);
    map.insert(downsampled(s0, 0.5), Vec3d::Zero());
    for (double source_voxel : {0.5, 1.0, 1.5}) {
      const RegistrationResult r = align(map, downsampled(s1, source_voxel), SE3d::Identity());
      const Vec3d t = r.pose.translation();
      INFO("weak planes " << weak << ", source voxel " << source_voxel << ": "
                          << to_string(r.status) << " after " << r.iterations
                          << " iterations, t = " << t.transpose() << ", yaw " << yaw_deg(r.pose)
                          << " deg, inliers " << r.inliers << "/" << r.source_points);
      REQUIRE(r.ok());
      CHECK(t.x() > 0.65);  // forward is +x in the Velodyne frame
      CHECK(t.norm() < 0.78);
      CHECK(std::abs(t.y()) < 0.05);
      CHECK(std::abs(t.z()) < 0.05);
      CHECK(std::abs(yaw_deg(r.pose)) < 0.5);
      CHECK_FALSE(r.degenerate);
      // Matched = inside the final adaptive gate, on a planar surfel or a weak plane. Measured
      // 21-30 % (surfel) and 31-41 % (kd-tree) with planar matches only, 36-49 % and 44-57 %
      // with weak planes. Far below the 90 % the issue hoped for, and not reachable by a plane
      // residual against a map of ONE scan: 7-15 % of the source points fall in no occupied cell
      // at all (new view, far range), 5-11 % in cells of fewer than 3 points, 14-17 % in cells
      // whose points lie on a line (one far ground ring), docs/benchmarks.md. The floors catch a
      // regression.
      CHECK(r.inlier_ratio() > (weak > 0.0 ? 0.3 : 0.18));
      WARN("real6 " << (std::is_same_v<TestType, correspondence::SurfelMap> ? "surfel" : "kdtree")
                    << " weak " << weak << " source voxel " << source_voxel << ": |t| " << t.norm()
                    << " m, yaw " << yaw_deg(r.pose) << " deg, matched " << r.inlier_ratio());
    }
  }
}

TEMPLATE_TEST_CASE("KITTI real6 with PKO: re-weighting each linearisation converges in fewer steps",
                   "[registration][real][pko]", correspondence::SurfelMap,
                   correspondence::KdTreePlaneMap) {
  FASTLO_REQUIRE_DATA(dir, "kitti/real6/velodyne");
  const std::vector<PointXYZI> s0 = kitti_scan(dir, "000000.bin"), s1 = kitti_scan(dir, "000001.bin");
  TestType map;
  map.insert(downsampled(s0, 0.5), Vec3d::Zero());
  const Cloud source = downsampled(s1, 1.5);
  // PKO's threshold settles near the residuals' spread (~1 cm here), where one IRLS weighting
  // per Gauss-Newton step converges only linearly. RegistrationConfig::reweight_iterations
  // iterates the weights on each linearisation first; the fixed point is the same.
  RegistrationResult r[2];
  for (int reweight : {0, 1}) {
    RegistrationConfig rc;
    rc.max_iterations = 30;
    rc.reweight_iterations = reweight ? 10 : 0;
    kernel::Pko k;
    r[reweight] = register_point_to_plane(source, map, k, SE3d::Identity(), rc);
    const Vec3d t = r[reweight].pose.translation();
    INFO("reweight_iterations " << rc.reweight_iterations << ": " << to_string(r[reweight].status)
                                << " after " << r[reweight].iterations << " iterations, t = "
                                << t.transpose() << ", yaw " << yaw_deg(r[reweight].pose));
    REQUIRE(r[reweight].ok());
    CHECK(t.x() > 0.65);
    CHECK(t.norm() < 0.78);
    CHECK(std::abs(yaw_deg(r[reweight].pose)) < 0.5);
    WARN("real6 PKO " << (std::is_same_v<TestType, correspondence::SurfelMap> ? "surfel" : "kdtree")
                      << " reweight_iterations " << rc.reweight_iterations << ": "
                      << to_string(r[reweight].status) << " after " << r[reweight].iterations
                      << " iterations, |t| " << t.norm() << " m");
  }
  CHECK(r[1].status == RegistrationStatus::kConverged);
  CHECK(r[1].iterations * 3 <= r[0].iterations * 2);
  // Both reach the same minimum (the first within its own tolerance, more slowly).
  CHECK((r[1].pose.translation() - r[0].pose.translation()).norm() < 2e-3);
  CHECK(so3::log(r[1].pose.linear() * r[0].pose.linear().transpose()).norm() < 1e-4);
}

TEMPLATE_TEST_CASE("small_gicp pair lands within 5 cm and 0.5 deg of T_target_source",
                   "[registration][real]", correspondence::SurfelMap,
                   correspondence::KdTreePlaneMap) {
  FASTLO_REQUIRE_DATA(dir, "pairs/small_gicp");
  const auto source = io::read_ply<PointXYZI>(dir / "source.ply");
  const auto target = io::read_ply<PointXYZI>(dir / "target.ply");
  std::ifstream f(dir / "T_target_source.txt");
  Eigen::Matrix4d M;
  for (int i = 0; i < 16; ++i) REQUIRE(static_cast<bool>(f >> M(i / 4, i % 4)));
  SE3d reference;
  reference.matrix() = M;
  REQUIRE(reference.translation().norm() > 0.4);  // a real motion, not identity

  typename TestType::Config mc;
  mc.voxel_size = 0.25;  // an indoor-scale scene: finer map voxels than KITTI's 0.5 m
  TestType map(mc);
  map.insert(downsampled(target, 0.25), Vec3d::Zero());
  for (double source_voxel : {0.25, 0.5}) {
    const RegistrationResult r = align(map, downsampled(source, source_voxel), SE3d::Identity());
    const SE3d err = se3::inverse(reference) * r.pose;
    INFO("source voxel " << source_voxel << ": " << to_string(r.status) << ", error "
                         << err.translation().norm() << " m / " << angle_deg(err) << " deg");
    REQUIRE(r.ok());
    CHECK(err.translation().norm() < 0.05);
    CHECK(angle_deg(err) < 0.5);
    WARN("small_gicp " << (std::is_same_v<TestType, correspondence::SurfelMap> ? "surfel" : "kdtree")
                       << " source voxel " << source_voxel << ": "
                       << err.translation().norm() * 100 << " cm, " << angle_deg(err) << " deg");
  }
}

namespace {

/// Rotation angle between rows 12 and 13 of platform_poses.json (tx ty tz qw qx qy qz a line).
double mid100_reference_angle_deg(const std::filesystem::path& json) {
  std::ifstream f(json);
  std::vector<Eigen::Quaterniond> q;
  double tx, ty, tz, w, x, y, z;
  while (f >> tx >> ty >> tz >> w >> x >> y >> z) q.emplace_back(w, x, y, z);
  REQUIRE(q.size() > 13);
  return Eigen::AngleAxisd(q[12].normalized().conjugate() * q[13].normalized()).angle() * 180.0 /
         M_PI;
}

/// Coarse-to-fine for a large rotation from one dense scan: a 1 m surfel map with a 3 m first
/// gate finds the basin, a 0.5 m map with a 1 m gate refines. Both skip the planarity test (the
/// accumulated MID-100 clouds are thick: with the KITTI thresholds only ~3 % of points match and
/// ICP stalls at the guess); the robust kernel and the adaptive gate handle the clutter.
struct Mid100Aligner {
  correspondence::SurfelMap coarse, fine;
  Cloud coarse_source, fine_source;

  static correspondence::SurfelMapConfig map_config(double voxel) {
    correspondence::SurfelMapConfig c;
    c.voxel_size = voxel;
    c.neighbor_margin = 0.6 * voxel;
    c.max_thickness = 1.0;
    c.max_flatness = 1.0;
    c.min_planarity = 0.0;
    return c;
  }
  Mid100Aligner(const std::vector<PointXYZI>& target, const std::vector<PointXYZI>& source)
      : coarse(map_config(1.0)), fine(map_config(0.5)) {
    coarse.insert(downsampled(target, 0.25), Vec3d::Zero());
    fine.insert(downsampled(target, 0.125), Vec3d::Zero());
    coarse_source = downsampled(source, 0.5);
    fine_source = downsampled(source, 0.25);
  }
  RegistrationResult operator()(const SE3d& guess) const {
    RegistrationConfig c1;
    c1.max_iterations = 50;
    c1.max_correspondence_distance = 3.0;
    c1.min_correspondence_distance = 0.2;
    const RegistrationResult r1 = align(coarse, coarse_source, guess, c1);
    RegistrationConfig c2;
    c2.max_iterations = 30;
    c2.max_correspondence_distance = 1.0;
    return align(fine, fine_source, r1.pose, c2);
  }
};

SE3d yaw_guess(double deg) {
  SE3d T = SE3d::Identity();
  T.linear() = Eigen::AngleAxisd(deg * M_PI / 180.0, Vec3d::UnitZ()).toRotationMatrix();
  return T;
}

}  // namespace

TEST_CASE("Livox MID-100 pair: a 16.25 deg turn in place from guesses 5 deg off",
          "[registration][real]") {
  FASTLO_REQUIRE_DATA(dir, "livox/mid100_pair");
  const double reference = mid100_reference_angle_deg(dir / "platform_poses.json");
  REQUIRE(reference == Approx(16.25).margin(0.05));
  const auto target = io::read_pcd<PointXYZI>(dir / "12.pcd");
  const auto source = io::read_pcd<PointXYZI>(dir / "13.pcd");
  const Mid100Aligner aligner(target, source);

  // From identity the plain single-stage ICP fails here (the data's own warning); the turn is
  // about the sensor's z axis (the platform turns in place and the unit is mounted level).
  for (double off : {-5.0, 5.0}) {
    const RegistrationResult r = aligner(yaw_guess(reference + off));
    INFO("guess " << off << " deg off: " << to_string(r.status) << ", angle " << angle_deg(r.pose)
                  << " deg, t " << r.pose.translation().transpose());
    REQUIRE(r.ok());
    CHECK(std::abs(angle_deg(r.pose) - reference) < 0.3);
    CHECK(r.pose.translation().norm() < 0.1);  // in place, up to the unknown lever arm
  }

  // The basin: the guesses (2.5 deg steps) that still land within 0.3 deg. Reported, and
  // asserted to contain at least [-5, +5] deg around the reference.
  double lo = 0.0, hi = 0.0;
  for (double off = 0.0; off >= -15.0; off -= 2.5) {
    if (std::abs(angle_deg(aligner(yaw_guess(reference + off)).pose) - reference) >= 0.3) break;
    lo = off;
  }
  for (double off = 0.0; off <= 40.0; off += 2.5) {
    if (std::abs(angle_deg(aligner(yaw_guess(reference + off)).pose) - reference) >= 0.3) break;
    hi = off;
  }
  CHECK(lo <= -5.0);
  CHECK(hi >= 5.0);
  WARN("MID-100 pair: reference " << reference << " deg; converges within 0.3 deg from guesses "
                                  << lo << " to +" << hi << " deg off (2.5 deg steps)");
}
