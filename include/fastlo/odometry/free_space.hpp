// SPDX-License-Identifier: MIT
#pragma once
/// The space one scan saw through, for telling where a later scan can be.
///
/// A spinning or scanning LiDAR's beam that returns at range r has passed through empty space
/// up to r. Another scan placed by a candidate pose puts some of its points in the first scan's
/// sensor frame; a point clearly nearer than what the first scan measured in its direction lies
/// where the first scan's beams went through, and the pose that put it there is wrong. Unlike
/// the registration's residuals, this test does not see the two scans' sampling patterns: a
/// scan registered against a map made of one earlier scan at zero motion lands on the same
/// rings, and a k-NN plane or surfel fit to those rings rewards standing still (docs/
/// robustness.md, "A moving start"); the free space of a road lined by rails is violated only
/// by what really moved, the posts, signs and gantries ahead.
#include <fastlo/core/lie.hpp>
#include <fastlo/core/types.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

namespace fastlo {

/// Per direction cell (azimuth x elevation, `cell_deg` wide) the nearest range one scan measured
/// in it, in the cells beside it and in the nearest measured rows below and above: the
/// neighbours cover the gaps between a spinning sensor's columns and rings, and taking the
/// nearest keeps the test conservative (at grazing incidence one cell spans a long stretch of
/// ground).
class FreeSpace {
 public:
  struct Config {
    /// Edge of a direction cell (degrees, > 0).
    double cell_deg = 0.25;
    /// A point violates the free space when it is nearer than the cell's range by more than
    /// margin + margin_per_metre * its range (metres, -): range noise, and the small offsets
    /// of a pose that is right but not yet converged.
    double margin = 0.3;
    double margin_per_metre = 0.02;
    /// A cell's range is also bounded by the nearest measured rows below and above it within
    /// this (degrees): wider than the widest gap between a spinning sensor's rings.
    double max_gap_deg = 2.0;
  };

  FreeSpace() = default;
  explicit FreeSpace(const Config& cfg) : cfg_(cfg) {}

  /// Starts a new image: add() every point of the scan, in its sensor frame, then finish().
  void begin() {
    pending_.clear();
    range_.clear();
    el_lo_ = std::numeric_limits<float>::infinity();
    el_hi_ = -el_lo_;
  }
  /// One measured point (sensor frame); non-finite points and points at the origin are skipped.
  void add(float x, float y, float z) {
    const float r = std::sqrt(x * x + y * y + z * z);
    if (!(r > 0.0f) || !std::isfinite(r)) return;
    const float az = std::atan2(y, x), el = std::asin(std::clamp(z / r, -1.0f, 1.0f));
    pending_.push_back({az, el, r});
    el_lo_ = std::min(el_lo_, el);
    el_hi_ = std::max(el_hi_, el);
  }
  /// Bins the added points and takes each cell's nearest range over its neighbourhood.
  void finish() {
    range_.clear();
    if (pending_.empty() || !(cfg_.cell_deg > 0.0)) return;
    inv_cell_ = static_cast<float>(180.0 / (M_PI * cfg_.cell_deg));
    cols_ = std::max(1, static_cast<int>(std::ceil(360.0 / cfg_.cell_deg)));
    rows_ = static_cast<int>((el_hi_ - el_lo_) * inv_cell_) + 1;
    std::vector<float> nearest(static_cast<std::size_t>(cols_) * rows_, kUnknown);
    for (const Sample& s : pending_) {
      float& cell = nearest[index(row(s.el), col(s.az))];
      cell = std::min(cell, s.range);
    }
    pending_.clear();
    pending_.shrink_to_fit();
    // The nearest range over a cell and its two azimuth neighbours (the azimuth wraps).
    std::vector<float> across(nearest.size());
    for (int i = 0; i < rows_; ++i)
      for (int j = 0; j < cols_; ++j)
        across[index(i, j)] =
            std::min({nearest[index(i, (j + cols_ - 1) % cols_)], nearest[index(i, j)],
                      nearest[index(i, (j + 1) % cols_)]});
    // Along the elevation, the nearest measured rows below and above (within max_gap_deg):
    // a spinning sensor's rings are further apart than a cell, and on the ground between two
    // rings the free space reaches only as far as the nearer (lower) ring.
    const int gap = std::max(1, static_cast<int>(cfg_.max_gap_deg / cfg_.cell_deg));
    range_ = across;
    for (int j = 0; j < cols_; ++j) {
      int below = -1;  // the last measured row, going up
      for (int i = 0; i < rows_; ++i) {
        if (below >= 0 && i - below <= gap)
          range_[index(i, j)] = std::min(range_[index(i, j)], across[index(below, j)]);
        if (across[index(i, j)] < kUnknown) below = i;
      }
      int above = -1;  // the last measured row, going down
      for (int i = rows_ - 1; i >= 0; --i) {
        if (above >= 0 && above - i <= gap)
          range_[index(i, j)] = std::min(range_[index(i, j)], across[index(above, j)]);
        if (across[index(i, j)] < kUnknown) above = i;
      }
    }
  }
  void clear() {
    begin();
    pending_.shrink_to_fit();
    range_.shrink_to_fit();
  }
  /// True until an image with at least one point is finished.
  bool empty() const { return range_.empty(); }

  /// How many of `points` (another scan's, in its sensor frame), placed in this scan's sensor
  /// frame by `pose`, lie in space this scan saw through. Points outside the image's elevation
  /// span or in a cell with no measurement around it are not counted.
  std::size_t violations(const Cloud& points, const SE3d& pose) const {
    if (empty()) return 0;
    const Eigen::Matrix3f R = pose.linear().cast<float>();
    const Eigen::Vector3f t = pose.translation().cast<float>();
    const float margin = static_cast<float>(cfg_.margin);
    const float per_metre = static_cast<float>(cfg_.margin_per_metre);
    std::size_t count = 0;
    for (const Vec3f& p : points) {
      const Eigen::Vector3f q = R * p + t;
      const float r = q.norm();
      if (!(r > 0.0f) || !std::isfinite(r)) continue;
      const float el = std::asin(std::clamp(q.z() / r, -1.0f, 1.0f));
      if (el < el_lo_ || el > el_hi_) continue;
      const float seen = range_[index(row(el), col(std::atan2(q.y(), q.x())))];
      count += seen < kUnknown && r + margin + per_metre * r < seen ? 1 : 0;
    }
    return count;
  }

 private:
  struct Sample {
    float az, el, range;
  };
  static constexpr float kUnknown = std::numeric_limits<float>::infinity();

  int row(float el) const {
    return std::min(rows_ - 1, static_cast<int>((el - el_lo_) * inv_cell_));
  }
  int col(float az) const {
    const int j = static_cast<int>((az + static_cast<float>(M_PI)) * inv_cell_);
    return std::clamp(j, 0, cols_ - 1);
  }
  std::size_t index(int i, int j) const {
    return static_cast<std::size_t>(i) * static_cast<std::size_t>(cols_) +
           static_cast<std::size_t>(j);
  }

  Config cfg_;
  std::vector<Sample> pending_;
  std::vector<float> range_;  // rows_ x cols_, row-major; kUnknown where nothing was seen
  float el_lo_ = std::numeric_limits<float>::infinity(), el_hi_ = -el_lo_;
  float inv_cell_ = 1.0f;
  int rows_ = 0, cols_ = 0;
};

}  // namespace fastlo
