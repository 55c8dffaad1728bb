// SPDX-License-Identifier: MIT
#pragma once
/// Scan Context place descriptor (G. Kim and A. Kim, "Scan Context: Egocentric Spatial Descriptor
/// for Place Recognition within 3D Point Cloud Map", IROS 2018).
///
/// A polar bird's-eye grid of 20 rings x 60 sectors out to 80 m; each cell holds the maximum point
/// height (plus the sensor height, so ground-level structure is positive and empty cells are 0).
/// Retrieval uses the rotation-invariant ring key (occupancy ratio of each ring, Sec. III-C); the
/// distance is
/// 1 - the mean cosine similarity of corresponding non-empty columns at the best circular
/// column shift (paper eq. 5-6); that shift is the yaw between the scans.
#include <fastlo/core/types.hpp>
#include <fastlo/loop/polar.hpp>
#include <fastlo/loop/types.hpp>

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <limits>

namespace fastlo::loop {

class ScanContext {
 public:
  static constexpr int kRings = 20;
  static constexpr int kSectors = 60;
  /// Retrieval key length (one value per ring).
  static constexpr int kKeySize = kRings;

  struct Config {
    /// Outer radius of the last ring (m).
    double max_range = 80.0;
    /// Points closer than this (m) are ignored (the vehicle's own body, rain).
    double min_range = 1.0;
    /// Added to every point's z (sensor frame) so that cell heights are positive; Kim & Kim use
    /// 2.0 m for KITTI's 1.73 m mounting. Points still below zero count as height 0.
    double sensor_height = 2.0;
    /// Accept a match at or below this distance. Measured on our synthetic streets (see
    /// docs/loop_closure.md): revisits within ~1.2 m score 0.21-0.35, other places >= 0.38;
    /// at a 2.3 m offset both overlap around 0.45. Kim & Kim report 0.1-0.5 as the useful range.
    double accept_distance = 0.35;
    /// -1: try all 60 column shifts (exact, ~10 us). r >= 0: only +-r sectors around the shift
    /// that best aligns the sector keys (the paper's fast pre-alignment).
    int shift_search_radius = -1;
  };

  using Grid = Eigen::Matrix<float, kRings, kSectors>;
  using Key = Eigen::Matrix<float, kKeySize, 1>;

  struct Descriptor {
    Grid cells = Grid::Zero();
    /// Column norms, cached for the cosine distance.
    Eigen::Matrix<float, 1, kSectors> column_norms = Eigen::Matrix<float, 1, kSectors>::Zero();
    /// Mean of each column (the paper's sector key, for the optional pre-alignment).
    Eigen::Matrix<float, 1, kSectors> sector_key = Eigen::Matrix<float, 1, kSectors>::Zero();
    /// Fraction of occupied sectors per ring (the paper's ring key; the mean height per ring
    /// changed 3x more under a re-binning yaw in our tests).
    Key ring_key = Key::Zero();
  };

  ScanContext() = default;
  explicit ScanContext(const Config& config) : config_(config) {}

  const Config& config() const { return config_; }

  /// Descriptor of a scan given in its own sensor frame (z up).
  Descriptor compute(const Cloud& points_sensor_frame) const {
    Descriptor d;
    const float max_r = static_cast<float>(config_.max_range);
    const float min_r2 = static_cast<float>(config_.min_range * config_.min_range);
    const float max_r2 = max_r * max_r;
    const float ring_scale = static_cast<float>(kRings) / max_r;
    const float h = static_cast<float>(config_.sensor_height);
    for (const Vec3f& p : points_sensor_frame) {
      const float r2 = p.x() * p.x() + p.y() * p.y();
      if (!(r2 >= min_r2 && r2 < max_r2) || !std::isfinite(p.z())) continue;
      const int ring = std::min(kRings - 1, static_cast<int>(std::sqrt(r2) * ring_scale));
      const int sector = detail::azimuth_bin(detail::azimuth(p.x(), p.y()), kSectors);
      float& c = d.cells(ring, sector);
      c = std::max(c, p.z() + h);
    }
    d.column_norms = d.cells.colwise().norm();
    d.sector_key = d.cells.colwise().mean();
    d.ring_key = (d.cells.array() > 0.0f).cast<float>().rowwise().mean();
    return d;
  }

  /// Ring key for KD-tree retrieval (invariant to yaw up to bin-edge effects).
  Key key(const Descriptor& d) const { return d.ring_key; }

  /// Distance and yaw between two descriptors (paper eq. 5-6). The yaw is refined below one
  /// sector (6 deg) by a parabola through the distances at the best shift and its neighbours.
  Match compare(const Descriptor& query, const Descriptor& candidate) const {
    // G(j, k) = <query column j, candidate column k>; then shift s pairs j with j + s.
    const Eigen::Matrix<float, kSectors, kSectors> gram =
        query.cells.transpose() * candidate.cells;
    auto distance_at = [&](int s) {
      double sum = 0.0;
      int n = 0;
      for (int j = 0; j < kSectors; ++j) {
        const int k = detail::wrap_index(j + s, kSectors);
        const float nq = query.column_norms[j];
        const float nc = candidate.column_norms[k];
        if (nq <= 0.0f || nc <= 0.0f) continue;
        sum += static_cast<double>(gram(j, k)) / (static_cast<double>(nq) * nc);
        ++n;
      }
      return n > 0 ? 1.0 - sum / n : 1.0;
    };

    int first = 0, last = kSectors - 1;
    if (config_.shift_search_radius >= 0) {
      const int s0 = best_sector_key_shift(query, candidate);
      first = s0 - config_.shift_search_radius;
      last = s0 + config_.shift_search_radius;
    }
    double dist[kSectors];
    bool have[kSectors] = {};
    int best = 0;
    double best_d = std::numeric_limits<double>::infinity();
    for (int s = first; s <= last; ++s) {
      const int w = detail::wrap_index(s, kSectors);
      if (have[w]) continue;
      dist[w] = distance_at(w);
      have[w] = true;
      if (dist[w] < best_d) {
        best_d = dist[w];
        best = w;
      }
    }
    const int lo = detail::wrap_index(best - 1, kSectors);
    const int hi = detail::wrap_index(best + 1, kSectors);
    const double dl = have[lo] ? dist[lo] : distance_at(lo);
    const double dh = have[hi] ? dist[hi] : distance_at(hi);
    double offset = 0.0;
    const double curvature = dl - 2.0 * best_d + dh;
    if (curvature > 1e-12) offset = std::clamp(0.5 * (dl - dh) / curvature, -0.5, 0.5);

    Match m;
    m.distance = std::clamp(best_d, 0.0, 1.0);
    m.yaw = wrap_angle((best + offset) * (detail::kTwoPi / kSectors));
    return m;
  }

 private:
  static int best_sector_key_shift(const Descriptor& q, const Descriptor& c) {
    int best = 0;
    float best_cost = std::numeric_limits<float>::infinity();
    for (int s = 0; s < kSectors; ++s) {
      float cost = 0.0f;
      for (int j = 0; j < kSectors; ++j) {
        cost += std::fabs(q.sector_key[j] - c.sector_key[detail::wrap_index(j + s, kSectors)]);
      }
      if (cost < best_cost) {
        best_cost = cost;
        best = s;
      }
    }
    return best;
  }

  Config config_{};
};

}  // namespace fastlo::loop
