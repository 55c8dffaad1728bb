// SPDX-License-Identifier: MIT
#pragma once
/// Welsch (Leclerc) kernel: rho(r) = c^2 (1 - exp(-(r/c)^2 / 2)), IRLS weight
/// w(r) = exp(-(r/c)^2 / 2), a Gaussian in the residual (Barron's general loss at alpha -> -inf).
/// Smooth and redescending; costs one exp() per call, unlike the rational kernels.
#include <fastlo/core/assert.hpp>

#include <cmath>

namespace fastlo::kernel {

/// Welsch's parameters (Welsch::Config).
struct WelschConfig {
  /// Scale in metres (w(c) = e^-1/2 = 0.61). 2.985 sigma gives 95 % efficiency; 0.1 m suits
  /// sigma ~3-4 cm.
  double c = 0.1;
};

class Welsch {
 public:
  using Config = WelschConfig;
  explicit Welsch(const Config& cfg = {}) : k_(-0.5 / (cfg.c * cfg.c)) {
    FASTLO_CHECK(cfg.c > 0.0, "kernel/welsch.hpp: WelschConfig::c must be > 0");
  }
  double weight(double abs_residual) const { return std::exp(k_ * abs_residual * abs_residual); }

 private:
  double k_;
};

}  // namespace fastlo::kernel
