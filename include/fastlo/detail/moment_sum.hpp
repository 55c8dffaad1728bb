// SPDX-License-Identifier: MIT
#pragma once
/// Summing a run of points into one voxel's VoxelMoments, the inner loop of the odometry's frame
/// pass (every raw point of a scan goes through it). A MomentSum holds the moments in registers
/// while a run is added and writes them back once.
///
/// With AVX2 and FMA a point costs one vector subtract, one add (n and the sum together: the
/// point is taken as (1, x, y, z) against (0, anchor)) and one fused multiply-add of two lane
/// permutations of it (the six products), against ~40 scalar instructions for
/// VoxelMoments::add. The arithmetic is VoxelMoments::add's, operation for operation, with each
/// product fused into its sum: where the compiler fuses add()'s products too (GCC's default,
/// -ffp-contract=fast, in the GNU dialects) the moments are the same bits; elsewhere they
/// differ by float rounding (tests/unit/plane_fit.cpp). Define FASTLO_NO_SIMD for the scalar
/// loop.
#include <fastlo/core/plane.hpp>

#if defined(__AVX2__) && defined(__FMA__) && !defined(FASTLO_NO_SIMD)
#include <immintrin.h>
#define FASTLO_MOMENT_SUM_AVX2 1
#endif

namespace fastlo::detail {

#ifdef FASTLO_MOMENT_SUM_AVX2
class MomentSum {
 public:
  explicit MomentSum(const VoxelMoments& m)
      : anchor_(_mm_setr_ps(0.0f, m.anchor.x(), m.anchor.y(), m.anchor.z())),
        first_(_mm_setr_ps(m.n, m.sum.x(), m.sum.y(), m.sum.z())),
        second_(_mm256_insertf128_ps(
            _mm256_castps128_ps256(_mm_loadu_ps(m.xx)),
            _mm_loadl_pi(_mm_setzero_ps(), reinterpret_cast<const __m64*>(m.xx + 4)), 1)) {}

  /// The number of points the moments describe.
  float count() const { return _mm_cvtss_f32(first_); }

  void add(float x, float y, float z) {
    const __m128 d = _mm_sub_ps(_mm_setr_ps(1.0f, x, y, z), anchor_);  // (1, dx, dy, dz)
    first_ = _mm_add_ps(first_, d);
    // Lanes 0-5: dx dx, dx dy, dx dz, dy dy, dy dz, dz dz (xx's order); 6-7 are not kept.
    const __m256 d8 = _mm256_castps128_ps256(d);
    const __m256 u = _mm256_permutevar8x32_ps(d8, _mm256_setr_epi32(1, 1, 1, 2, 2, 3, 0, 0));
    const __m256 v = _mm256_permutevar8x32_ps(d8, _mm256_setr_epi32(1, 2, 3, 2, 3, 3, 0, 0));
    second_ = _mm256_fmadd_ps(u, v, second_);
  }

  void store(VoxelMoments& m) const {
    alignas(16) float a[4], f[4];
    alignas(32) float s[8];
    _mm_store_ps(a, anchor_);
    _mm_store_ps(f, first_);
    _mm256_store_ps(s, second_);
    m.anchor = Eigen::Vector3f(a[1], a[2], a[3]);
    m.n = f[0];
    m.sum = Eigen::Vector3f(f[1], f[2], f[3]);
    for (int k = 0; k < 6; ++k) m.xx[k] = s[k];
  }

 private:
  __m128 anchor_;  // (0, anchor)
  __m128 first_;   // (n, sum)
  __m256 second_;  // xx, then two unused lanes
};
#else
class MomentSum {
 public:
  explicit MomentSum(const VoxelMoments& m) : m_(m) {}
  float count() const { return m_.n; }
  void add(float x, float y, float z) { m_.add(Eigen::Vector3f(x, y, z)); }
  void store(VoxelMoments& m) const { m = m_; }

 private:
  VoxelMoments m_;  // a local copy: summing in place would reload it after every point
};
#endif

}  // namespace fastlo::detail
