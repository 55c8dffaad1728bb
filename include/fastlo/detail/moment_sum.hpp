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

#include <cstddef>
#include <type_traits>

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

/// m[i].transform(R, t) for i < n, the odometry's move of a frame's voxel moments into the
/// world (~10k a KITTI keyframe). The same bits as VoxelMoments::transform compiled by GCC
/// with -ffp-contract=fast (the GNU dialects' default): every 3-term dot product there is
/// a1 b1, then + a2 b2 and + a0 b0 fused, and so it is here, but a column at a time in
/// vector registers and only the six products R S R^T needs: ~55 instructions a voxel
/// against ~110. Whether transform() fuses the same way depends on the compiler, its flags and
/// inlining (GCC's release build of the library does: the poses are byte-identical; clang
/// fuses only within one source expression), so tests/unit/plane_fit.cpp checks these bits
/// against the same arithmetic spelled with std::fma, and against transform() where every step
/// is exact. Without AVX2 and FMA (or with FASTLO_NO_SIMD) this is the loop over transform().
inline void transform_moments(VoxelMoments* m, std::size_t n, const Eigen::Matrix3f& R,
                              const Eigen::Vector3f& t) {
#ifdef FASTLO_MOMENT_SUM_AVX2
  static_assert(std::is_standard_layout_v<VoxelMoments> && sizeof(VoxelMoments) == 52 &&
                    offsetof(VoxelMoments, n) == 12 && offsetof(VoxelMoments, sum) == 16 &&
                    offsetof(VoxelMoments, xx) == 28,
                "transform_moments assumes VoxelMoments' layout: anchor n sum xx, 13 floats");
  // Columns of R, lane 3 zero, and each R(j, k) broadcast.
  const __m128 c0 = _mm_setr_ps(R(0, 0), R(1, 0), R(2, 0), 0.0f);
  const __m128 c1 = _mm_setr_ps(R(0, 1), R(1, 1), R(2, 1), 0.0f);
  const __m128 c2 = _mm_setr_ps(R(0, 2), R(1, 2), R(2, 2), 0.0f);
  const __m128 tv = _mm_setr_ps(t.x(), t.y(), t.z(), 0.0f);
  __m128 b[3][3];
  for (int j = 0; j < 3; ++j)
    for (int k = 0; k < 3; ++k) b[j][k] = _mm_set1_ps(R(j, k));
  // sum_k c_k v_k in transform()'s order: (c1 v1 + c2 v2) + c0 v0, both adds fused.
  auto dot3 = [&](__m128 v0, __m128 v1, __m128 v2) {
    return _mm_fmadd_ps(c0, v0, _mm_fmadd_ps(c2, v2, _mm_mul_ps(c1, v1)));
  };
  for (std::size_t i = 0; i < n; ++i) {
    float* a = m[i].anchor.data();  // a[3] is n (the layout asserted above)
    float* s = m[i].sum.data();     // s[3] is xx[0]
    float* xx = m[i].xx;
    // The anchor moves by R and t, the sum by R; n stays.
    const __m128 an = dot3(_mm_broadcast_ss(a + 0), _mm_broadcast_ss(a + 1), _mm_broadcast_ss(a + 2));
    const __m128 sn = dot3(_mm_broadcast_ss(s + 0), _mm_broadcast_ss(s + 1), _mm_broadcast_ss(s + 2));
    // T = R S, a column at a time (S symmetric: column j is xx's row j).
    const __m128 t0 = dot3(_mm_broadcast_ss(xx + 0), _mm_broadcast_ss(xx + 1), _mm_broadcast_ss(xx + 2));
    const __m128 t1 = dot3(_mm_broadcast_ss(xx + 1), _mm_broadcast_ss(xx + 3), _mm_broadcast_ss(xx + 4));
    const __m128 t2 = dot3(_mm_broadcast_ss(xx + 2), _mm_broadcast_ss(xx + 4), _mm_broadcast_ss(xx + 5));
    // O = T R^T, column j = sum_k T(:, k) R(j, k), in the same order.
    auto ocol = [&](int j) {
      return _mm_fmadd_ps(t0, b[j][0], _mm_fmadd_ps(t2, b[j][2], _mm_mul_ps(t1, b[j][1])));
    };
    alignas(16) float oc[3][4], sum[4];
    _mm_store_ps(oc[0], ocol(0));
    _mm_store_ps(oc[1], ocol(1));
    _mm_store_ps(oc[2], ocol(2));
    _mm_store_ps(sum, sn);
    _mm_storeu_ps(a, _mm_blend_ps(_mm_add_ps(an, tv), _mm_loadu_ps(a), 0x8));  // anchor, n
    for (int k = 0; k < 3; ++k) s[k] = sum[k];
    // The upper triangle in xx's order: o00 o01 o02 o11 o12 o22 (O is symmetric).
    xx[0] = oc[0][0];
    xx[1] = oc[1][0];
    xx[2] = oc[2][0];
    xx[3] = oc[1][1];
    xx[4] = oc[2][1];
    xx[5] = oc[2][2];
  }
#else
  for (std::size_t i = 0; i < n; ++i) m[i].transform(R, t);
#endif
}

}  // namespace fastlo::detail
