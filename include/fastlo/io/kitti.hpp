// SPDX-License-Identifier: MIT
#pragma once
/// KITTI odometry files: Velodyne scans (.bin), calib.txt and times.txt.
///
/// A .bin scan is a flat array of little-endian float32 records (x, y, z, reflectance), 16 bytes
/// per point, no header. The reader fills x y z and intensity (= reflectance) of P; KITTI stores
/// no per-point time, so P's time stays 0. Points with a non-finite value are dropped and counted.
#include <fastlo/core/types.hpp>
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
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#if defined(__AVX2__) && defined(__FMA__) && !defined(FASTLO_NO_SIMD)
#include <immintrin.h>
#define FASTLO_KITTI_VC_AVX2 1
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
  /// contracts them), as apply_n fuses them four points at a time: both give the same bits.
  void apply(float& x, float& y, float& z) const {
    const double dx = x, dy = y, dz = z;
#ifdef __FMA__
    const double h = std::sqrt(std::fma(dx, dx, dy * dy));
    if (!(h > 0.0)) return;
    const double k = std::fma(h, c, -(dz * s)) / h;
    z = static_cast<float>(std::fma(dz, c, h * s));
#else
    const double h = std::sqrt(dx * dx + dy * dy);
    if (!(h > 0.0)) return;
    const double k = (h * c - dz * s) / h;
    z = static_cast<float>(dz * c + h * s);
#endif
    x = static_cast<float>(dx * k);
    y = static_cast<float>(dy * k);
  }

  /// apply() to points i < n given as coordinate arrays: with AVX2 and FMA four at a time,
  /// the axis case selected instead of branched on (the scalar loop does not vectorise: its
  /// square root and division are ~0.5 ms of reading a 124k-point scan).
  void apply_n(float* x, float* y, float* z, std::size_t n) const {
    std::size_t i = 0;
#ifdef FASTLO_KITTI_VC_AVX2
    const __m256d vcos = _mm256_set1_pd(c), vsin = _mm256_set1_pd(s);
    const __m256d zero = _mm256_setzero_pd();
    for (; i + 4 <= n; i += 4) {
      const __m256d dx = _mm256_cvtps_pd(_mm_loadu_ps(x + i));
      const __m256d dy = _mm256_cvtps_pd(_mm_loadu_ps(y + i));
      const __m256d dz = _mm256_cvtps_pd(_mm_loadu_ps(z + i));
      const __m256d h = _mm256_sqrt_pd(_mm256_fmadd_pd(dx, dx, _mm256_mul_pd(dy, dy)));
      const __m256d off_axis = _mm256_cmp_pd(h, zero, _CMP_GT_OQ);
      const __m256d k = _mm256_div_pd(_mm256_fmsub_pd(h, vcos, _mm256_mul_pd(dz, vsin)), h);
      // On the axis (h = 0: k is 0 / 0) the input is kept; it converts back exactly.
      const __m256d nx = _mm256_blendv_pd(dx, _mm256_mul_pd(dx, k), off_axis);
      const __m256d ny = _mm256_blendv_pd(dy, _mm256_mul_pd(dy, k), off_axis);
      const __m256d nz = _mm256_blendv_pd(dz, _mm256_fmadd_pd(dz, vcos, _mm256_mul_pd(h, vsin)),
                                          off_axis);
      _mm_storeu_ps(x + i, _mm256_cvtpd_ps(nx));
      _mm_storeu_ps(y + i, _mm256_cvtpd_ps(ny));
      _mm_storeu_ps(z + i, _mm256_cvtpd_ps(nz));
    }
#endif
    for (; i < n; ++i) apply(x[i], y[i], z[i]);
  }
};

/// Converts n packed records at bytes (any alignment) and appends the kept ones to out.
template <class P>
void append_kitti_records(const char* bytes, std::size_t n, std::vector<P>& out,
                          const VerticalCorrection& vc, std::size_t& dropped) {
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
      for (std::size_t k = 0; k < n; ++k) {
        load(k, v);
        dst[k] = make(v);
      }
      return;
    }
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
