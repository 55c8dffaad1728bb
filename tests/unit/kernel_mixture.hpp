// SPDX-License-Identifier: MIT
#pragma once
// Deterministic residual mixtures for the kernel tests and benchmarks: |N(0, sigma)| inliers and
// U[0, umax] outliers, from std::mt19937_64 (whose output the standard fixes) and our own
// Box-Muller, so the same seed gives the same residuals with every standard library.
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

namespace fastlo_test {

struct Residuals {
  std::vector<double> r;
  std::vector<char> outlier;  // 1 where r[i] is an outlier
};

inline Residuals residual_mixture(std::size_t n, double sigma, double outlier_fraction, double umax,
                                  std::uint64_t seed) {
  std::mt19937_64 g(seed);
  auto u01 = [&] { return (static_cast<double>(g() >> 11) + 0.5) * (1.0 / 9007199254740992.0); };
  Residuals out;
  out.r.resize(n);
  out.outlier.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    if (u01() < outlier_fraction) {
      out.r[i] = umax * u01();
      out.outlier[i] = 1;
    } else {
      const double a = u01(), b = u01();
      out.r[i] = std::abs(sigma * std::sqrt(-2.0 * std::log(a)) * std::cos(6.283185307179586 * b));
      out.outlier[i] = 0;
    }
  }
  return out;
}

}  // namespace fastlo_test
