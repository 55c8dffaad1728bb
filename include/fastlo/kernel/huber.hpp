// SPDX-License-Identifier: MIT
#pragma once
/// Huber's M-estimator (Huber 1964): quadratic inside delta, linear beyond, so IRLS weight
/// w(r) = 1 for r <= delta and delta / r beyond. Convex, hence safe from a poor initial guess, but
/// large outliers keep a weight ~delta / r instead of vanishing.
#include <fastlo/core/assert.hpp>

#include <algorithm>

namespace fastlo::kernel {

/// Huber's parameters (Huber::Config).
struct HuberConfig {
  /// Threshold in metres. 0.1 m is ~2-3 sigma of point-to-plane residuals against 0.5 m voxel
  /// surfels on KITTI-like data (sensor noise ~2 cm plus plane-fit and prediction error); it is
  /// 1.345 sigma (95 % Gaussian efficiency) for sigma ~7.5 cm, the noise of a poor prediction.
  double delta = 0.1;
};

class Huber {
 public:
  using Config = HuberConfig;
  explicit Huber(const Config& c = {}) : delta_(c.delta) {
    FASTLO_CHECK(c.delta > 0.0, "kernel/huber.hpp: HuberConfig::delta must be > 0");
  }
  /// delta / max(r, delta): exactly 1 inside the threshold, one division, no branch.
  double weight(double abs_residual) const { return delta_ / std::max(abs_residual, delta_); }
  double delta() const { return delta_; }

 private:
  double delta_;
};

}  // namespace fastlo::kernel
