// SPDX-License-Identifier: MIT
#pragma once
/// Cauchy (Lorentzian) kernel: rho(r) = c^2/2 log(1 + (r/c)^2), IRLS weight
/// w(r) = 1 / (1 + (r/c)^2) = c^2 / (c^2 + r^2). Redescending slowly (w ~ c^2/r^2): outliers fade
/// without the hard cut of Tukey; w(c) = 1/2.
#include <fastlo/core/assert.hpp>

namespace fastlo::kernel {

/// Cauchy's parameters (Cauchy::Config).
struct CauchyConfig {
  /// Scale in metres; weight 1/2 at r = c. 0.1 m: 2.385 sigma (95 % efficiency) for
  /// sigma ~4 cm, the typical inlier spread of LiDAR point-to-plane residuals at 0.5 m voxels.
  double c = 0.1;
};

class Cauchy {
 public:
  using Config = CauchyConfig;
  explicit Cauchy(const Config& cfg = {}) : c2_(cfg.c * cfg.c) {
    FASTLO_CHECK(cfg.c > 0.0, "kernel/cauchy.hpp: CauchyConfig::c must be > 0");
  }
  double weight(double abs_residual) const { return c2_ / (c2_ + abs_residual * abs_residual); }

 private:
  double c2_;
};

}  // namespace fastlo::kernel
