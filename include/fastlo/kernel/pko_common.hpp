// SPDX-License-Identifier: MIT
#pragma once
/// Pieces shared by the two PKO kernels (kernel/pko_reference.hpp, kernel/pko.hpp): the kernel
/// shapes PKO adapts, the candidate set, the partition function and the comparison grid.
///
/// PKO (Choi et al., "Probabilistic Kernel Optimization for Robust State Estimation", IEEE RA-L
/// 2025) reads an IRLS weight function w(x; alpha) as an unnormalised density of the residual,
/// Q(x; alpha) = w(x; alpha) / Z(alpha), and picks the alpha whose Q is closest (Jensen-Shannon)
/// to the density P of the observed, normalised residuals. Everything here follows the reference
/// implementation (93won/lidar_odometry) as summarised in DESIGN.md, appendix "PKO".
#include <algorithm>
#include <cmath>
#include <cstddef>

namespace fastlo::kernel {

/// Huber shape for PKO (the reference's choice): w(x; a) = 1 for x <= a, a / x beyond.
struct PkoHuberShape {
  static double weight(double x, double a) { return x <= a ? 1.0 : a / x; }
  /// The parameter the metric-space weight stores for threshold c = a * s (metres): c itself.
  static double metric_param(double c) { return c; }
  /// Same as kernel::Huber::weight: one division, no branch.
  static double metric_weight(double r, double p) { return p / std::max(r, p); }
};

/// Cauchy shape for PKO: w(x; a) = a^2 / (a^2 + x^2).
struct PkoCauchyShape {
  static double weight(double x, double a) { return a * a / (a * a + x * x); }
  static double metric_param(double c) { return c * c; }
  static double metric_weight(double r, double p) { return p / (p + r * r); }
};

namespace detail {

/// Floor on the normalisation scale s (metres), as in the reference.
inline constexpr double kPkoMinScale = 1e-6;
/// Additive floor the reference puts on P, Q and Z before the logarithms.
inline constexpr double kPkoEps = 1e-10;
/// Points of the JS comparison grid r_k = (truncation / kPkoGrid) (k + 1), k = 0..kPkoGrid-1.
inline constexpr int kPkoGrid = 100;

/// Candidate i of {alpha_0, ..., alpha_num}: alpha_0 = lo, alpha_i = lo + (hi - lo)
/// (100^(i/num) - 1) / 99, dense at small alpha (DESIGN.md PKO step 2). alpha_0 is never chosen.
inline double pko_candidate(int i, int num, double lo, double hi) {
  if (i == 0) return lo;
  const double t = static_cast<double>(i) / static_cast<double>(num);
  return lo + (hi - lo) * ((std::pow(100.0, t) - 1.0) / 99.0);
}

/// Z(alpha) = sum over x = 0, 0.01, ... while x <= bound of w(x; alpha) * 0.01, floored at 1e-10
/// (PKO step 3). x is accumulated by repeated addition, exactly as the reference does, so the
/// last node (~10 - 2e-13 for bound 10) is included.
template <class Shape>
double pko_partition(double alpha, double bound) {
  constexpr double kStep = 0.01;
  double z = 0.0;
  for (double x = 0.0; x <= bound; x += kStep) z += Shape::weight(x, alpha) * kStep;
  return std::max(z, kPkoEps);
}

/// The normal density N(x; mean, var); 0 for var <= 0.
inline double gaussian_pdf(double x, double mean, double var) {
  if (var <= 0.0) return 0.0;
  constexpr double kTwoPi = 6.283185307179586476925286766559;
  const double d = x - mean;
  const double norm = 1.0 / std::sqrt(kTwoPi * var);
  return norm * std::exp(-0.5 * (d * d) / var);
}

}  // namespace detail
}  // namespace fastlo::kernel
