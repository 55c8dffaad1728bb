// SPDX-License-Identifier: MIT
// The pipeline on real scans: KITTI real6 (moving car) and pjlab_static5 (parked car).
#include <fastlo/correspondence/kdtree_plane.hpp>
#include <fastlo/io/kitti.hpp>
#include <fastlo/kernel/huber.hpp>
#include <fastlo/kernel/pko.hpp>
#include <fastlo/odometry/odometry.hpp>
#include <fastlo/point/types.hpp>

#include <catch2/catch.hpp>

#include <cstdio>
#include <type_traits>
#include <utility>

#include "test_data.hpp"

using namespace fastlo;

TEST_CASE("surfel odometry on KITTI real6: ~0.7 m forward per scan, small yaw", "[odometry][real]") {
  FASTLO_REQUIRE_DATA(dir, "kitti/real6/velodyne");
  // KITTI odometry scans are already motion-compensated (GPS/IMU): no deskew.
  Odometry<PointXYZI>::Config cfg;
  cfg.pipeline.deskew = false;
  Odometry<PointXYZI> odo(cfg);
  std::vector<PointXYZI> scan;
  for (int i = 0; i < 6; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "%06d.bin", i);
    scan.clear();
    io::read_kitti_bin(dir / name, scan);
    const FrameResult r = odo.process(scan);
    INFO("frame " << i << " status " << to_string(r.status) << " reg "
                  << to_string(r.registration.status) << " inliers " << r.registration.inliers
                  << "/" << r.source_points << " ms " << r.timing.total_ms);
    if (i > 0) {
      CHECK(r.status == FrameStatus::kTracked);
      const SE3d step = se3::inverse(odo.poses()[i - 1]) * odo.poses()[i];
      const double yaw = std::abs(so3::log(step.linear()).z()) * 180 / M_PI;
      INFO("step " << step.translation().transpose() << " yaw " << yaw);
      CHECK(step.translation().norm() > 0.65);
      CHECK(step.translation().norm() < 0.78);
      CHECK(yaw < 0.5);
      WARN("frame " << i << " step " << step.translation().transpose() << " yaw " << yaw << " ms "
                    << r.timing.total_ms << " pre " << r.timing.preprocess_ms << " reg "
                    << r.timing.register_ms << " map " << r.timing.map_ms << " iters "
                    << r.registration.iterations << " src " << r.source_points << " frame "
                    << r.frame_points);
    }
  }
}

#include <fastlo/io/pcd.hpp>

#include <algorithm>
#include <filesystem>

TEST_CASE("a parked vehicle stays at identity: pjlab_static5 and one scan fed 100 times",
          "[odometry][real]") {
  FASTLO_REQUIRE_DATA(dir, "pcd/pjlab_static5");
  std::vector<std::filesystem::path> files;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().extension() == ".pcd") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  REQUIRE(files.size() == 5);
  Odometry<PointXYZIT> odo;  // per-point timestamps: deskew on, with zero motion it is a no-op
  for (const auto& f : files) {
    const FrameResult r = odo.process(io::read_pcd<PointXYZIT>(f));
    INFO(f.filename() << " status " << to_string(r.status));
    CHECK(r.pose.translation().norm() < 0.02);
    CHECK(se3::angle(r.pose) * 180 / M_PI < 0.1);
  }
  Odometry<PointXYZIT> same;
  const auto scan = io::read_pcd<PointXYZIT>(files.front());
  for (int i = 0; i < 100; ++i) {
    const FrameResult r = same.process(scan, 0.1 * i);
    REQUIRE(r.pose.matrix().allFinite());
  }
  // Registering a scan to a map of itself has a small fixed bias (a few mm: the surfels are
  // fitted from all raw points, the registered points are a subsample, and the robust kernel
  // sees skewed clutter); what must not happen is accumulation: frames 1..99 stay put.
  const SE3d d = se3::inverse(same.poses()[1]) * same.poses().back();
  CHECK(d.translation().norm() < 1e-3);
  CHECK(se3::angle(d) < 1e-4);
  CHECK(same.poses().back().translation().norm() < 0.01);
}

namespace {
// real6's first scan registered against a map made of itself (the true motion is zero): the
// translation of the second frame's pose, with and without PipelineConfig::spread_sources.
template <class Map, class Kernel>
double self_registration_error(const std::vector<PointXYZI>& scan, bool spread, double& angle) {
  typename Odometry<PointXYZI, Map, Kernel>::Config cfg;
  cfg.pipeline.spread_sources = spread ? SpreadSources::kOn : SpreadSources::kOff;
  Odometry<PointXYZI, Map, Kernel> odo(cfg);
  odo.process(scan);
  const FrameResult r = odo.process(scan);
  INFO("status " << to_string(r.status));
  CHECK(r.status == FrameStatus::kTracked);
  angle = se3::angle(r.pose) * 180.0 / M_PI;
  return r.pose.translation().norm();
}
}  // namespace

TEMPLATE_TEST_CASE("a real scan against a map of itself: spread sources come closer to identity",
                   "[odometry][real][spread]",
                   (std::pair<correspondence::SurfelMap, kernel::Pko>),
                   (std::pair<correspondence::SurfelMap, kernel::Huber>)) {
  using Map = typename TestType::first_type;
  using Kernel = typename TestType::second_type;
  FASTLO_REQUIRE_DATA(dir, "kitti/real6/velodyne");
  std::vector<PointXYZI> scan;
  io::read_kitti_bin(dir / "000000.bin", scan);
  double a_off = 0.0, a_on = 0.0;
  const double off = self_registration_error<Map, Kernel>(scan, false, a_off);
  const double on = self_registration_error<Map, Kernel>(scan, true, a_on);
  WARN("self-registration: " << off * 1e3 << " mm " << a_off << " deg without spread, "
                             << on * 1e3 << " mm " << a_on << " deg with");
  // A planar source voxel with its spread is exact against its own cell's surfel; what is
  // left comes from the voxels registered by one point (edges, clutter), matched to the planes
  // of neighbouring cells, whose residuals of a few centimetres Huber's 0.1 m threshold takes
  // at full weight and PKO's adaptive one does not (docs/benchmarks.md, "Spread sources").
  if (std::is_same_v<Kernel, kernel::Pko>) {
    CHECK(on < 0.0025);
    CHECK(a_on < 0.005);
    CHECK(on < off / 3.0);
  } else {
    CHECK(on < off);
    CHECK(a_on < 0.75 * a_off);
  }
}
