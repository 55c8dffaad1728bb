// SPDX-License-Identifier: MIT
#pragma once
/// Bird's-eye polar binning shared by the place descriptors (implementation helpers).
#include <cmath>
#include <cstdint>

namespace fastlo::loop::detail {

inline constexpr double kTwoPi = 6.283185307179586476925286766559;

/// atan2 in [0, 2 pi), max error ~1e-5 rad (a minimax polynomial on [0, 1] plus octant folding).
/// Descriptor bins are >= 1 deg wide (1.7e-2 rad), so the error only moves points that lie within
/// 1e-5 rad of a bin edge; std::atan2 would cost ~3x more per point on 120k-point scans.
inline float azimuth(float x, float y) {
  const float ax = std::fabs(x);
  const float ay = std::fabs(y);
  const float mx = ax > ay ? ax : ay;
  if (mx == 0.0f) return 0.0f;
  const float a = (ax > ay ? ay : ax) / mx;
  const float s = a * a;
  float r = ((-0.0464964749f * s + 0.15931422f) * s - 0.327622764f) * s * a + a;
  if (ay > ax) r = 1.57079637f - r;
  if (x < 0.0f) r = 3.14159274f - r;
  if (y < 0.0f) r = -r;
  if (r < 0.0f) r += 6.28318548f;
  return r;
}

/// Column index in [0, n) of azimuth az in [0, 2 pi).
inline int azimuth_bin(float az, int n) {
  int c = static_cast<int>(az * (static_cast<float>(n) / 6.28318548f));
  return c >= n ? n - 1 : (c < 0 ? 0 : c);
}

/// Positive modulo for circular column shifts.
inline int wrap_index(int i, int n) {
  i %= n;
  return i < 0 ? i + n : i;
}

/// Number of set bits in a 64-bit word.
inline int popcount64(std::uint64_t v) {
#if defined(__GNUC__) || defined(__clang__)
  return __builtin_popcountll(v);
#else
  v = v - ((v >> 1) & 0x5555555555555555ULL);
  v = (v & 0x3333333333333333ULL) + ((v >> 2) & 0x3333333333333333ULL);
  v = (v + (v >> 4)) & 0x0f0f0f0f0f0f0f0fULL;
  return static_cast<int>((v * 0x0101010101010101ULL) >> 56);
#endif
}

}  // namespace fastlo::loop::detail
