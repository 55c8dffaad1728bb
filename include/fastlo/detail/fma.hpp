// SPDX-License-Identifier: MIT
#pragma once
/// a * b + c rounded once where the target has fused multiply-add instructions, so that a
/// result does not depend on whether, and where, the compiler contracts a * b + c (GCC does by
/// default in the GNU dialects, clang only within one expression, and either differently
/// after inlining into another context). Without the instructions nothing is contracted and
/// this is a * b + c.
#include <cmath>

namespace fastlo::detail {

#if defined(__FMA__) || defined(__aarch64__) || defined(__ARM_FEATURE_FMA)
inline double fmadd(double a, double b, double c) { return std::fma(a, b, c); }
#else
inline double fmadd(double a, double b, double c) { return a * b + c; }
#endif

/// a * b - c * d with the second product fused (one of the two orders; the same in every
/// context).
inline double fmsub2(double a, double b, double c, double d) { return fmadd(a, b, -(c * d)); }

}  // namespace fastlo::detail
