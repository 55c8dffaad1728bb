// SPDX-License-Identifier: MIT
#pragma once
/// Tukey's biweight (Beaton & Tukey 1974): IRLS weight w(r) = (1 - (r/c)^2)^2 for r < c, 0 beyond.
/// Hard rejection past c; non-convex, so it wants a good initial guess (use it after a convex
/// kernel or with a good prediction).
#include <fastlo/core/assert.hpp>

#include <algorithm>

namespace fastlo::kernel {

/// Tukey's parameters (Tukey::Config).
struct TukeyConfig {
  /// Cut-off in metres. 4.685 sigma gives 95 % Gaussian efficiency; 0.2 m covers sigma ~4 cm.
  double c = 0.2;
};

class Tukey {
 public:
  using Config = TukeyConfig;
  explicit Tukey(const Config& cfg = {}) : inv_c2_(1.0 / (cfg.c * cfg.c)) {
    FASTLO_CHECK(cfg.c > 0.0, "kernel/tukey.hpp: TukeyConfig::c must be > 0");
  }
  /// min((r/c)^2, 1) clamps instead of branching.
  double weight(double abs_residual) const {
    const double u = 1.0 - std::min(abs_residual * abs_residual * inv_c2_, 1.0);
    return u * u;
  }

 private:
  double inv_c2_;
};

}  // namespace fastlo::kernel
