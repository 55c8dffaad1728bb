// SPDX-License-Identifier: MIT
#pragma once
/// Geman-McClure kernel (Geman & McClure 1987; the kernel of KISS-ICP and of Black-Rangarajan
/// graduated non-convexity): rho(r) = (c^2 r^2 / 2) / (c^2 + r^2), IRLS weight
/// w(r) = (c^2 / (c^2 + r^2))^2. Redescends as c^4 / r^4, so gross outliers vanish; w(c) = 1/4.
#include <fastlo/core/assert.hpp>

namespace fastlo::kernel {

/// GemanMcClure's parameters (GemanMcClure::Config).
struct GemanMcClureConfig {
  /// Scale in metres; weight 1/4 at r = c, 1/2 at r = 0.64 c. 0.1 m keeps the usual 2-5 cm
  /// inliers at weights 0.74-0.96.
  double c = 0.1;
};

class GemanMcClure {
 public:
  using Config = GemanMcClureConfig;
  explicit GemanMcClure(const Config& cfg = {}) : c2_(cfg.c * cfg.c) {
    FASTLO_CHECK(cfg.c > 0.0, "kernel/geman_mcclure.hpp: GemanMcClureConfig::c must be > 0");
  }
  double weight(double abs_residual) const {
    const double t = c2_ / (c2_ + abs_residual * abs_residual);
    return t * t;
  }

 private:
  double c2_;
};

}  // namespace fastlo::kernel
