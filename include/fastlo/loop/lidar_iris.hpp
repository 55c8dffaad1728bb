// SPDX-License-Identifier: MIT
#pragma once
/// LiDAR Iris place descriptor (Y. Wang, Z. Sun, C.-Z. Xu, S. Sarma, J. Yang, H. Kong, "LiDAR
/// Iris for Loop-Closure Detection", IROS 2020).
///
/// 1. A bird's-eye polar image of 80 range rows (1 m) x 360 angular columns (1 deg); each pixel
///    is an 8-bit code whose bit b is set when a point falls in height band b (paper Sec. III-A).
/// 2. Each row, read as a periodic 1-D signal over the angle, is filtered with a bank of 4
///    one-sided log-Gabor filters G(f) = exp(-(ln(f/f0))^2 / (2 ln(sigma/f0)^2)) (paper eq. 1;
///    minimum wavelength 18 columns, multiplier 2.1, sigma/f0 0.75). The signs of the real and
///    imaginary responses give 8 template bits per pixel; responses of low magnitude have a
///    meaningless phase and are masked (paper Sec. III-B).
/// 3. Two descriptors are aligned by the circular column shift that maximises the phase
///    correlation of their images (paper Sec. III-C, pooled over rows), refined by +-2 columns of
///    the masked Hamming distance (fraction of differing valid bits), which is the distance. The
///    half-turn alternative of the coarse shift is tried too, as the reference implementation does.
///
/// Memory: 3 bytes per pixel (code, template, mask) = 86 KB per keyframe.
#include <fastlo/core/types.hpp>
#include <fastlo/loop/polar.hpp>
#include <fastlo/loop/types.hpp>

#include <Eigen/Core>
#include <unsupported/Eigen/FFT>

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <cstdint>
#include <cstring>
#include <limits>
#include <utility>
#include <vector>

namespace fastlo::loop {

class LidarIris {
 public:
  static constexpr int kRows = 80;
  static constexpr int kCols = 360;
  static constexpr int kScales = 4;
  static constexpr int kBands = 8;
  /// Retrieval key length (one value per range row).
  static constexpr int kKeySize = kRows;

  struct Config {
    /// Range covered by the rows (m); row height = max_range / 80.
    double max_range = 80.0;
    /// Points closer than this (m) are ignored.
    double min_range = 1.0;
    /// Lower edge of height band 0, in the sensor frame (m). The default, for a sensor ~1.7 m
    /// above the road, starts 0.2 m above the ground: ground returns exist at every place and
    /// in every direction, so they would set the same bit everywhere and only dilute the code.
    /// Points above the last band count in the last band (the reference clamps the same way).
    double min_z = -1.5;
    /// Height of each of the 8 bands (m): bands cover [min_z, min_z + 8 * band_height).
    double band_height = 1.0;
    /// Log-Gabor bank (paper Sec. III-B, the reference configuration).
    double min_wavelength = 18.0;
    double wavelength_multiplier = 2.1;
    double sigma_on_f = 0.75;
    /// A response is masked when its magnitude is below this fraction of the mean magnitude of
    /// that scale over the image's occupied rows (empty rows are always masked).
    double mask_ratio = 0.3;
    /// Accept a match at or below this masked Hamming distance; unrelated places score ~0.5.
    /// The reference uses 0.3; see docs/loop_closure.md for the measured separation.
    double accept_distance = 0.3;
    /// Phase-correlation peaks refined per comparison (the reference refines only the highest).
    int num_peaks = 4;
    /// Also try each peak + 180 deg (the reference's "flipped" match).
    bool try_flipped = true;
    /// Columns searched on each side of the coarse shift.
    int refine_radius = 2;
  };

  using Key = Eigen::Matrix<float, kKeySize, 1>;

  struct Descriptor {
    /// Height code per pixel, row-major (row = range, column = azimuth).
    std::vector<std::uint8_t> code;
    /// Template bits per pixel: bit s = Re(response_s) > 0, bit 4 + s = Im(response_s) > 0.
    std::vector<std::uint8_t> bits;
    /// Mask bits per pixel, same layout as bits; a set bit is unreliable.
    std::vector<std::uint8_t> mask;
    /// Rows that hold at least one point (their bit r; rows < 128).
    std::array<std::uint64_t, 2> occupied_rows{};
    Key key = Key::Zero();
  };

  LidarIris() = default;
  explicit LidarIris(const Config& config) : config_(config) {}

  const Config& config() const { return config_; }

  /// Descriptor of a scan given in its own sensor frame (z up).
  Descriptor compute(const Cloud& points_sensor_frame) const {
    Descriptor d;
    d.code.assign(kPixels, 0);
    d.bits.assign(kPixels, 0);
    d.mask.assign(kPixels, 0xff);
    const float max_r2 = static_cast<float>(config_.max_range * config_.max_range);
    const float min_r2 = static_cast<float>(config_.min_range * config_.min_range);
    const float row_scale = static_cast<float>(kRows / config_.max_range);
    const float min_z = static_cast<float>(config_.min_z);
    const float inv_band = static_cast<float>(1.0 / config_.band_height);
    for (const Vec3f& p : points_sensor_frame) {
      const float r2 = p.x() * p.x() + p.y() * p.y();
      if (!(r2 >= min_r2 && r2 < max_r2)) continue;
      const float band_f = (p.z() - min_z) * inv_band;
      if (!(band_f >= 0.0f)) continue;  // below the lowest band, or NaN
      const int band = std::min(kBands - 1, static_cast<int>(band_f));
      const int row = std::min(kRows - 1, static_cast<int>(std::sqrt(r2) * row_scale));
      const int col = detail::azimuth_bin(detail::azimuth(p.x(), p.y()), kCols);
      d.code[static_cast<std::size_t>(row * kCols + col)] |=
          static_cast<std::uint8_t>(1u << band);
    }
    encode(d);
    return d;
  }

  /// Per-row mean number of set height bits / 8: invariant to yaw, in [0, 1].
  Key key(const Descriptor& d) const { return d.key; }

  /// Masked Hamming distance at the best circular column shift, and the yaw that shift implies.
  Match compare(const Descriptor& query, const Descriptor& candidate) const {
    const std::vector<int> coarse = phase_correlation_peaks(query, candidate, config_.num_peaks);
    Match best;
    best.distance = std::numeric_limits<double>::infinity();
    int best_shift = 0;
    std::array<bool, kCols> tried{};
    const int hypotheses = config_.try_flipped ? 2 : 1;
    for (int peak : coarse) {
      for (int h = 0; h < hypotheses; ++h) {
        const int center = peak + h * (kCols / 2);
        for (int dlt = -config_.refine_radius; dlt <= config_.refine_radius; ++dlt) {
          const int s = detail::wrap_index(center + dlt, kCols);
          if (tried[static_cast<std::size_t>(s)]) continue;
          tried[static_cast<std::size_t>(s)] = true;
          const double dist = hamming(query, candidate, s);
          if (dist < best.distance) {
            best.distance = dist;
            best.flipped = h == 1;
            best_shift = s;
          }
        }
      }
    }
    if (coarse.empty()) best.distance = 1.0;
    best.yaw = wrap_angle(best_shift * (detail::kTwoPi / kCols));
    return best;
  }

  /// Masked Hamming distance with query column j paired with candidate column j + shift.
  /// 1.0 when no bit is valid in both.
  static double hamming(const Descriptor& q, const Descriptor& c, int shift) {
    shift = detail::wrap_index(shift, kCols);
    std::uint64_t diff = 0, valid = 0;
    for (int r = 0; r < kRows; ++r) {
      if (!row_occupied(q, r) || !row_occupied(c, r)) continue;
      const std::uint8_t* tq = q.bits.data() + r * kCols;
      const std::uint8_t* mq = q.mask.data() + r * kCols;
      const std::uint8_t* tc = c.bits.data() + r * kCols;
      const std::uint8_t* mc = c.mask.data() + r * kCols;
      // Two contiguous runs: j in [0, kCols - shift) and [kCols - shift, kCols).
      count_run(tq, mq, tc + shift, mc + shift, kCols - shift, diff, valid);
      count_run(tq + (kCols - shift), mq + (kCols - shift), tc, mc, shift, diff, valid);
    }
    return valid > 0 ? static_cast<double>(diff) / static_cast<double>(valid) : 1.0;
  }

 private:
  static constexpr int kPixels = kRows * kCols;
  using Complex = std::complex<float>;

  static bool row_occupied(const Descriptor& d, int r) {
    return (d.occupied_rows[static_cast<std::size_t>(r >> 6)] >> (r & 63)) & 1u;
  }

  static void count_run(const std::uint8_t* tq, const std::uint8_t* mq, const std::uint8_t* tc,
                        const std::uint8_t* mc, int n, std::uint64_t& diff,
                        std::uint64_t& valid) {
    int j = 0;
    for (; j + 8 <= n; j += 8) {
      std::uint64_t a, b, ma, mb;
      std::memcpy(&a, tq + j, 8);
      std::memcpy(&b, tc + j, 8);
      std::memcpy(&ma, mq + j, 8);
      std::memcpy(&mb, mc + j, 8);
      const std::uint64_t v = ~(ma | mb);
      diff += static_cast<std::uint64_t>(detail::popcount64((a ^ b) & v));
      valid += static_cast<std::uint64_t>(detail::popcount64(v));
    }
    for (; j < n; ++j) {
      const std::uint64_t v = static_cast<std::uint8_t>(~(mq[j] | mc[j]));
      diff += static_cast<std::uint64_t>(detail::popcount64((tq[j] ^ tc[j]) & v));
      valid += static_cast<std::uint64_t>(detail::popcount64(v));
    }
  }

  /// Log-Gabor responses -> template and mask; also the occupancy and the key.
  void encode(Descriptor& d) const {
    Eigen::FFT<float> fft;
    // One-sided transfer functions: zero at DC and at negative frequencies, so the response is
    // complex (an analytic signal) and its phase is defined.
    std::array<std::vector<float>, kScales> filters;
    double wavelength = config_.min_wavelength;
    const double log_sigma = std::log(config_.sigma_on_f);
    for (int s = 0; s < kScales; ++s) {
      filters[static_cast<std::size_t>(s)].assign(kCols, 0.0f);
      const double f0 = 1.0 / wavelength;
      for (int k = 1; k <= kCols / 2; ++k) {
        const double lr = std::log((static_cast<double>(k) / kCols) / f0);
        filters[static_cast<std::size_t>(s)][static_cast<std::size_t>(k)] =
            static_cast<float>(std::exp(-(lr * lr) / (2.0 * log_sigma * log_sigma)));
      }
      wavelength *= config_.wavelength_multiplier;
    }

    std::vector<float> row(kCols);
    std::vector<Complex> spectrum(kCols), filtered(kCols), response(kCols);
    std::vector<float> magnitude(static_cast<std::size_t>(kScales) * kPixels, 0.0f);
    std::array<double, kScales> mean_mag{};
    int occupied = 0;
    d.occupied_rows = {0, 0};
    for (int r = 0; r < kRows; ++r) {
      const std::uint8_t* code = d.code.data() + r * kCols;
      int bits_set = 0;
      for (int c = 0; c < kCols; ++c) {
        row[static_cast<std::size_t>(c)] = static_cast<float>(code[c]);
        bits_set += detail::popcount64(code[c]);
      }
      d.key[r] = static_cast<float>(bits_set) / static_cast<float>(kCols * kBands);
      if (bits_set == 0) continue;
      d.occupied_rows[static_cast<std::size_t>(r >> 6)] |= std::uint64_t{1} << (r & 63);
      ++occupied;
      fft.fwd(spectrum.data(), row.data(), kCols);
      for (int s = 0; s < kScales; ++s) {
        const std::vector<float>& g = filters[static_cast<std::size_t>(s)];
        for (int k = 0; k < kCols; ++k) {
          filtered[static_cast<std::size_t>(k)] =
              spectrum[static_cast<std::size_t>(k)] * g[static_cast<std::size_t>(k)];
        }
        fft.inv(response.data(), filtered.data(), kCols);
        std::uint8_t* bits = d.bits.data() + r * kCols;
        float* mag = magnitude.data() + static_cast<std::size_t>(s) * kPixels + r * kCols;
        double sum = 0.0;
        for (int c = 0; c < kCols; ++c) {
          const Complex v = response[static_cast<std::size_t>(c)];
          if (v.real() > 0.0f) bits[c] |= static_cast<std::uint8_t>(1u << s);
          if (v.imag() > 0.0f) bits[c] |= static_cast<std::uint8_t>(1u << (s + kScales));
          mag[c] = std::abs(v);
          sum += mag[c];
        }
        mean_mag[static_cast<std::size_t>(s)] += sum;
      }
    }
    if (occupied == 0) return;
    for (int s = 0; s < kScales; ++s) {
      const float threshold = static_cast<float>(
          config_.mask_ratio * mean_mag[static_cast<std::size_t>(s)] / (occupied * kCols));
      const std::uint8_t clear =
          static_cast<std::uint8_t>(~((1u << s) | (1u << (s + kScales))));
      for (int r = 0; r < kRows; ++r) {
        if (!row_occupied(d, r)) continue;
        const float* mag = magnitude.data() + static_cast<std::size_t>(s) * kPixels + r * kCols;
        std::uint8_t* m = d.mask.data() + r * kCols;
        for (int c = 0; c < kCols; ++c) {
          if (mag[c] >= threshold && mag[c] > 0.0f) m[c] &= clear;
        }
      }
    }
  }

  /// The `count` highest local maxima (columns s, best first) of the phase correlation
  /// sum_j q[j] c[j + s], its cross-power spectrum pooled over the rows both images occupy and
  /// normalised to unit magnitude. The highest peak alone fails on off-centre revisits, where
  /// near structure moves in angle; refining a few peaks costs ~10 us each.
  static std::vector<int> phase_correlation_peaks(const Descriptor& q, const Descriptor& c,
                                                  int count) {
    Eigen::FFT<float> fft;
    std::vector<float> rq(kCols), rc(kCols);
    std::vector<Complex> fq(kCols), fc(kCols), cross(kCols, Complex(0.0f, 0.0f)), corr(kCols);
    bool any = false;
    for (int r = 0; r < kRows; ++r) {
      if (!row_occupied(q, r) || !row_occupied(c, r)) continue;
      any = true;
      const std::size_t base = static_cast<std::size_t>(r * kCols);
      for (std::size_t j = 0; j < static_cast<std::size_t>(kCols); ++j) {
        rq[j] = static_cast<float>(q.code[base + j]);
        rc[j] = static_cast<float>(c.code[base + j]);
      }
      fft.fwd(fq.data(), rq.data(), kCols);
      fft.fwd(fc.data(), rc.data(), kCols);
      for (std::size_t k = 1; k < static_cast<std::size_t>(kCols); ++k) {
        cross[k] += std::conj(fq[k]) * fc[k];
      }
    }
    if (!any) return {};
    cross[0] = Complex(0.0f, 0.0f);
    for (Complex& v : cross) {
      const float m = std::abs(v);
      v = m > 1e-20f ? v / m : Complex(0.0f, 0.0f);
    }
    fft.inv(corr.data(), cross.data(), kCols);
    std::vector<std::pair<float, int>> peaks;
    for (int s = 0; s < kCols; ++s) {
      const float v = corr[static_cast<std::size_t>(s)].real();
      const float l = corr[static_cast<std::size_t>(detail::wrap_index(s - 1, kCols))].real();
      const float h = corr[static_cast<std::size_t>(detail::wrap_index(s + 1, kCols))].real();
      if (v >= l && v > h) peaks.emplace_back(-v, s);
    }
    std::sort(peaks.begin(), peaks.end());
    std::vector<int> out;
    for (const auto& p : peaks) {
      if (static_cast<int>(out.size()) >= std::max(1, count)) break;
      out.push_back(p.second);
    }
    if (out.empty()) out.push_back(0);
    return out;
  }

  Config config_{};
};

}  // namespace fastlo::loop
