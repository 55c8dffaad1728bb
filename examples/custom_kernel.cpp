// SPDX-License-Identifier: MIT
// custom_kernel: plug your own robust kernel into fastlo (docs/customization.md#robust-kernels).
//
// A kernel is any class with `double weight(double abs_residual) const`: the IRLS weight of a
// point-to-plane residual (metres). Here: the Fair M-estimator, rho(r) = c^2 (|r|/c -
// ln(1 + |r|/c)), whose weight rho'(r)/r = 1 / (1 + |r|/c) decays like c/|r| (Huber-like) but
// smoothly. The program scans a synthetic room (examples/common/run_synthetic.hpp) in which 15 %
// of the returns are clutter (dust, people: random ranges short of the wall), runs
// Odometry<PointXYZIT, SurfelMap, Fair>, prints the recovered motion and exits 1 when it is off
// by more than 5 mm or 0.02 deg per scan on average.
#include "run_synthetic.hpp"

#include <fastlo/correspondence/surfel_map.hpp>
#include <fastlo/odometry/odometry.hpp>
#include <fastlo/point/types.hpp>

#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

/// Fair's parameters, at namespace scope (a nested aggregate with default member initialisers
/// cannot be a default argument inside its own class).
struct FairConfig {
  double c = 0.05;  ///< scale in metres: weight 1/2 at |r| = c
};

/// The Fair kernel. Optional extras: a Config aggregate (for configs), and an
/// update(const double* abs_residuals, std::size_t n, int iteration) hook for adaptive kernels.
class Fair {
 public:
  using Config = FairConfig;
  explicit Fair(const Config& cfg = Config()) : inv_c_(1.0 / cfg.c) {}
  double weight(double abs_residual) const { return 1.0 / (1.0 + abs_residual * inv_c_); }

 private:
  double inv_c_;
};

int main() {
  using namespace fastlo;
  namespace syn = app::synthetic;
  const syn::Scene scene = syn::room_scene();
  const syn::ScanParams sp;
  Vec6d xi = Vec6d::Zero();
  xi(0) = 0.15;                  // metres forward per scan
  xi(1) = 0.05;                  // and sideways
  xi(5) = -0.8 * M_PI / 180.0;   // yaw per scan
  const int frames = 20;

  using Odo = Odometry<PointXYZIT, correspondence::SurfelMap, Fair>;
  Odo::Config cfg;
  cfg.pipeline.min_range = 0.5;
  cfg.pipeline.voxel_size = 0.25;
  cfg.pipeline.source_voxel_size = 0.5;
  cfg.map.voxel_size = 0.25;
  Odo odo(cfg, Fair(FairConfig{0.05}));

  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u01(0.0f, 1.0f);
  std::vector<PointXYZIT> points;
  for (int k = 0; k < frames; ++k) {
    points.clear();
    syn::scan(scene, k, xi, sp, [&](float x, float y, float z, double t) {
      const float s = u01(rng) < 0.15f ? 0.2f + 0.7f * u01(rng) : 1.0f;  // clutter return
      points.push_back({x * s, y * s, z * s, 0.0f, t});
    });
    const FrameResult r = odo.process(points);
    if (k > 0 && r.status != FrameStatus::kTracked)
      std::printf("frame %d: %s\n", k, to_string(r.status));
  }

  const SE3d truth = se3::exp(xi * (frames - 1));
  const SE3d est = se3::inverse(odo.poses().front()) * odo.poses().back();
  const SE3d err = se3::inverse(truth) * est;
  const double e_t = err.translation().norm() / (frames - 1);
  const double e_r = se3::angle(err) * 180.0 / M_PI / (frames - 1);
  std::printf("custom_kernel: %d scans, recovered %.4f m and %.4f deg per scan "
              "(truth %.4f m, %.4f deg); error per scan %.5f m %.5f deg\n",
              frames, est.translation().norm() / (frames - 1),
              so3::log(est.linear()).z() * 180.0 / M_PI / (frames - 1),
              truth.translation().norm() / (frames - 1), xi(5) * 180.0 / M_PI, e_t, e_r);
  const bool ok = e_t < 0.005 && e_r < 0.02;
  std::printf("%s\n", ok ? "OK" : "FAILED: recovered motion is off");
  return ok ? 0 : 1;
}
