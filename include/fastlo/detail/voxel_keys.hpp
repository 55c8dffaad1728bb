// SPDX-License-Identifier: MIT
#pragma once
/// Voxel keys of a run of points with the range crop, the first step of every voxel pass (the
/// odometry's frame pass over each raw point, VoxelDownsampler). keys[i] is the packed key
/// (core/voxel_key.hpp) of point i at voxel edge 1 / inv, or kNoVoxelKey when the point is not
/// finite, its squared range lies outside [rmin2, rmax2] or its key outside the packing range.
/// run_starts() then finds the runs of equal keys (the frame pass probes its table once a run).
///
/// With AVX2 (e.g. -march=native on any x86-64 of the last ten years) four points go through at
/// once: 0.45 -> 0.21 ms for a 124k-point KITTI scan on the project's VM (docs/benchmarks.md).
/// The keys are those of voxel_keys_scalar, bit for bit: the same double arithmetic, floor
/// included (the compiler does not vectorise std::floor without -fno-trapping-math, so the
/// scalar loop stays scalar). When the voxel edge is 1 / 2^k (0.5 m, the KITTI frame voxel)
/// the product x / edge is exact in float, and eight points go through at once in float
/// (voxel_keys_float8: 17.7 -> 14.5 instructions a point), the squared range decided in float
/// only where float rounding cannot change the answer. Points are read through the point
/// traits, so any point type takes the fast paths. Define FASTLO_NO_SIMD to compile the scalar
/// loops only.
#include <fastlo/core/voxel_key.hpp>
#include <fastlo/point/traits.hpp>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>

#if defined(__AVX2__) && !defined(FASTLO_NO_SIMD)
#include <immintrin.h>
#define FASTLO_VOXEL_KEYS_AVX2 1
#endif

namespace fastlo::detail {

/// True when voxel_keys() has a vector path in this build.
#ifdef FASTLO_VOXEL_KEYS_AVX2
inline constexpr bool kVoxelKeysSimd = true;
/// Set lanes of a 4-lane movemask.
inline constexpr unsigned char kLaneCount[16] = {0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4};
#else
inline constexpr bool kVoxelKeysSimd = false;
#endif

/// The reference loop, one point at a time. Returns the number of kNoVoxelKey written.
template <class P>
std::size_t voxel_keys_scalar(const P* pts, std::size_t n, double inv, double rmin2, double rmax2,
                              std::uint64_t* keys) {
  std::size_t invalid = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double x = point::x(pts[i]), y = point::y(pts[i]), z = point::z(pts[i]);
    const double r2 = x * x + y * y + z * z;
    const double sx = std::floor(x * inv), sy = std::floor(y * inv), sz = std::floor(z * inv);
    // NaN fails every comparison, Inf the upper ones; & (not &&) keeps it free of branches.
    // The key range is scaled_coord_in_range's.
    constexpr double lo = kKeyMin, hi = static_cast<double>(kKeyMax) + 1.0;
    const bool ok = (r2 >= rmin2) & (r2 <= rmax2) & (sx >= lo) & (sx < hi) & (sy >= lo) &
                    (sy < hi) & (sz >= lo) & (sz < hi);
    const std::uint64_t key = pack_key_unchecked(static_cast<std::int32_t>(ok ? sx : 0.0),
                                                 static_cast<std::int32_t>(ok ? sy : 0.0),
                                                 static_cast<std::int32_t>(ok ? sz : 0.0));
    keys[i] = ok ? key : kNoVoxelKey;
    invalid += ok ? 0 : 1;
  }
  return invalid;
}

#ifdef FASTLO_VOXEL_KEYS_AVX2
/// pack_key_unchecked of four lanes of in-range int32 coordinates, as 64-bit keys (both vector
/// paths; a rejected lane's coordinates are 0 there, and its key is overwritten after).
inline __m256i pack_key_lanes(__m128i x, __m128i y, __m128i z) {
  const __m256i mask = _mm256_set1_epi64x((std::int64_t{1} << kKeyBits) - 1);
  auto field = [&](__m128i v) { return _mm256_and_si256(_mm256_cvtepi32_epi64(v), mask); };
  return _mm256_or_si256(_mm256_or_si256(_mm256_slli_epi64(field(x), 2 * kKeyBits),
                                         _mm256_slli_epi64(field(y), kKeyBits)),
                         field(z));
}

/// True when x * inv is exact in float for every float x (inv = 2^k, 0 <= k <= 64), so that
/// floor(x * inv) in float is voxel_keys_scalar's floor in double.
inline bool exact_float_scale(double inv) {
  int e = 0;
  return inv >= 1.0 && inv <= 0x1p64 && std::frexp(inv, &e) == 0.5;
}

/// True when voxel_keys_float8's relative band holds for the crop [rmin2, rmax2]: no NaN, and
/// a lower bound of 0 or a normal float (a subnormal one is not known to 1e-6 in float).
inline bool float_crop_ok(double rmin2, double rmax2) {
  return !std::isnan(rmin2) && !std::isnan(rmax2) && (rmin2 <= 0.0 || rmin2 >= 1e-30);
}

/// voxel_keys_scalar's keys for pts[0, n - n % 8), eight at a time in float, where the voxel
/// edge is 1 / 2^k (exact_float_scale(inv)): the key is then computed exactly in float. The
/// squared range is not: x^2 + y^2 + z^2 in float is within ~2e-7 of the double sum that
/// voxel_keys_scalar compares, so a lane is decided here only when it lies more than 1e-6
/// (relative) inside or outside [rmin2, rmax2]; a group of eight with an undecided lane (a
/// point on a crop sphere to 1e-6, an overflow) goes through voxel_keys_scalar. Returns the
/// number of points done; adds the invalid ones to `invalid`.
template <class P>
std::size_t voxel_keys_float8(const P* pts, std::size_t n, double inv, double rmin2, double rmax2,
                              std::uint64_t* keys, std::size_t& invalid) {
  const float big = std::numeric_limits<float>::max();
  auto to_float = [big](double v) {  // thresholds beyond float's range: +-inf
    return v > big ? std::numeric_limits<float>::infinity()
                   : (v < -big ? -std::numeric_limits<float>::infinity() : static_cast<float>(v));
  };
  constexpr double kBand = 1e-6;
  // r2 > lo_in: surely >= rmin2; r2 < lo_out: surely < rmin2 (rmin2 <= 0: every r2 passes).
  const __m256 lo_in = _mm256_set1_ps(rmin2 > 0.0 ? to_float(rmin2 * (1.0 + kBand)) : -1.0f);
  const __m256 lo_out = _mm256_set1_ps(rmin2 > 0.0 ? to_float(rmin2 * (1.0 - kBand)) : -2.0f);
  // r2 < hi_in: surely <= rmax2; r2 > hi_out: surely > rmax2.
  const __m256 hi_in = _mm256_set1_ps(to_float(rmax2 * (1.0 - kBand)));
  const __m256 hi_out = _mm256_set1_ps(to_float(rmax2 * (1.0 + kBand)));
  const __m256 vinv = _mm256_set1_ps(static_cast<float>(inv));
  const __m256 lo = _mm256_set1_ps(static_cast<float>(kKeyMin));
  const __m256 hi = _mm256_set1_ps(static_cast<float>(kKeyMax) + 1.0f);
  auto in_key_range = [&](__m256 s) {
    return _mm256_and_ps(_mm256_cmp_ps(s, lo, _CMP_GE_OQ), _mm256_cmp_ps(s, hi, _CMP_LT_OQ));
  };
  // Four lanes' keys: ok lanes hold in-range integers, the others 0, as in voxel_keys; then
  // kNoVoxelKey (all ones) where not ok.
  auto pack4 = [&](__m128i ix, __m128i iy, __m128i iz, __m128i ok) {
    return _mm256_or_si256(pack_key_lanes(ix, iy, iz),
                           _mm256_cvtepi32_epi64(_mm_xor_si128(ok, _mm_set1_epi32(-1))));
  };
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    const P* q = pts + i;
    const __m256 x = _mm256_setr_ps(point::x(q[0]), point::x(q[1]), point::x(q[2]), point::x(q[3]),
                                    point::x(q[4]), point::x(q[5]), point::x(q[6]), point::x(q[7]));
    const __m256 y = _mm256_setr_ps(point::y(q[0]), point::y(q[1]), point::y(q[2]), point::y(q[3]),
                                    point::y(q[4]), point::y(q[5]), point::y(q[6]), point::y(q[7]));
    const __m256 z = _mm256_setr_ps(point::z(q[0]), point::z(q[1]), point::z(q[2]), point::z(q[3]),
                                    point::z(q[4]), point::z(q[5]), point::z(q[6]), point::z(q[7]));
    const __m256 r2 =
        _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(x, x), _mm256_mul_ps(y, y)), _mm256_mul_ps(z, z));
    const __m256 in = _mm256_and_ps(_mm256_cmp_ps(r2, lo_in, _CMP_GT_OQ),
                                    _mm256_cmp_ps(r2, hi_in, _CMP_LT_OQ));
    const __m256 out = _mm256_or_ps(
        _mm256_or_ps(_mm256_cmp_ps(r2, lo_out, _CMP_LT_OQ), _mm256_cmp_ps(r2, hi_out, _CMP_GT_OQ)),
        _mm256_cmp_ps(r2, r2, _CMP_UNORD_Q));  // NaN: invalid, as in double
    if (_mm256_movemask_ps(_mm256_or_ps(in, out)) != 0xff) {
      invalid += voxel_keys_scalar(q, 8, inv, rmin2, rmax2, keys + i);
      continue;
    }
    const __m256 sx = _mm256_floor_ps(_mm256_mul_ps(x, vinv));
    const __m256 sy = _mm256_floor_ps(_mm256_mul_ps(y, vinv));
    const __m256 sz = _mm256_floor_ps(_mm256_mul_ps(z, vinv));
    const __m256 ok = _mm256_and_ps(
        _mm256_and_ps(in, in_key_range(sx)), _mm256_and_ps(in_key_range(sy), in_key_range(sz)));
    const __m256i ix = _mm256_cvttps_epi32(_mm256_and_ps(ok, sx));
    const __m256i iy = _mm256_cvttps_epi32(_mm256_and_ps(ok, sy));
    const __m256i iz = _mm256_cvttps_epi32(_mm256_and_ps(ok, sz));
    const __m256i oki = _mm256_castps_si256(ok);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(keys + i),
                        pack4(_mm256_castsi256_si128(ix), _mm256_castsi256_si128(iy),
                              _mm256_castsi256_si128(iz), _mm256_castsi256_si128(oki)));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(keys + i + 4),
                        pack4(_mm256_extracti128_si256(ix, 1), _mm256_extracti128_si256(iy, 1),
                              _mm256_extracti128_si256(iz, 1), _mm256_extracti128_si256(oki, 1)));
    invalid += 8u - static_cast<unsigned>(__builtin_popcount(
                        static_cast<unsigned>(_mm256_movemask_ps(ok))));
  }
  return i;
}
#endif

/// voxel_keys_scalar's keys, four points at a time where the build has AVX2 (eight, in float,
/// when the voxel edge is 1 / 2^k: voxel_keys_float8).
template <class P>
std::size_t voxel_keys(const P* pts, std::size_t n, double inv, double rmin2, double rmax2,
                       std::uint64_t* keys) {
  std::size_t i = 0, invalid = 0;
#ifdef FASTLO_VOXEL_KEYS_AVX2
  if (exact_float_scale(inv) && float_crop_ok(rmin2, rmax2)) {
    i = voxel_keys_float8(pts, n, inv, rmin2, rmax2, keys, invalid);
    return invalid + voxel_keys_scalar(pts + i, n - i, inv, rmin2, rmax2, keys + i);
  }
  const __m256d vinv = _mm256_set1_pd(inv), vrmin2 = _mm256_set1_pd(rmin2),
                vrmax2 = _mm256_set1_pd(rmax2);
  const __m256d lo = _mm256_set1_pd(static_cast<double>(kKeyMin));
  const __m256d hi = _mm256_set1_pd(static_cast<double>(kKeyMax) + 1.0);
  const __m256i ones = _mm256_set1_epi64x(-1);
  // _CMP_*_OQ: false when either side is NaN, as the scalar comparisons.
  auto in_key_range = [&](__m256d s) {
    return _mm256_and_pd(_mm256_cmp_pd(s, lo, _CMP_GE_OQ), _mm256_cmp_pd(s, hi, _CMP_LT_OQ));
  };
  // ok lanes hold integers in the key range, the others 0 (ok is all ones or all zeros), so the
  // truncation to int32 is exact and defined; its low kKeyBits are pack_key_unchecked's field.
  auto coord = [](__m256d s, __m256d ok) { return _mm256_cvttpd_epi32(_mm256_and_pd(ok, s)); };
  for (; i + 4 <= n; i += 4) {
    const P* q = pts + i;
    const __m256d x = _mm256_cvtps_pd(
        _mm_setr_ps(point::x(q[0]), point::x(q[1]), point::x(q[2]), point::x(q[3])));
    const __m256d y = _mm256_cvtps_pd(
        _mm_setr_ps(point::y(q[0]), point::y(q[1]), point::y(q[2]), point::y(q[3])));
    const __m256d z = _mm256_cvtps_pd(
        _mm_setr_ps(point::z(q[0]), point::z(q[1]), point::z(q[2]), point::z(q[3])));
    const __m256d r2 =
        _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(x, x), _mm256_mul_pd(y, y)), _mm256_mul_pd(z, z));
    const __m256d sx = _mm256_floor_pd(_mm256_mul_pd(x, vinv));
    const __m256d sy = _mm256_floor_pd(_mm256_mul_pd(y, vinv));
    const __m256d sz = _mm256_floor_pd(_mm256_mul_pd(z, vinv));
    __m256d ok = _mm256_and_pd(_mm256_cmp_pd(r2, vrmin2, _CMP_GE_OQ),
                               _mm256_cmp_pd(r2, vrmax2, _CMP_LE_OQ));
    ok = _mm256_and_pd(ok, _mm256_and_pd(in_key_range(sx), in_key_range(sy)));
    ok = _mm256_and_pd(ok, in_key_range(sz));
    const __m256i key = pack_key_lanes(coord(sx, ok), coord(sy, ok), coord(sz, ok));
    // kNoVoxelKey is all ones: or-ing the inverted mask sets the rejected lanes to it.
    const __m256i out = _mm256_or_si256(key, _mm256_xor_si256(_mm256_castpd_si256(ok), ones));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(keys + i), out);
    invalid += 4u - kLaneCount[_mm256_movemask_pd(ok)];
  }
#endif
  return invalid + voxel_keys_scalar(pts + i, n - i, inv, rmin2, rmax2, keys + i);
}

/// The indices of the run starts in keys[0, n): i where keys[i] is a key (not kNoVoxelKey) and
/// differs from keys[i - 1] (i = 0 included). Writes them to starts, which must hold n + 3
/// entries (the vector path stores four at a time), and returns how many.
inline std::size_t run_starts(const std::uint64_t* keys, std::size_t n, std::uint32_t* starts) {
  std::size_t m = 0, i = 0;
  std::uint64_t prev = kNoVoxelKey;
#ifdef FASTLO_VOXEL_KEYS_AVX2
  if (n >= 4) {
    // For each 4-bit mask of starts, the lane offsets of its set bits, packed to the front.
    alignas(16) static constexpr std::uint32_t kPack[16][4] = {
        {0, 0, 0, 0}, {0, 0, 0, 0}, {1, 0, 0, 0}, {0, 1, 0, 0}, {2, 0, 0, 0}, {0, 2, 0, 0},
        {1, 2, 0, 0}, {0, 1, 2, 0}, {3, 0, 0, 0}, {0, 3, 0, 0}, {1, 3, 0, 0}, {0, 1, 3, 0},
        {2, 3, 0, 0}, {0, 2, 3, 0}, {1, 2, 3, 0}, {0, 1, 2, 3}};
    const __m256i none = _mm256_set1_epi64x(-1);
    // Lanes 0-2 of the previous keys are keys[i - 1 .. i + 1]; at i = 0 keys[-1] is "none".
    __m256i before = _mm256_set_epi64x(static_cast<std::int64_t>(keys[2]),
                                       static_cast<std::int64_t>(keys[1]),
                                       static_cast<std::int64_t>(keys[0]), -1);
    for (; i + 4 <= n; i += 4) {
      const __m256i cur = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(keys + i));
      if (i > 0) before = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(keys + i - 1));
      const __m256i same = _mm256_or_si256(_mm256_cmpeq_epi64(cur, before),
                                           _mm256_cmpeq_epi64(cur, none));
      const int mask = ~_mm256_movemask_pd(_mm256_castsi256_pd(same)) & 0xf;
      const __m128i idx =
          _mm_add_epi32(_mm_set1_epi32(static_cast<int>(i)),
                        _mm_load_si128(reinterpret_cast<const __m128i*>(kPack[mask])));
      _mm_storeu_si128(reinterpret_cast<__m128i*>(starts + m), idx);
      m += kLaneCount[mask];
    }
    prev = keys[i - 1];
  }
#endif
  for (; i < n; ++i) {
    const std::uint64_t key = keys[i];
    starts[m] = static_cast<std::uint32_t>(i);
    m += (key != kNoVoxelKey) & (key != prev);
    prev = key;
  }
  return m;
}

}  // namespace fastlo::detail
