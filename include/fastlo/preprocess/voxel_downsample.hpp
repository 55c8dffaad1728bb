// SPDX-License-Identifier: MIT
#pragma once
/// Voxel-grid downsampling in one pass over the input: one output point per occupied voxel,
/// either the first point that fell into it (kFirst: an input point, so intensity and time stay
/// real) or the centroid of its points (kCentroid). Output order is the order in which voxels
/// were first hit, so results are deterministic. Non-finite points and points whose voxel key
/// falls outside the 21-bit packing range (core/voxel_key.hpp) are dropped.
///
/// A VoxelDownsampler owns its hash table and scratch buffers: reuse one across frames and the
/// steady state allocates nothing.
#include <fastlo/core/types.hpp>
#include <fastlo/core/voxel_key.hpp>
#include <fastlo/detail/reserve.hpp>
#include <fastlo/detail/voxel_index_table.hpp>
#include <fastlo/detail/voxel_keys.hpp>
#include <fastlo/point/traits.hpp>
#include <fastlo/preprocess/range_filter.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <vector>

namespace fastlo::preprocess {

enum class VoxelMode { kFirst, kCentroid };

class VoxelDownsampler {
 public:
  /// Allocate, and touch, the table and scratch for inputs of up to n points, so that the
  /// first calls do not page-fault on them (detail/reserve.hpp). Optional.
  void reserve(std::size_t n) {
    table_.reserve(table_size(n));
    detail::reserve_touched(keys_, kBlock, std::uint64_t{0});
  }

  /// Downsample in into out (cleared first). voxel_size must be > 0. `index`, when given, is
  /// cleared and receives for each output point the input index of its voxel's first point
  /// (with kFirst: of the output point itself).
  template <class P>
  void apply(const std::vector<P>& in, double voxel_size, std::vector<P>& out,
             VoxelMode mode = VoxelMode::kFirst, std::vector<std::uint32_t>* index = nullptr) {
    apply_cropped(in, RangeConfig{}, voxel_size, out, mode, index);
  }

  /// Range crop and downsample in the same pass.
  template <class P>
  void apply_cropped(const std::vector<P>& in, const RangeConfig& range, double voxel_size,
                     std::vector<P>& out, VoxelMode mode = VoxelMode::kFirst,
                     std::vector<std::uint32_t>* index = nullptr) {
    point::require_point<P>();
    check_size(voxel_size);
    const double inv = 1.0 / voxel_size;
    out.clear();
    if (index) index->clear();
    table_.reset(table_size(in.size()));
    if (mode == VoxelMode::kCentroid) sums_.clear();
    // Per block of input points: first every key (no table access), then the probes in input
    // order, each slot prefetched kAhead points early. A probe into a table the size of the
    // input is otherwise a cache miss (the odometry's 1.5 m source pass over ~10^4 frame points,
    // whose table the frame pass has evicted: 0.245 -> 0.16-0.19 ms, docs/benchmarks.md). The
    // output is the same, point for point.
    keys_.resize(kBlock);
    const std::size_t n = in.size();
    for (std::size_t b0 = 0; b0 < n; b0 += kBlock) {
      const std::size_t bn = std::min(kBlock, n - b0);
      const P* pts = in.data() + b0;
      detail::voxel_keys(pts, bn, inv, range.min_range * range.min_range,
                         range.max_range * range.max_range, keys_.data());
      for (std::size_t i = 0; i < kAhead && i < bn; ++i)
        if (keys_[i] != kNoVoxelKey) table_.prefetch(keys_[i]);
      for (std::size_t i = 0; i < bn; ++i) {
        if (i + kAhead < bn && keys_[i + kAhead] != kNoVoxelKey) table_.prefetch(keys_[i + kAhead]);
        const std::uint64_t key = keys_[i];
        if (key == kNoVoxelKey) continue;
        const P& p = pts[i];
        const auto [idx, inserted] =
            table_.find_or_insert(key, static_cast<std::uint32_t>(out.size()));
        if (inserted) {
          out.push_back(p);
          if (index) index->push_back(static_cast<std::uint32_t>(b0 + i));
          if (mode == VoxelMode::kCentroid)
            sums_.emplace_back(point::x(p), point::y(p), point::z(p), 1.0);
        } else if (mode == VoxelMode::kCentroid) {
          sums_[idx] += Eigen::Vector4d(point::x(p), point::y(p), point::z(p), 1.0);
        }
      }
    }
    if (mode == VoxelMode::kCentroid) {
      if constexpr (point::is_writable_v<P>) {
        for (std::size_t i = 0; i < out.size(); ++i) {
          const Eigen::Vector4d& s = sums_[i];
          point::set_position(out[i], static_cast<float>(s[0] / s[3]),
                              static_cast<float>(s[1] / s[3]), static_cast<float>(s[2] / s[3]));
        }
      } else {
        throw std::invalid_argument(
            "fastlo::VoxelDownsampler: centroid mode needs PointTraits<P>::set_xyz");
      }
    }
  }

  /// Number of voxels the last call occupied.
  std::size_t voxels() const { return table_.size(); }

 private:
  // Points a block's keys are computed for at once, and how far ahead its probes prefetch
  // (8 was too close for this VM's misses: the KD-tree odometry's real6 preprocessing
  // 0.58 -> 0.54 ms at 24).
  static constexpr std::size_t kBlock = 4096, kAhead = 24;
  // The table's size hint for an input of n points.
  static std::size_t table_size(std::size_t n) { return n / 2 + 16; }

  static void check_size(double voxel_size) {
    if (!(voxel_size > 0.0) || !std::isfinite(voxel_size))
      throw std::invalid_argument("fastlo::VoxelDownsampler: voxel_size must be a positive number");
  }

  detail::VoxelIndexTable table_;
  std::vector<Eigen::Vector4d> sums_;
  std::vector<std::uint64_t> keys_;  // one block's keys
};

/// One-shot convenience wrapper (allocates its own table).
template <class P>
std::vector<P> voxel_downsample(const std::vector<P>& in, double voxel_size,
                                VoxelMode mode = VoxelMode::kFirst) {
  std::vector<P> out;
  VoxelDownsampler ds;
  ds.apply(in, voxel_size, out, mode);
  return out;
}

}  // namespace fastlo::preprocess
