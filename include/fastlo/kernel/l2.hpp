// SPDX-License-Identifier: MIT
#pragma once
/// Plain least squares: every residual counts fully (w = 1). The baseline the robust kernels are
/// measured against; use it only when the correspondences are known to be clean.
namespace fastlo::kernel {

class L2 {
 public:
  struct Config {};
  explicit L2(const Config& = {}) {}
  double weight(double /*abs_residual*/) const { return 1.0; }
};

}  // namespace fastlo::kernel
