// SPDX-License-Identifier: MIT
// The pipeline on real scans: KITTI real6 (moving car) and pjlab_static5 (parked car).
#include <fastlo/io/kitti.hpp>
#include <fastlo/kernel/huber.hpp>
#include <fastlo/odometry/odometry.hpp>
#include <fastlo/point/types.hpp>

#include <catch2/catch.hpp>

#include <cstdio>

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
