// SPDX-License-Identifier: MIT
// custom_point_type: run fastlo on your own point struct, adapted by one PointTraits
// specialisation (docs/customization.md#point-types).
//
// The struct below stores double coordinates, a 16-bit intensity and a nanosecond time offset,
// as some drivers do. fastlo never touches its members: it calls PointTraits<DriverPoint>.
// Because the traits provide time(), the pipeline deskews each scan with the per-point times.
// The program scans a synthetic room (examples/common/run_synthetic.hpp) from a sensor moving
// 0.2 m and 0.5 deg per scan, runs Odometry<DriverPoint>, prints the recovered motion and exits
// 1 if it is off by more than 5 mm or 0.02 deg per scan on average.
#include "run_synthetic.hpp"

#include <fastlo/odometry/odometry.hpp>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <vector>

/// A driver's point: not something fastlo knows.
struct DriverPoint {
  double xyz[3];
  std::uint16_t intensity;
  std::uint32_t t_ns;  ///< time since the scan started, nanoseconds
};

/// The one adaptation: required x(), y(), z(); optional intensity() and time() (seconds) are
/// detected. kDefined = true tells fastlo the specialisation is deliberate.
template <>
struct fastlo::PointTraits<DriverPoint> {
  static constexpr bool kDefined = true;
  static float x(const DriverPoint& p) { return static_cast<float>(p.xyz[0]); }
  static float y(const DriverPoint& p) { return static_cast<float>(p.xyz[1]); }
  static float z(const DriverPoint& p) { return static_cast<float>(p.xyz[2]); }
  static float intensity(const DriverPoint& p) { return p.intensity; }
  static double time(const DriverPoint& p) { return 1e-9 * p.t_ns; }
};

int main() {
  using namespace fastlo;
  namespace syn = app::synthetic;
  const syn::Scene scene = syn::room_scene();
  const syn::ScanParams sp;
  Vec6d xi = Vec6d::Zero();
  xi(0) = 0.2;                    // metres forward per scan
  xi(5) = 0.5 * M_PI / 180.0;     // yaw per scan
  const int frames = 20;

  Odometry<DriverPoint>::Config cfg;  // SurfelMap + Huber, defaults for a spinning sensor
  cfg.pipeline.min_range = 0.5;
  cfg.pipeline.voxel_size = 0.25;
  cfg.pipeline.source_voxel_size = 0.5;
  cfg.map.voxel_size = 0.25;
  Odometry<DriverPoint> odo(cfg);

  std::vector<DriverPoint> points;
  for (int k = 0; k < frames; ++k) {
    points.clear();
    syn::scan(scene, k, xi, sp, [&](float x, float y, float z, double t) {
      points.push_back({{x, y, z}, 100, static_cast<std::uint32_t>(t * 1e9)});
    });
    const FrameResult r = odo.process(points);
    if (k > 0 && r.status != FrameStatus::kTracked)
      std::printf("frame %d: %s\n", k, to_string(r.status));
  }

  // Truth: the last scan is exp(xi)^(frames - 1) from the first (both at mid-sweep).
  const SE3d truth = se3::exp(xi * (frames - 1));
  const SE3d est = se3::inverse(odo.poses().front()) * odo.poses().back();
  const SE3d err = se3::inverse(truth) * est;
  const double e_t = err.translation().norm() / (frames - 1);
  const double e_r = se3::angle(err) * 180.0 / M_PI / (frames - 1);
  std::printf("custom_point_type: %d scans, recovered %.4f m and %.4f deg per scan "
              "(truth %.4f m, %.4f deg); error per scan %.5f m %.5f deg\n",
              frames, est.translation().norm() / (frames - 1),
              so3::log(est.linear()).z() * 180.0 / M_PI / (frames - 1),
              truth.translation().norm() / (frames - 1), xi(5) * 180.0 / M_PI, e_t, e_r);
  const bool ok = e_t < 0.005 && e_r < 0.02;
  std::printf("%s\n", ok ? "OK" : "FAILED: recovered motion is off");
  return ok ? 0 : 1;
}
