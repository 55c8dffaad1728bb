// SPDX-License-Identifier: MIT
#pragma once
/// KITTI odometry files: Velodyne scans (.bin), calib.txt and times.txt.
///
/// A .bin scan is a flat array of little-endian float32 records (x, y, z, reflectance), 16 bytes
/// per point, no header. The reader fills x y z and intensity (= reflectance) of P; KITTI stores
/// no per-point time, so P's time stays 0. Points with a non-finite value are dropped and counted.
#include <fastlo/core/types.hpp>
#include <fastlo/detail/fma.hpp>
#include <fastlo/io/error.hpp>
#include <fastlo/io/fields.hpp>
#include <fastlo/io/file.hpp>
#include <fastlo/io/options.hpp>
#include <fastlo/io/text.hpp>
#include <fastlo/io/trajectory.hpp>
#include <fastlo/point/types.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <limits>
#include <memory>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#if defined(__AVX2__) && defined(__FMA__) && !defined(FASTLO_NO_SIMD)
#include <immintrin.h>
#define FASTLO_KITTI_VC_AVX2 1
#if defined(__AVX512F__)
#define FASTLO_KITTI_VC_AVX512 1
#endif
#endif

namespace fastlo::io {

namespace detail {

inline constexpr std::size_t kKittiRecord = 16;

/// Checks a scan's byte size and point budget; returns its point count.
inline std::size_t kitti_point_count(std::size_t bytes, const std::filesystem::path& name,
                                     const ReadOptions& opt) {
  if (bytes % kKittiRecord != 0)
    fail(name, "size " + std::to_string(bytes) +
                   " bytes is not a multiple of 16 (float32 x y z reflectance per point)");
  const std::size_t n = bytes / kKittiRecord;
  if (n > opt.max_points)
    fail(name, "holds " + std::to_string(n) + " points, more than ReadOptions::max_points (" +
                   std::to_string(opt.max_points) + ")");
  return n;
}

/// Rotation by a fixed elevation offset that keeps range and azimuth (see
/// ReadOptions::vertical_correction_deg).
struct VerticalCorrection {
  bool active = false;
  double c = 1.0, s = 0.0;
  explicit VerticalCorrection(double deg) {
    if (deg == 0.0) return;
    active = true;
    const double rad = deg * (3.14159265358979323846 / 180.0);
    c = std::cos(rad);
    s = std::sin(rad);
  }
  /// Rodrigues' formula about k = (p x e_z)/|p x e_z| reduces to this: the horizontal distance h
  /// and z rotate in their plane. Points on the z axis have no such axis and stay put. With FMA
  /// the products are fused explicitly (so the result does not depend on how the compiler
  /// contracts them), as apply8 fuses them eight points at a time: both give the same bits.
  void apply(float& x, float& y, float& z) const {
    const double dx = x, dy = y, dz = z;
    const double h = std::sqrt(fastlo::detail::fmadd(dx, dx, dy * dy));
    if (!(h > 0.0)) return;
    const double k = fastlo::detail::fmsub2(h, c, dz, s) / h;
    z = static_cast<float>(fastlo::detail::fmadd(dz, c, h * s));
    x = static_cast<float>(dx * k);
    y = static_cast<float>(dy * k);
  }

#ifdef FASTLO_KITTI_VC_AVX2
  /// apply() to eight points given as float vectors, in place: the same operations in double
  /// (eight lanes with AVX-512, else two halves of four), the axis case selected instead of
  /// branched on.
  void apply8(__m256& x, __m256& y, __m256& z) const {
#ifdef FASTLO_KITTI_VC_AVX512
    // The all-lanes masked forms: GCC 12 warns of the unmasked ones' undefined source operand.
    constexpr __mmask8 kAll = 0xff;
    const __m512d vcos = _mm512_set1_pd(c), vsin = _mm512_set1_pd(s);
    const __m512d dx = _mm512_maskz_cvtps_pd(kAll, x), dy = _mm512_maskz_cvtps_pd(kAll, y),
                  dz = _mm512_maskz_cvtps_pd(kAll, z);
    const __m512d h = _mm512_maskz_sqrt_pd(kAll, _mm512_fmadd_pd(dx, dx, _mm512_mul_pd(dy, dy)));
    const __mmask8 off_axis = _mm512_cmp_pd_mask(h, _mm512_setzero_pd(), _CMP_GT_OQ);
    const __m512d k = _mm512_div_pd(_mm512_fmsub_pd(h, vcos, _mm512_mul_pd(dz, vsin)), h);
    // On the axis (h = 0: k is 0 / 0) the input is kept; it converts back exactly.
    x = _mm512_maskz_cvtpd_ps(kAll, _mm512_mask_blend_pd(off_axis, dx, _mm512_mul_pd(dx, k)));
    y = _mm512_maskz_cvtpd_ps(kAll, _mm512_mask_blend_pd(off_axis, dy, _mm512_mul_pd(dy, k)));
    const __m512d nz = _mm512_fmadd_pd(dz, vcos, _mm512_mul_pd(h, vsin));
    z = _mm512_maskz_cvtpd_ps(kAll, _mm512_mask_blend_pd(off_axis, dz, nz));
#else
    __m128 xs[2] = {_mm256_castps256_ps128(x), _mm256_extractf128_ps(x, 1)};
    __m128 ys[2] = {_mm256_castps256_ps128(y), _mm256_extractf128_ps(y, 1)};
    __m128 zs[2] = {_mm256_castps256_ps128(z), _mm256_extractf128_ps(z, 1)};
    for (int half = 0; half < 2; ++half) apply4(xs[half], ys[half], zs[half]);
    x = _mm256_set_m128(xs[1], xs[0]);
    y = _mm256_set_m128(ys[1], ys[0]);
    z = _mm256_set_m128(zs[1], zs[0]);
#endif
  }

  /// apply() to four points given as float vectors, in place.
  void apply4(__m128& x, __m128& y, __m128& z) const {
    const __m256d vcos = _mm256_set1_pd(c), vsin = _mm256_set1_pd(s);
    const __m256d dx = _mm256_cvtps_pd(x), dy = _mm256_cvtps_pd(y), dz = _mm256_cvtps_pd(z);
    const __m256d h = _mm256_sqrt_pd(_mm256_fmadd_pd(dx, dx, _mm256_mul_pd(dy, dy)));
    const __m256d off_axis = _mm256_cmp_pd(h, _mm256_setzero_pd(), _CMP_GT_OQ);
    const __m256d k = _mm256_div_pd(_mm256_fmsub_pd(h, vcos, _mm256_mul_pd(dz, vsin)), h);
    x = _mm256_cvtpd_ps(_mm256_blendv_pd(dx, _mm256_mul_pd(dx, k), off_axis));
    y = _mm256_cvtpd_ps(_mm256_blendv_pd(dy, _mm256_mul_pd(dy, k), off_axis));
    z = _mm256_cvtpd_ps(
        _mm256_blendv_pd(dz, _mm256_fmadd_pd(dz, vcos, _mm256_mul_pd(h, vsin)), off_axis));
  }
#endif

  /// apply() to points i < n given as coordinate arrays: with AVX2 and FMA eight at a time
  /// (the scalar loop does not vectorise: its square root and division are ~0.5 ms of reading
  /// a 124k-point scan).
  void apply_n(float* x, float* y, float* z, std::size_t n) const {
    std::size_t i = 0;
#ifdef FASTLO_KITTI_VC_AVX2
    for (; i + 8 <= n; i += 8) {
      __m256 vx = _mm256_loadu_ps(x + i), vy = _mm256_loadu_ps(y + i), vz = _mm256_loadu_ps(z + i);
      apply8(vx, vy, vz);
      _mm256_storeu_ps(x + i, vx);
      _mm256_storeu_ps(y + i, vy);
      _mm256_storeu_ps(z + i, vz);
    }
#endif
    for (; i < n; ++i) apply(x[i], y[i], z[i]);
  }
};

#ifdef FASTLO_KITTI_VC_AVX2
/// Eight (x, y, z, i) float records at src: transposed to coordinate vectors, corrected
/// (VerticalCorrection::apply8), transposed back and stored at dst (any alignment; dst may be
/// src). False when a corrected coordinate left float range.
inline bool correct_records8(const float* src, float* dst, const VerticalCorrection& vc) {
  // Each register holds two records; the in-lane 4 x 4 transpose gives coordinate vectors with
  // the points in the order 0 2 4 6 1 3 5 7, and the same transpose undoes it.
  auto transpose = [](__m256& a, __m256& b, __m256& c, __m256& d) {
    const __m256 t0 = _mm256_unpacklo_ps(a, b), t1 = _mm256_unpackhi_ps(a, b);
    const __m256 t2 = _mm256_unpacklo_ps(c, d), t3 = _mm256_unpackhi_ps(c, d);
    a = _mm256_shuffle_ps(t0, t2, _MM_SHUFFLE(1, 0, 1, 0));
    b = _mm256_shuffle_ps(t0, t2, _MM_SHUFFLE(3, 2, 3, 2));
    c = _mm256_shuffle_ps(t1, t3, _MM_SHUFFLE(1, 0, 1, 0));
    d = _mm256_shuffle_ps(t1, t3, _MM_SHUFFLE(3, 2, 3, 2));
  };
  __m256 r0 = _mm256_loadu_ps(src), r1 = _mm256_loadu_ps(src + 8);
  __m256 r2 = _mm256_loadu_ps(src + 16), r3 = _mm256_loadu_ps(src + 24);
  transpose(r0, r1, r2, r3);  // x, y, z, intensity
  vc.apply8(r0, r1, r2);
  const __m256 abs_mask = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fffffff));
  const __m256 inf = _mm256_set1_ps(std::numeric_limits<float>::infinity());
  auto finite = [&](__m256 v) {
    return _mm256_cmp_ps(_mm256_and_ps(v, abs_mask), inf, _CMP_LT_OQ);
  };
  const __m256 all = _mm256_and_ps(finite(r0), _mm256_and_ps(finite(r1), finite(r2)));
  const int ok = _mm256_movemask_ps(all);
  transpose(r0, r1, r2, r3);
  _mm256_storeu_ps(dst, r0);
  _mm256_storeu_ps(dst + 8, r1);
  _mm256_storeu_ps(dst + 16, r2);
  _mm256_storeu_ps(dst + 24, r3);
  return ok == 0xff;
}
#endif

/// Converts n packed records at bytes (any alignment) and appends the kept ones to out.
template <class P>
void append_kitti_records(const char* bytes, std::size_t n, std::vector<P>& out,
                          const VerticalCorrection& vc, std::size_t& dropped) {
  if (n == 0) return;  // bytes may be null
  const bool swap = !host_is_little_endian();
  auto load = [&](std::size_t k, float (&v)[4]) {
    if (!swap) {
      std::memcpy(v, bytes + k * kKittiRecord, sizeof v);
      return;
    }
    for (int i = 0; i < 4; ++i) {
      const std::uint32_t u = load_bytes<std::uint32_t>(bytes + k * kKittiRecord + 4 * i, true);
      std::memcpy(&v[i], &u, 4);
    }
  };
  auto make = [&](const float (&v)[4]) {
    P p = point::make<P>(v[0], v[1], v[2]);
    point::set_intensity(p, v[3]);
    return p;
  };
  auto finite = [](const float (&v)[4]) {
    return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]) &&
           std::isfinite(v[3]);
  };
  // Scans are nearly always all finite. One vectorisable pass over the exponent bits proves it,
  // and the conversion then runs without the data-dependent compaction of the general loop
  // (about 4x faster on a 124k-point scan).
  std::uint32_t nonfinite = swap ? 1u : 0u;
  for (std::size_t w = 0; w < 4 * n && !swap; ++w) {
    std::uint32_t u;
    std::memcpy(&u, bytes + 4 * w, 4);
    nonfinite |= (u & 0x7f800000u) == 0x7f800000u;
  }
  float v[4];
  if (nonfinite == 0) {
    const std::size_t base = out.size();
    out.resize(base + n);
    P* dst = out.data() + base;
    if (!vc.active) {
      if constexpr (std::is_same_v<P, PointXYZI>) {  // the records' own layout
        static_assert(sizeof(PointXYZI) == kKittiRecord && std::is_standard_layout_v<PointXYZI>);
        std::memcpy(static_cast<void*>(dst), bytes, n * kKittiRecord);
        return;
      }
      for (std::size_t k = 0; k < n; ++k) {
        load(k, v);
        dst[k] = make(v);
      }
      return;
    }
#ifdef FASTLO_KITTI_VC_AVX2
    if constexpr (std::is_same_v<P, PointXYZI>) {
      // The records are PointXYZI's layout: corrected eight at a time straight into out.
      static_assert(sizeof(PointXYZI) == kKittiRecord && std::is_standard_layout_v<PointXYZI>);
      const float* src = reinterpret_cast<const float*>(bytes);  // read by unaligned loads only
      float* f = &dst->x;
      bool in_range = true;
      std::size_t k = 0;
      for (; k + 8 <= n; k += 8) in_range &= correct_records8(src + 4 * k, f + 4 * k, vc);
      std::memcpy(static_cast<void*>(dst + k), bytes + k * kKittiRecord, (n - k) * kKittiRecord);
      for (; k < n; ++k) {
        vc.apply(dst[k].x, dst[k].y, dst[k].z);
        in_range &= std::isfinite(dst[k].x) && std::isfinite(dst[k].y) && std::isfinite(dst[k].z);
      }
      if (in_range) return;
      out.resize(base);  // a rotated point left float range (only near FLT_MAX): redo, dropping it
    } else
#endif
    {
      // The correction in blocks of coordinate arrays (VerticalCorrection::apply_n).
      constexpr std::size_t kBlock = 256;
      float xs[kBlock], ys[kBlock], zs[kBlock], is[kBlock];
      bool left_range = false;
      for (std::size_t k0 = 0; k0 < n; k0 += kBlock) {
        const std::size_t m = std::min(kBlock, n - k0);
        for (std::size_t j = 0; j < m; ++j) {
          load(k0 + j, v);
          xs[j] = v[0];
          ys[j] = v[1];
          zs[j] = v[2];
          is[j] = v[3];
        }
        vc.apply_n(xs, ys, zs, m);
        for (std::size_t j = 0; j < m; ++j) {
          const float w[4] = {xs[j], ys[j], zs[j], is[j]};
          left_range |= !finite(w);
          dst[k0 + j] = make(w);
        }
      }
      if (!left_range) return;
      out.resize(base);  // a rotated point left float range (only near FLT_MAX): redo, dropping it
    }
  }
  out.reserve(out.size() + n);
  for (std::size_t k = 0; k < n; ++k) {
    load(k, v);
    if (!finite(v)) {
      ++dropped;
      continue;
    }
    if (vc.active) {
      vc.apply(v[0], v[1], v[2]);
      if (!finite(v)) {  // a point near FLT_MAX can rotate out of float range
        ++dropped;
        continue;
      }
    }
    out.push_back(make(v));
  }
}

inline void set_stats(ReadStats* stats, std::size_t n, std::size_t dropped) {
  if (stats) *stats = ReadStats{n, dropped};
}

}  // namespace detail

/// Parses a KITTI scan held in memory, appending its points to out (out is not cleared).
/// name stands for the path in error messages.
template <class P>
void parse_kitti_bin(std::string_view data, const std::string& name, std::vector<P>& out,
                     const ReadOptions& opt = {}, ReadStats* stats = nullptr) {
  point::require_point<P>();
  const std::size_t n = detail::kitti_point_count(data.size(), name, opt);
  std::size_t dropped = 0;
  detail::append_kitti_records(data.data(), n, out,
                               detail::VerticalCorrection(opt.vertical_correction_deg), dropped);
  detail::set_stats(stats, n, dropped);
}

template <class P = PointXYZI>
std::vector<P> parse_kitti_bin(std::string_view data, const std::string& name,
                               const ReadOptions& opt = {}, ReadStats* stats = nullptr) {
  std::vector<P> out;
  parse_kitti_bin(data, name, out, opt, stats);
  return out;
}

/// Reads a KITTI .bin scan, appending its points to out (out is not cleared: clear it and call
/// again to reuse its capacity). The file streams through a 64 KiB buffer that stays in cache,
/// so a read allocates nothing beyond out's growth (a fresh 2 MB buffer per scan costs more in
/// page faults than the whole conversion).
template <class P>
void read_kitti_bin(const std::filesystem::path& path, std::vector<P>& out,
                    const ReadOptions& opt = {}, ReadStats* stats = nullptr) {
  point::require_point<P>();
  detail::File f(path, false);
  std::size_t bytes = 0;
  if (!f.regular_size(bytes)) {  // a pipe or a device
    const auto all = detail::FileBytes::read(path);
    parse_kitti_bin(all.view(), path.string(), out, opt, stats);
    return;
  }
  const std::size_t n = detail::kitti_point_count(bytes, path, opt);
  f.unbuffered();
  out.reserve(out.size() + n);
  constexpr std::size_t kChunk = 4096;  // points per read
  const std::unique_ptr<char[]> buf(new char[kChunk * detail::kKittiRecord]);
  const detail::VerticalCorrection vc(opt.vertical_correction_deg);
  std::size_t dropped = 0;
  for (std::size_t done = 0; done < n;) {
    const std::size_t want = std::min(kChunk, n - done);
    const std::size_t got = f.read(buf.get(), want * detail::kKittiRecord);
    if (got != want * detail::kKittiRecord)
      detail::fail(path, "file shrank while being read: expected " + std::to_string(bytes) +
                             " bytes, got " + std::to_string(done * detail::kKittiRecord + got));
    detail::append_kitti_records(buf.get(), want, out, vc, dropped);
    done += want;
  }
  detail::set_stats(stats, n, dropped);
}

template <class P = PointXYZI>
std::vector<P> read_kitti_bin(const std::filesystem::path& path, const ReadOptions& opt = {},
                              ReadStats* stats = nullptr) {
  std::vector<P> out;
  read_kitti_bin(path, out, opt, stats);
  return out;
}

namespace detail {
template <class P>
std::string kitti_bin_bytes(const std::vector<P>& points) {
  std::string bytes;
  bytes.reserve(points.size() * kKittiRecord);
  for (const P& p : points)
    for (const float v : {point::x(p), point::y(p), point::z(p), point::intensity(p)})
      append_le(bytes, v);
  return bytes;
}
}  // namespace detail

/// Writes points as a KITTI .bin (float32 x y z intensity; intensity 0 when P has none).
template <class P>
void write_kitti_bin(const std::filesystem::path& path, const std::vector<P>& points) {
  point::require_point<P>();
  detail::write_file(path, detail::kitti_bin_bytes(points));
}

/// Parses a KITTI calibration file held in memory and returns Tr, the transform from the Velodyne
/// frame to cam0 (T_cam0_velo). Keys, in order of preference:
///   "Tr:" (odometry calib.txt) or "Tr_velo_to_cam:" (object/tracking calib), 12 numbers, 3x4
///   row-major; or "R:" (9 numbers) with "T:" (3 numbers), as in raw calib_velo_to_cam.txt.
/// Other lines are ignored. A missing key or a key line with the wrong count throws IoError.
inline SE3d parse_kitti_calib(std::string_view text, const std::string& name) {
  detail::Lines lines(text);
  std::string_view line;
  double tr[12], rot[9], trans[3];
  bool have_tr = false, have_r = false, have_t = false;
  auto take = [&](std::string_view rest, double* out, std::size_t want, std::string_view key) {
    const std::size_t n = detail::parse_line_numbers(rest, out, want, name, lines.number());
    if (n != want)
      detail::fail(name, "line " + std::to_string(lines.number()) + ": '" + std::string(key) +
                             ":' needs " + std::to_string(want) + " numbers, found " +
                             std::to_string(n));
    detail::require_finite(out, want, name, lines.number());
  };
  while (lines.next(line)) {
    const std::size_t colon = line.find(':');
    if (colon == std::string_view::npos) continue;
    const std::string_view key = detail::trim(line.substr(0, colon));
    const std::string_view rest = line.substr(colon + 1);
    if ((key == "Tr" || key == "Tr_velo_to_cam") && !have_tr) {
      take(rest, tr, 12, key);
      have_tr = true;
    } else if (key == "R" && !have_r) {
      take(rest, rot, 9, key);
      have_r = true;
    } else if (key == "T" && !have_t) {
      take(rest, trans, 3, key);
      have_t = true;
    }
  }
  if (have_tr) return detail::se3_from_rows(tr);
  if (have_r && have_t) {
    const double v[12] = {rot[0], rot[1], rot[2], trans[0], rot[3], rot[4],
                          rot[5], trans[1], rot[6], rot[7], rot[8], trans[2]};
    return detail::se3_from_rows(v);
  }
  detail::fail(name, "no 'Tr:' or 'Tr_velo_to_cam:' line (nor 'R:' with 'T:')");
}

inline SE3d read_kitti_calib(const std::filesystem::path& path) {
  const auto bytes = detail::FileBytes::read(path);
  return parse_kitti_calib(bytes.view(), path.string());
}

/// Parses KITTI times.txt held in memory: one number (seconds) a line; blank lines and '#'
/// comments are skipped. A line with another count of numbers throws IoError naming it.
inline std::vector<double> parse_times(std::string_view text, const std::string& name) {
  std::vector<double> out;
  detail::Lines lines(text);
  std::string_view line;
  while (lines.next(line)) {
    if (detail::is_blank_or_comment(line)) continue;
    double v = 0.0;
    const std::size_t n = detail::parse_line_numbers(line, &v, 1, name, lines.number());
    if (n != 1)
      detail::fail(name, "line " + std::to_string(lines.number()) +
                             ": expected 1 number (a time in seconds), found " + std::to_string(n));
    if (!std::isfinite(v))
      detail::fail(name, "line " + std::to_string(lines.number()) + ": time is not finite");
    out.push_back(v);
  }
  return out;
}

inline std::vector<double> read_times(const std::filesystem::path& path) {
  const auto bytes = detail::FileBytes::read(path);
  return parse_times(bytes.view(), path.string());
}

}  // namespace fastlo::io
